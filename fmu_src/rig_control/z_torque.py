"""Z-Torque: torque-feedback impedance matching at the top drive (Dwars, SPE/IADC 173037, 2015).

Where soft-speed (:mod:`rig_control.soft_speed`) shapes the PI so that the top drive is
matched to the pipe at one frequency, Z-Torque feeds the measured string torque back into
the speed reference, so that a stiff speed loop makes the top drive move like the end of
an infinitely long pipe of impedance Z = J_p sqrt(G rho): a torque wave arriving from the
string is absorbed over a broad band, not at one tuned frequency.

    T_f   : the measured surface (string) torque, low-pass filtered (time constant tau_lp)
    T_bar : its slow mean, a low-pass of T_f with time constant tau_hp
    w_ref = w_set - (T_f - T_bar) / Z          (band-passed torque over the impedance)
    T_m   = clip(k_p (w_ref - w_top) + k_i int(w_ref - w_top), +-T_max)

The torque feedback is high-passed (T_f - T_bar) so that the mean speed still follows the
set-point (convergence time of order tau_hp); the inner PI must be stiff so that the top
drive really follows w_ref (soft inner gains with the impedance feedback are unstable,
Aarsnes, di Meglio & Shor 2018).  Dwars measures the string torque from the motor
torque corrected for the top-drive inertia; the drill-string model outputs it directly
(``surface_torque``).

Discretisation: the inputs are held over the step (zero-order hold); both first-order
filters advance by their exact step response, T += (1 - exp(-dt/tau)) (u - T); the PI is
:func:`rig_control.pi.pi_update` (clamping anti-windup).  ``tau_lp = 0`` means no
low-pass.  The mean-torque filter starts at ``initial_torque_mean`` (set it to the
expected steady surface torque for a start without a long speed dip).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from .base import ControlLaw, Port, Setting
from .pi import INITIAL_TORQUE, SPEED_PORTS, TORQUE_LIMIT, TORQUE_OUTPUT, PISpeedController, pi_update

__all__ = ["ZTorqueController"]


class ZTorqueController(ControlLaw):
    """Stiff PI speed loop with band-passed string-torque feedback over the pipe impedance."""

    name = "z_torque"
    description = ("Z-Torque (Dwars 2015): stiff PI whose speed reference gives way to the band-passed "
                   "string torque over the pipe's torsional impedance; motor-torque limit, clamping "
                   "anti-windup")
    inputs = SPEED_PORTS + (
        Port("surface_torque", "N.m", "Measured string torque at the top (top-drive sub)"),
    )
    outputs = TORQUE_OUTPUT
    settings = (
        Setting("kp", "N.m.s/rad", 30237.6, "Proportional gain of the stiff inner speed loop "
                "(100 Z at the schema defaults)", low=0.0),
        Setting("ki", "N.m/rad", 14.5e3, "Integral gain of the inner loop (5 s^-2 x 2900 kg.m2)", low=0.0),
        TORQUE_LIMIT,
        Setting("impedance", "N.m.s/rad", 302.4, "Torsional impedance Z = J_p sqrt(G rho) of the drill "
                "pipe (the feedback gain is 1/Z)", low=0.0, low_open=True),
        Setting("highpass_time", "s", 10.0, "Time constant tau_hp of the slow mean torque removed from "
                "the feedback (sets how fast the mean speed returns to the set-point)",
                low=0.0, low_open=True),
        Setting("lowpass_time", "s", 0.05, "Time constant tau_lp of the low-pass on the measured torque "
                "(0: none; keep it at 3 or more communication steps, the sampled feedback chatters "
                "without it)", low=0.0),
        Setting("initial_torque_mean", "N.m", 4406.8, "Initial value of the slow mean torque T_bar "
                "(default: the steady surface torque at the schema defaults)"),
        INITIAL_TORQUE,
    )
    state_names = ("integral", "torque", "torque_filtered", "torque_mean")

    @classmethod
    def _check_values(cls, values: dict[str, Any], bad: set[str]) -> list[str]:
        problems = PISpeedController._check_values.__func__(cls, values, bad)
        if not bad & {"lowpass_time", "highpass_time"} and values["lowpass_time"] >= values["highpass_time"]:
            problems.append(f"{cls.name}.lowpass_time = {values['lowpass_time']!r} s: allowed is [0, "
                            f"highpass_time = {values['highpass_time']:g}) s (the band-pass would be empty)")
        return problems

    def _prepare(self) -> None:
        s = self.settings
        self._kp, self._ki, self._limit = s["kp"], s["ki"], s["torque_limit"]
        self._inv_z = 1.0 / s["impedance"]
        self._tau_hp, self._tau_lp = s["highpass_time"], s["lowpass_time"]
        self._dt = None                    # cache of the filter factors of the last dt

    def _reset_state(self) -> None:
        t_bar, t0 = self.settings["initial_torque_mean"], self.settings["initial_torque"]
        self._x.update(integral=t0 / self._ki if self._ki > 0.0 else 0.0, torque=t0,
                       torque_filtered=t_bar, torque_mean=t_bar)

    def _factors(self, dt: float) -> tuple[float, float]:
        if dt != self._dt:
            self._a_lp = 1.0 if self._tau_lp == 0.0 else -math.expm1(-dt / self._tau_lp)
            self._a_hp = -math.expm1(-dt / self._tau_hp)
            self._dt = dt
        return self._a_lp, self._a_hp

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        x = self._x
        a_lp, a_hp = self._factors(dt)
        measured = inputs["surface_torque"]
        tf = measured if self._tau_lp == 0.0 else x["torque_filtered"]      # filtered torque at t
        w_ref = inputs["speed_setpoint"] - (tf - x["torque_mean"]) * self._inv_z
        x["integral"], x["torque"] = pi_update(x["integral"], w_ref - inputs["surface_speed"], dt,
                                               self._kp, self._ki, -self._limit, self._limit)
        x["torque_mean"] += a_hp * (tf - x["torque_mean"])
        x["torque_filtered"] = tf + a_lp * (measured - tf)

    def _outputs(self) -> dict[str, float]:
        return {"top_drive_torque": self._x["torque"]}
