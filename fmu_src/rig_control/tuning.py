"""Tunings of the rig-control laws computed from the drill string's own parameters (host side).

Every function takes a :class:`drillstring.params.DrillStringParams` and returns the
settings dict of one law (``LAWS[name](**settings)``).  This module imports ``drillstring``
(numpy); the laws never import it.  Schema fields used, per quantity:

- pipe torsional impedance ``Z = J_p sqrt(G rho)``, ``J_p = pi (Do^4 - Di^4)/32``:
  ``geometry.pipe_outer_diameter``, ``geometry.pipe_inner_diameter``,
  ``material.shear_modulus``, ``material.density``;
- stick-slip frequency ``w_s``: the string's first torsional natural frequency with the top
  held, ``drillstring.model.modal_basis(params).torsional.frequency[0]`` (``geometry.*``,
  ``material.shear_modulus``, ``material.density``).  Under a stiff speed loop the top is
  nearly held, and the string sticks and slips close to this frequency (the stability
  chart's dominant torsional root is 2.59 rad/s at the default point against 2.50 here);
- top drive: ``top_drive.inertia`` (J_td), ``top_drive.torque_limit`` (T_max);
- steady drilling at ``operating.omega`` / ``operating.wob``
  (``drillstring.model.steady_state``): surface torque (the speed laws' initial torque and
  Z-Torque's initial mean torque; 0 when ``hoisting.initial_clearance`` > 0, the string
  hanging at rest),
  rate of penetration V0 (the autodriller's start velocity), steady mud drag; the string's
  weight ``M g`` (``modal_basis(params).mass``, ``material.gravity``);
- hoisting: ``hoisting.line_stiffness`` in series with the string's axial stiffness
  (``geometry.*``, ``material.youngs_modulus``) and the bit's ROP slope beta
  (``bit.*``, ``rock.*`` through ``bit_rock_constants``, at ``operating.*``) for the
  autodriller's gains; ``w_s`` for its WOB filter.

Tunings
-------
``pi`` (stiff industrial): speed-loop bandwidth w_c = k_p / J_td = :data:`STIFF_BANDWIDTH`
(50 rad/s, 8 Hz) and the integral corner k_i / k_p = :data:`STIFF_INTEGRAL_CORNER` (5 rad/s,
a decade below): k_p = 50 s^-1 J_td, k_i = 250 s^-2 J_td (145 kN.m.s/rad = 480 Z and
725 kN.m/rad at the defaults).  The top drive then reflects the string's torsional waves
(|Z_td| >> Z at w_s) and the default point from rest sticks and slips as with the top held.
The softer "industry-standard stiff PI" of Aarsnes, di Meglio & Shor (2018, eq. 8),
k_p = 100 Z, k_i = 5 s^-2 J_td, absorbs enough of this short (1400 m) string's waves that the
stick-slip decays (measured: bit-speed severity 0.51 over 40-60 s, no sticking after the
start), so it is no stick-slip baseline here.
``soft_speed`` (Kyllingstad & Nessjoen 2009): k_i = w_s^2 J_td, k_p = c Z with
c = :data:`SOFT_SPEED_KP_FACTOR` = 10, chosen by measurement: closed-loop runs of the
string in torque mode (``tests/rig_loop.py``, Jacobi, 10 ms step, bit at rest at t = 0,
60 s), severity (max - min)/(2 mean) of the bit speed over 40-60 s, at operating.omega
20 rad/s and WOB 44 / 60 / 80 kN (80 kN: linearly unstable, growth rate +0.018 1/s):

    c =  2: 0.244 / 0.322 / 0.465     c =  8: 0.001 / 0.002 / 0.006
    c =  4: 0.027 / 0.043 / 0.091     c = 10: 0.000 /   -   / 0.003
    c =  6: 0.003 /   -   / 0.019     c = 12: 0.000 /   -   / 0.004
    c = 16:   -   / 0.008 / 0.015     (the stiff pi: 0.979 / 1.025 / 0.982)

The optimum is broad and lies near 10 Z, not at Z: the string is pipe plus a collar
section of 4.3 times the pipe's polar moment, and the top drive's reactive part cancels
only at w_s.
``z_torque`` (Dwars 2015): inner loop k_p = 100 Z, k_i = 5 s^-2 J_td (the stiff PI
Aarsnes, di Meglio & Shor pair with Z-Torque), impedance Z, 10 s high-pass (their
default), a 50 ms low-pass on the measured torque, initial mean torque = steady surface
torque.  Without the low-pass the sampled torque feedback chatters between the motor
limits at a 1 ms and at a 10 ms step alike (measured; mean bit speed 18.7 instead of
20 rad/s); with the 480 Z inner loop of ``pi`` it chatters even with the low-pass.  Keep
``lowpass_time`` at 3 or more communication steps.
``autodriller``: off_bottom_hook_load = M g - steady mud drag F_mud (so that the rig's
estimate off_bottom_hook_load - H equals the model's WOB in steady drilling, where
H0 = M g - W0 - F_mud); ROP limit 1.5 V0 (at least 0.01 m/s); auto-tag fraction
:data:`AUTODRILLER_TAG_FRACTION` = 0.1; a slow PI on the low-passed WOB estimate
(:func:`autodriller_poles`): filter time tau = :data:`AUTODRILLER_FILTER_RATIO` / w_s
(10 / w_s: the filter's corner a decade below the stick-slip frequency), gains placing the
linearised loop (plant W' = k_eff (v_block - beta (W - W_f)), rate a = k_eff beta, the
bit's own penetration feedback) at a triple real pole p = (1 + a tau) / (3 tau).  At the
defaults: k_eff = 548 kN/m, beta = 8.19e-7 m/(s.N), a = 0.449 1/s, tau = 4.01 s,
p = 0.233 rad/s, k_p = 3.69e-7 m/(s.N), k_i = 9.22e-8 m/(s2.N); at (30 rad/s, 25 kN)
p = 0.308 rad/s, k_p = 8.46e-7, k_i = 2.13e-7; at (34 rad/s, 31 kN) p = 0.337 rad/s,
k_p = 1.11e-6, k_i = 2.81e-7.

Why slow and filtered (measured, ``tests/rig_loop.py``, 10 ms Jacobi step, stiff ``pi``
bumpless at the steady surface torque, steady drilling with
``simulation.bit_speed_perturbation`` = 0.01, severity of the bit speed over 130-150 s;
60-80 s in brackets where it shows growth).  The former tuning, an unfiltered PI placing
the loop at a critically damped pair of 1 rad/s (k_p = 2 w / k_eff - beta = 2.83e-6,
k_i = w^2 / k_eff = 1.82e-6), turns the disturbance at the default point (20 rad/s, 44 kN)
into full stick-slip: 1.03; the same pi with the hook load held instead: 0.009.  It is the
proportional path at the stick-slip frequency w_s = 2.50 rad/s that destabilises
(unfiltered, default point): k_p = 0 with k_i = 1e-9 / 7.3e-8 / 1.64e-7: 0.013 / 0.013 /
0.014; k_p = 2.7e-7, k_i = 1e-9: 0.044 (0.022), growing; k_p = 1e-6: 0.74 (0.10).  The
triple-pole gains without the filter (filter_time 0) grow too: 0.074 (0.029).  With the
filter (the loop gain at w_s cut tenfold):

    point (rad/s, kN)     pi + autodriller    pi, hook load held
    (20, 44)              0.0135 (0.0119)     0.009
    (30, 25)              0.0051 (0.0074)     0.0045
    (34, 31)              0.0096 (0.0099)     0.0080

and at the default point gains x2 / x4 still give 0.014 / 0.017 (margin).  Filter ratio
3 / 5 / 10 / 20 (tau 1.2 / 2.0 / 4.0 / 8.0 s): 0.017 (0.014) / 0.014 / 0.0135 / 0.0135
at the default point, all smooth at (34, 31); the soft-speed startup scenario
(``drillrig.scenario_tables``, tag at 12.9 s) reaches the 5 % band 11.7 / 16.0 / 18.1 /
13.4 s after the tag at the default point (peak WOB after the tag -0.0 / -0.0 / -0.0 /
+6.9 %) and 4.0 / 9.8 / 3.0 / 15.2 s at (34, 31) (peak +40 / +0.0 / +3.1 / +36 %): ratio
10 keeps the margin and tags without overshoot at both.  The auto-tag ends on the
*filtered* estimate: the block's start at the ROP limit sends an axial wave up the string
(hook-load swings of +-Z_a v_block = +-6 kN off bottom, more than the 4.4 kN tag level),
which the raw estimate would mistake for the tag.  Scenario numbers with this tuning
(soft_speed, 10 ms, from ``drillrig.rig_parameters``): startup tags at 12.93 s, WOB
within 5 % from 31 s, mean WOB error over 40-60 s -0.35 %, severity 0.0014; connection
re-tags at 48.7 s, within 5 % from 66 s, WOB error over 70-90 s -0.78 %, severity 0.0041.
"""
from __future__ import annotations

