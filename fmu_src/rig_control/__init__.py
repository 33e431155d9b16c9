"""Rig-control laws: top-drive speed controllers, an autodriller, set-points and a stick-slip
supervisor, plain Python (no numpy).

Each law follows the contract of :mod:`rig_control.base` (ports, settings, state, a
zero-order-hold ``step``) and is usable without FMI; :data:`LAWS` maps the law names to
their classes.  Tunings computed from a drill string's parameters live in
:mod:`rig_control.tuning` (host side: it imports ``drillstring`` and numpy; the laws never
import it).
"""
from .autodriller import Autodriller
from .base import ControlInputError, ControlLaw, ControlSettingError, Port, Setting
from .pi import PISpeedController
from .setpoints import SetpointSource
from .soft_speed import SoftSpeedController
from .supervised_speed import SupervisedSpeedController
from .supervisor import StickSlipSupervisor
from .z_torque import ZTorqueController

__all__ = ["ControlInputError", "ControlLaw", "ControlSettingError", "Port", "Setting", "LAWS",
           "PISpeedController", "SoftSpeedController", "ZTorqueController", "Autodriller",
           "SetpointSource", "SupervisedSpeedController", "StickSlipSupervisor"]

#: law name -> class, e.g. ``LAWS["pi"](kp=1.45e5, ki=7.25e5, torque_limit=4e4)``
LAWS: dict[str, type[ControlLaw]] = {cls.name: cls for cls in (
    PISpeedController, SoftSpeedController, ZTorqueController, Autodriller, SetpointSource,
    SupervisedSpeedController, StickSlipSupervisor)}
