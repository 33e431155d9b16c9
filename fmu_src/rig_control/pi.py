"""PI speed controller of the top drive: the stiff industrial baseline of stick-slip.

The top drive's motor torque (after the gearbox) is

    T_m = clip(k_p e + k_i I, -T_max, T_max),   e = w_set - w_top,   dI/dt = e

sampled every communication step: over ``[t, t + dt]`` the error is held at its value at
``t`` (zero-order hold), so the integral advances exactly by ``e(t) dt`` and the torque
valid at ``t + dt`` is computed from ``e(t)`` and ``I(t + dt)`` (no direct feedthrough;
one step of computation delay, as in a drive's digital speed loop).

Anti-windup: **clamping** (conditional integration).  When the error pushes the unclipped
torque beyond the motor limit, the integral advances only as far as keeps k_p e + k_i I
within the limit, and is frozen if the proportional part alone is beyond it; otherwise it
integrates.  The integral therefore never winds up while the motor is saturated, and the
loop leaves saturation as soon as the error changes sign.

Stiff tuning (the default of :func:`rig_control.tuning.pi_settings`): a speed loop of
bandwidth k_p / J_td = 50 rad/s with its integral corner k_i / k_p = 5 rad/s a decade below,
k_p = 145 kN.m.s/rad (480 Z, Z = J_p sqrt(G rho) the drill pipe's torsional impedance) and
k_i = 725 kN.m/rad at the schema defaults.  Since |k_p + i (w J_td - k_i / w)| >> Z the top
drive reflects torsional waves arriving from the string (reflection coefficient near 1):
the classic cause of stick-slip.
"""
from __future__ import annotations

from typing import Any, Mapping

from .base import ControlLaw, Port, Setting

__all__ = ["PISpeedController", "pi_update", "SPEED_PORTS", "TORQUE_OUTPUT"]


def pi_update(integral: float, error: float, dt: float, kp: float, ki: float,
              low: float, high: float) -> tuple[float, float]:
    """One sampled PI step with clamping anti-windup and output limits [low, high].

    Parameters
    ----------
    integral : float
        Integral of the error at ``t``.
    error : float
        Error held over the step.
    dt : float
        Step (s).
    kp, ki : float
        Proportional and integral gains (output per error, per integrated error).
    low, high : float
        Output limits (low <= high).

    Returns
    -------
    integral, output : float
        The integral at ``t + dt`` and the clipped output valid at ``t + dt``.  Clamping:
        when the error drives the unclipped output beyond a limit, the integral advances
        only as far as keeps ``kp e + ki I`` within that limit (never beyond it, and never
        backwards: it is frozen if the proportional part alone is already beyond).
    """
    candidate = integral + error * dt
    u = kp * error + ki * candidate
    if u > high and error > 0.0:
        # clamp: integrate only up to the limit, never beyond it, never backwards
        if ki > 0.0:
            candidate = max(integral, min(candidate, (high - kp * error) / ki))
        u = kp * error + ki * candidate
    elif u < low and error < 0.0:
        if ki > 0.0:
            candidate = min(integral, max(candidate, (low - kp * error) / ki))
        u = kp * error + ki * candidate
    if u > high:
        u = high
    elif u < low:
        u = low
    return candidate, u


SPEED_PORTS = (
    Port("speed_setpoint", "rad/s", "Top-drive speed set-point"),
    Port("surface_speed", "rad/s", "Measured top-drive (surface) angular speed"),
)
TORQUE_OUTPUT = (
    Port("top_drive_torque", "N.m", "Motor torque command of the top drive (after the gearbox), "
         "clipped to +-torque_limit"),
)
#: the settings every speed controller of the top drive has (pi, soft_speed, z_torque)
TORQUE_LIMIT = Setting("torque_limit", "N.m", 40e3, "Motor torque limit (top_drive.torque_limit)",
                       low=0.0, low_open=True)
INITIAL_TORQUE = Setting("initial_torque", "N.m", 4406.8, "Torque command before the first step (default: "
                         "the steady surface torque at the schema defaults, a bumpless start); must be "
                         "within +-torque_limit and needs ki > 0 unless it is 0")


class PISpeedController(ControlLaw):
    """PI speed controller of the top drive with a motor-torque limit and clamping anti-windup.

    Settings: ``kp`` (N.m.s/rad), ``ki`` (N.m/rad), ``torque_limit`` (N.m), ``initial_torque``
    (N.m, the torque before the first step; the integral starts at initial_torque / ki so
    the start is bumpless).  State: ``integral`` (rad), ``torque`` (N.m).
    """

    name = "pi"
    description = ("PI speed controller of the top drive (stiff industrial tuning), motor-torque "
                   "limit, clamping anti-windup")
    inputs = SPEED_PORTS
    outputs = TORQUE_OUTPUT
    settings = (
        Setting("kp", "N.m.s/rad", 145e3, "Proportional gain (stiff: 50 s^-1 x top-drive inertia "
                "2900 kg.m2, 480 x the pipe's torsional impedance at the schema defaults)", low=0.0),
        Setting("ki", "N.m/rad", 725e3, "Integral gain (stiff: 5 s^-1 x kp)", low=0.0),
        TORQUE_LIMIT,
        INITIAL_TORQUE,
    )
    state_names = ("integral", "torque")

    @classmethod
    def _check_values(cls, values: dict[str, Any], bad: set[str]) -> list[str]:
        problems = []
        if not bad & {"kp", "ki"} and values["kp"] == 0.0 and values["ki"] == 0.0:
            problems.append(f"{cls.name}.kp = 0 N.m.s/rad and {cls.name}.ki = 0 N.m/rad: at least one "
                            "gain must be > 0 (the law would never act)")
        if not bad & {"initial_torque", "torque_limit", "ki"}:
            t0, lim = values["initial_torque"], values["torque_limit"]
            if abs(t0) > lim:
                problems.append(f"{cls.name}.initial_torque = {t0!r} N.m: allowed is a finite number in "
                                f"[-{lim:g}, {lim:g}] N.m (within +-torque_limit)")
            elif t0 != 0.0 and values["ki"] == 0.0:
                problems.append(f"{cls.name}.initial_torque = {t0!r} N.m: needs ki > 0 (the integral "
                                "carries it); allowed with ki = 0 is 0")
        return problems

    def _prepare(self) -> None:
        s = self.settings
        self._kp, self._ki, self._limit = s["kp"], s["ki"], s["torque_limit"]

    def _reset_state(self) -> None:
        t0 = self.settings["initial_torque"]
        self._x["integral"] = t0 / self._ki if self._ki > 0.0 else 0.0
        self._x["torque"] = t0

    def _error(self, inputs: Mapping[str, Any], dt: float) -> float:
        return inputs["speed_setpoint"] - inputs["surface_speed"]

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        x = self._x
        x["integral"], x["torque"] = pi_update(x["integral"], self._error(inputs, dt), dt,
                                               self._kp, self._ki, -self._limit, self._limit)

    def _outputs(self) -> dict[str, float]:
        return {"top_drive_torque": self._x["torque"]}