import math

from drillstring.model import bit_rock_constants, hanging_weight, initial_clearance, modal_basis, steady_state
from drillstring.sections import annulus_area, polar_moment
from drillstring.params import DrillStringParams

__all__ = ["pipe_impedance", "stick_slip_frequency", "axial_stiffness", "pi_settings",
           "soft_speed_settings", "z_torque_settings", "autodriller_settings", "setpoint_settings",
           "all_settings", "SOFT_SPEED_KP_FACTOR", "STIFF_BANDWIDTH", "STIFF_INTEGRAL_CORNER",
           "AUTODRILLER_FILTER_RATIO", "AUTODRILLER_TAG_FRACTION", "autodriller_poles",
           "Z_TORQUE_KP_FACTOR", "Z_TORQUE_KI_PER_INERTIA", "torsional_stiffness",
           "supervised_speed_settings", "supervisor_settings", "SUPERVISOR_WINDOW_PERIODS",
           "SUPERVISOR_FILTER_RATIO"]

#: stiff PI: speed-loop bandwidth k_p / J_td (rad/s)
STIFF_BANDWIDTH = 50.0
#: stiff PI: integral corner k_i / k_p (rad/s), a decade below the bandwidth
STIFF_INTEGRAL_CORNER = 5.0
#: soft-speed k_p = c Z; c measured (closed loop, see module docstring)
SOFT_SPEED_KP_FACTOR = 10.0
#: Z-Torque inner loop: k_p = 100 Z, k_i = 5 s^-2 J_td (Aarsnes, di Meglio & Shor 2018, eq. 8)
Z_TORQUE_KP_FACTOR = 100.0
Z_TORQUE_KI_PER_INERTIA = 5.0
#: autodriller: the WOB estimate's low-pass corner 1 / filter_time lies this factor below the
#: stick-slip frequency w_s (filter_time = ratio / w_s; 4.0 s at the defaults)
AUTODRILLER_FILTER_RATIO = 10.0
#: autodriller: auto-tag (block down at the ROP limit) until the WOB estimate reaches this
#: fraction of the set-point
AUTODRILLER_TAG_FRACTION = 0.1
#: supervisor: the severity window spans this many stick-slip periods 2 pi / w_s (10.1 s at
#: the defaults), and the estimated bit speed is low-passed with time constant ratio / w_s
#: (0.2 s: the first mode kept, the sampled derivative's noise and the higher modes cut)
SUPERVISOR_WINDOW_PERIODS = 4.0
SUPERVISOR_FILTER_RATIO = 0.5


