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

would make the top drive an absorber of waves from a uniform pipe (Kyllingstad &
Nessjoen's argument).  A stiff PI
(k_p >> Z) gives r ~ 1: full reflection, stick-slip.

**Why the delivered tuning works is not the matched absorber.** The tuning of
:func:`rig_control.tuning.soft_speed_settings` is k_p = 10 Z, chosen by measurement
(closed-loop runs from rest at three WOBs; the sweep is in that module's docstring), and
its reflection coefficient at w1 is 0.82, not 0: the string is no semi-infinite pipe.
The mechanism (the project's linear model with the controller as a linear feedback,
:mod:`drillrig.closed_loop`, ``python -m drillrig report``): the top drive of J_td =
2900 kg.m2, against about 200 kg.m2 of string, tuned with k_i = w_s^2 J_td is itself an
oscillator at w_s = w1, and the string's first mode splits into two roots near w1
(2.34 and 2.71 rad/s at 10 Z); k_p is the damper between the two oscillators. The
weaker root's damping ratio against k_p (default point, delay equations):

    k_p = Z: 0.0078     3 Z: 0.025     10 Z: 0.072     30 Z: 0.024     100 Z: 0.0070

(at 30 Z the pair has separated: one root at 1.98 rad/s damped 0.60, the other back at
the string's mode, 2.59 rad/s, with the top nearly held). The stiff PI leaves the first
mode at 0.0004 (|r| = 0.999), Z-Torque's matched top (|r| = 0.16) leaves no root near
w1, its least damped one at 4.2 rad/s, 0.28. ``tests/test_closed_loop.py`` holds these
numbers. The law itself only needs ``kp``, ``ki`` and ``torque_limit``.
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
