"""A top-drive speed controller with two gain sets, stiff and soft, chosen by a mode input.

The stiff PI of :mod:`rig_control.pi` while the input ``soft_mode`` is false; the
soft-speed gains of :mod:`rig_control.soft_speed` (``soft_kp``, ``soft_ki``) while it is
true: the stick-slip supervisor (:mod:`rig_control.supervisor`) sets it when it finds
sustained stick-slip. Same sampled PI (:func:`rig_control.pi.pi_update`: clamping
anti-windup, motor-torque limit). The switch is bumpless: at the step where the mode
changes the integral is set so that the new gains give the torque in use,
I = (T - k_p e) / k_i, and the torque continues from there. In stiff mode the law is
:class:`rig_control.pi.PISpeedController` step for step (a test holds it to it
bitwise), so the rig keeps its stiff PI until the supervisor acts.
"""
from __future__ import annotations

from typing import Any, Mapping

from .base import Port, Setting
from .pi import SPEED_PORTS, PISpeedController, pi_update

__all__ = ["SupervisedSpeedController"]


class SupervisedSpeedController(PISpeedController):
    """PI speed controller of the top drive: stiff gains, or soft-speed gains in soft mode."""

    name = "supervised_speed"
    description = ("PI speed controller of the top drive with a stiff and a soft-speed gain set, chosen by "
                   "the input soft_mode (the stick-slip supervisor's); bumpless switch, motor-torque limit, "
                   "clamping anti-windup")
    inputs = SPEED_PORTS + (
        Port("soft_mode", "1", "True: the soft-speed gains (soft_kp, soft_ki); false: the stiff ones (kp, ki)",
             kind=bool),
    )
    settings = PISpeedController.settings + (
        Setting("soft_kp", "N.m.s/rad", 3023.8, "Proportional gain in soft mode (soft_speed's: 10 Z at the "
                "schema defaults)", low=0.0),
        Setting("soft_ki", "N.m/rad", 18075.0, "Integral gain in soft mode (soft_speed's: w_s^2 J_td)",
                low=0.0, low_open=True),
    )
    state_names = PISpeedController.state_names + ("soft",)

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        x, s = self._x, self.settings
        soft = bool(inputs["soft_mode"])
        error = self._error(inputs, dt)
        if soft != (x["soft"] != 0.0):
            kp, ki = (s["soft_kp"], s["soft_ki"]) if soft else (s["kp"], s["ki"])
            if ki > 0.0:
                x["integral"] = (x["torque"] - kp * error) / ki      # bumpless: the torque in use
            x["soft"] = 1.0 if soft else 0.0
        kp, ki = (s["soft_kp"], s["soft_ki"]) if soft else (self._kp, self._ki)
        x["integral"], x["torque"] = pi_update(x["integral"], error, dt, kp, ki, -self._limit, self._limit)
