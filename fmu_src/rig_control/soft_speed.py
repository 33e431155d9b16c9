"""Soft-speed top-drive controller (Kyllingstad & Nessjoen, SPE/IADC 119660, 2009).

The same sampled PI structure as :mod:`rig_control.pi` (clamping anti-windup, motor-torque
limit), tuned so that the top drive absorbs the torsional waves that arrive from the
string instead of reflecting them.  Seen from the string, a top drive of inertia J_td
under the PI T_m = k_p e + k_i int(e) is, at angular frequency w, the impedance

    Z_td(w) = k_p + i (w J_td - k_i / w),

and a torsional wave arriving from a pipe of impedance Z = J_p sqrt(G rho) is reflected
with the coefficient r = (Z_td - Z)/(Z_td + Z).  Choosing

    k_i = w_s^2 J_td       (the reactive part cancels at the stick-slip frequency w_s)
    k_p ~ Z                 (the resistive part matches the pipe: r ~ 0 at w_s)

makes the top drive a damper of the string's first torsional mode.  A stiff PI
(k_p >> Z) gives r ~ 1: full reflection, stick-slip.

The string is not a uniform pipe (drill collars, a bit), and the coefficient that
absorbs best is not exactly k_p = Z: :func:`rig_control.tuning.soft_speed_settings`
takes k_p = c Z with c = 10 chosen by measurement (closed-loop runs of the string in
torque mode from rest at three WOBs; the sweep is in that module's docstring).
The law itself only needs ``kp``, ``ki`` and ``torque_limit``.
"""
from __future__ import annotations

from .base import Setting
from .pi import INITIAL_TORQUE, TORQUE_LIMIT, PISpeedController

__all__ = ["SoftSpeedController"]


class SoftSpeedController(PISpeedController):
    """PI speed controller tuned to absorb torsional waves at the stick-slip frequency.

    Settings as :class:`rig_control.pi.PISpeedController`; defaults are the soft-speed
    tuning at the schema defaults (Z = 302 N.m.s/rad, w_s = 2.50 rad/s, J_td = 2900 kg.m2:
    k_p = 10 Z, k_i = w_s^2 J_td).
    """

    name = "soft_speed"
    description = ("Soft-speed PI (Kyllingstad & Nessjoen 2009): k_i = w_s^2 J_td, k_p of the order of "
                   "the pipe's torsional impedance, so the top drive absorbs torsional waves at the "
                   "stick-slip frequency; motor-torque limit, clamping anti-windup")
    settings = (
        Setting("kp", "N.m.s/rad", 3023.8, "Proportional gain, of the order of the pipe's torsional "
                "impedance Z = J_p sqrt(G rho) (default 10 Z at the schema defaults, the measured "
                "optimum)", low=0.0),
        Setting("ki", "N.m/rad", 18075.0, "Integral gain w_s^2 J_td (w_s the stick-slip frequency, "
                "J_td the top-drive inertia)", low=0.0),
        TORQUE_LIMIT,
        INITIAL_TORQUE,
    )