def pipe_impedance(params: DrillStringParams) -> float:
    """Torsional impedance of the drill pipe Z = J_p sqrt(G rho) (N.m.s/rad); a well case:
    of its top component, sqrt(G J I) with I its rotary inertia per length
    (:mod:`drillstring.well_model`: rho J scaled by the linear mass)."""
    if params.well is not None:
        top = modal_basis(params).sections
        return float(math.sqrt(top.torsional_stiffness[0] * top.rotary_inertia[0]))
    g = params.geometry
    jp = polar_moment(g.pipe_outer_diameter, g.pipe_inner_diameter)
    return jp * math.sqrt(params.material.shear_modulus * params.material.density)


def stick_slip_frequency(params: DrillStringParams) -> float:
    """First torsional natural frequency of the string with the top held (rad/s)."""
    return float(modal_basis(params).torsional.frequency[0])


def axial_stiffness(params: DrillStringParams) -> float:
    """Static axial stiffness between block and bit (N/m): drill line in series with pipe and
    collar (a well case: with every component)."""
    if params.well is not None:
        compliance = sum(c.length / (c.youngs_modulus * c.area) for c in params.components)
    else:
        g, e = params.geometry, params.material.youngs_modulus
        area_p = annulus_area(g.pipe_outer_diameter, g.pipe_inner_diameter)
        area_c = annulus_area(g.collar_outer_diameter, g.collar_inner_diameter)
        compliance = g.pipe_length / (e * area_p) + g.collar_length / (e * area_c)
    line = params["hoisting.line_stiffness"]
    return 1.0 / (compliance + 1.0 / line)


def torsional_stiffness(params: DrillStringParams) -> float:
    """Static torsional stiffness between top and bit (N.m/rad): pipe and collars in series,
    k_t = G / (L_p / J_p + L_c / J_c) (752 N.m/rad at the defaults)."""
    g = params.geometry
    compliance = (g.pipe_length / polar_moment(g.pipe_outer_diameter, g.pipe_inner_diameter)
                  + g.collar_length / polar_moment(g.collar_outer_diameter, g.collar_inner_diameter))
    return params.material.shear_modulus / compliance


def _top_drive(params: DrillStringParams) -> tuple[float, float]:
    return params["top_drive.inertia"], params["top_drive.torque_limit"]


def pi_settings(params: DrillStringParams) -> dict:
    """Stiff industrial PI: kp = w_c J_td, ki = w_i kp, torque_limit = top_drive.torque_limit,
    initial_torque = the steady surface torque (a bumpless start at the operating point)."""
    inertia, limit = _top_drive(params)
    kp = STIFF_BANDWIDTH * inertia
    return {"kp": kp, "ki": STIFF_INTEGRAL_CORNER * kp, "torque_limit": limit,
            "initial_torque": _start_torque(params, limit)}


def _start_torque(params: DrillStringParams, limit: float) -> float:
    """Motor torque at t = 0: the steady surface torque on bottom; 0 off bottom
    (hoisting.initial_clearance, or a case's hole_depth - bit_depth, > 0: in torque mode the
    string hangs at rest)."""
    if initial_clearance(params) > 0.0:
        return 0.0
    return float(min(steady_state(params).surface_torque, limit))


def soft_speed_settings(params: DrillStringParams, kp_factor: float = SOFT_SPEED_KP_FACTOR) -> dict:
    """Soft speed: kp = kp_factor Z, ki = w_s^2 J_td (reactive part cancelled at w_s)."""
    inertia, limit = _top_drive(params)
    ws = stick_slip_frequency(params)
    return {"kp": kp_factor * pipe_impedance(params), "ki": ws ** 2 * inertia, "torque_limit": limit,
            "initial_torque": _start_torque(params, limit)}


def z_torque_settings(params: DrillStringParams, highpass_time: float = 10.0,
                      lowpass_time: float = 0.05) -> dict:
    """Z-Torque: inner PI kp = 100 Z, ki = 5 s^-2 J_td; impedance Z; band-pass of the torque
    between ``lowpass_time`` and ``highpass_time`` (s); mean torque starting at steady."""
    inertia, limit = _top_drive(params)
    z = pipe_impedance(params)
    return {"kp": Z_TORQUE_KP_FACTOR * z, "ki": Z_TORQUE_KI_PER_INERTIA * inertia, "torque_limit": limit,
            "initial_torque": _start_torque(params, limit), "impedance": z, "highpass_time": highpass_time,
            "lowpass_time": lowpass_time, "initial_torque_mean": _start_torque(params, math.inf)}


def supervised_speed_settings(params: DrillStringParams) -> dict:
    """The supervised top drive: the stiff PI's gains (:func:`pi_settings`) and, for soft
    mode, soft-speed's (:func:`soft_speed_settings`)."""
    soft = soft_speed_settings(params)
    return {**pi_settings(params), "soft_kp": soft["kp"], "soft_ki": soft["ki"]}


def supervisor_settings(params: DrillStringParams, enabled: bool = True, rescue_speed: float = 0.0,
                        rescue_wob: float = 0.0) -> dict:
    """The stick-slip supervisor: the string's torsional stiffness (:func:`torsional_stiffness`),
    a window of :data:`SUPERVISOR_WINDOW_PERIODS` stick-slip periods, the estimate's filter
    :data:`SUPERVISOR_FILTER_RATIO` / w_s, the request at the operating point; ``rescue_*``
    (0: keep the request) the set-point after detection."""
    ws = stick_slip_frequency(params)
    return {"torsional_stiffness": torsional_stiffness(params),
            "window": SUPERVISOR_WINDOW_PERIODS * 2.0 * math.pi / ws,
            "filter_time": SUPERVISOR_FILTER_RATIO / ws, "enabled": bool(enabled),
            "rescue_speed": float(rescue_speed), "rescue_wob": float(rescue_wob),
            "initial_speed": params.operating.omega, "initial_wob": params.operating.wob}


def _wob_plant(params: DrillStringParams) -> tuple[float, float, object]:
    """(k_eff, beta, steady state): the linearised WOB plant W' = k_eff (v_block - beta (W - W_f))."""
    st = steady_state(params)
    bit = bit_rock_constants(params)
    # slope of the rate of penetration with WOB, V = omega (W - W_f) / (2 pi C) (Eqs. 18, 58)
    beta = st.penetration_rate / (st.wob - bit.friction_force)
    return axial_stiffness(params), float(beta), st


def autodriller_poles(params: DrillStringParams, filter_ratio: float = AUTODRILLER_FILTER_RATIO) -> dict:
    """The autodriller's WOB-loop design at the operating point.

    Plant (quasi-static string, bit on bottom): W' = k_eff (v_block - beta (W - W_f)), a
    first-order lag of rate a = k_eff beta (the bit's own penetration feedback).  The PI
    acts on the estimate low-passed with tau = filter_ratio / w_s; the closed loop's
    characteristic polynomial tau s^3 + (1 + a tau) s^2 + (a + k_eff k_p) s + k_eff k_i is
    placed at a triple real pole -p: p = (1 + a tau) / (3 tau),
    k_p = (3 p^2 tau - a) / k_eff (> 0 for every a tau), k_i = p^3 tau / k_eff.

    Returns
    -------
    dict
        ``k_eff`` (N/m), ``beta`` (m/(s.N)), ``a`` (1/s), ``filter_time`` (s),
        ``pole`` p (rad/s), ``kp``, ``ki``.
    """
    k_eff, beta, _ = _wob_plant(params)
    a = k_eff * beta
    tau = filter_ratio / stick_slip_frequency(params)
    pole = (1.0 + a * tau) / (3.0 * tau)
    return {"k_eff": k_eff, "beta": beta, "a": a, "filter_time": tau, "pole": pole,
            "kp": (3.0 * pole ** 2 * tau - a) / k_eff, "ki": pole ** 3 * tau / k_eff}


def autodriller_settings(params: DrillStringParams, on_bottom: bool = True) -> dict:
    """Autodriller holding operating.wob: off-bottom hook load, filtered PI (triple pole,
    :func:`autodriller_poles`), auto-tag fraction, ROP limit.

    ``on_bottom``: start at the steady rate of penetration (a drill start on bottom) or at
    rest (a start off bottom).
    """
    basis = modal_basis(params)
    design = autodriller_poles(params)
    st = steady_state(params, basis)
    v0 = float(st.penetration_rate)
    rop_limit = max(1.5 * v0, 0.01)
    return {"off_bottom_hook_load": hanging_weight(params, basis, st), "kp": design["kp"], "ki": design["ki"],
            "filter_time": design["filter_time"], "tag_fraction": AUTODRILLER_TAG_FRACTION,
            "rop_limit": rop_limit, "pickup_limit": rop_limit,
            "initial_velocity": v0 if on_bottom else 0.0}


def setpoint_settings(params: DrillStringParams) -> dict:
    """Constant set-points at the operating point (operating.omega, operating.wob), no hoisting."""
    return {"speed_table": f"0 {params.operating.omega!r}", "wob_table": f"0 {params.operating.wob!r}",
            "hoist_table": "0 0"}


def all_settings(params: DrillStringParams) -> dict[str, dict]:
    """Settings of every law, by law name."""
    return {"pi": pi_settings(params), "soft_speed": soft_speed_settings(params),
            "z_torque": z_torque_settings(params), "autodriller": autodriller_settings(params),
            "setpoints": setpoint_settings(params)}
