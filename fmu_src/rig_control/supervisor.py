"""Stick-slip supervisor: find sustained stick-slip from the surface and answer with the cure.

Under the stiff PI the default point is bistable: once the bit sticks and slips, no
set-point the advisor gives ends it (README, docs/stability.md). What ends it is the
loop: soft_speed drills the same point smoothly (severity 0.0008 against 1.00). The
supervisor watches what a rig measures, the surface torque and surface speed
(:mod:`rig_control.stick_slip`: the bit speed estimated from them and its severity
over a sliding ``window``), and when that severity stays above ``threshold`` for
``hold_time`` seconds it

1. sets ``soft_mode`` (Boolean output, latched: it stays on until the rig is reset);
   the top drive's :class:`rig_control.supervised_speed.SupervisedSpeedController`
   then runs its soft-speed gains, bumplessly;
2. moves the speed and WOB set-points, at bounded rates (``omega_rate``, ``wob_rate``),
   to ``rescue_speed`` / ``rescue_wob`` where these are > 0: the point the severity map
   of the soft loop says is smooth when the request is not (``drillrig`` picks it from a
   map; 0, the default, keeps the request).

Before detection (and always with ``enabled = false``: monitoring only) the set-points
are the driller's request, passed through one step later (no direct feedthrough).
Outputs: ``speed_setpoint``, ``wob_setpoint``, ``soft_mode``, ``stick_slip_estimate``
(the windowed severity of the estimated bit speed) and ``detection_time`` (s; -1 until
detected).
"""
from __future__ import annotations

from typing import Any, Mapping

from . import stick_slip
from .base import ControlLaw, Port, Setting

__all__ = ["StickSlipSupervisor"]


class StickSlipSupervisor(ControlLaw):
    """Detects sustained stick-slip from surface torque and speed; engages the soft loop."""

    name = "supervisor"
    description = ("Stick-slip supervisor: estimates the bit speed from surface torque and speed, "
                   "detects sustained stick-slip over a window and engages the top drive's soft-speed "
                   "gains (and, where set, a rescue set-point)")
    inputs = (
        Port("requested_speed", "rad/s", "The driller's speed set-point"),
        Port("requested_wob", "N", "The driller's WOB set-point"),
        Port("surface_speed", "rad/s", "Measured top-drive (surface) angular speed"),
        Port("surface_torque", "N.m", "Measured string torque at the top (top-drive sub)"),
    )
    outputs = (
        Port("speed_setpoint", "rad/s", "Speed set-point for the top drive's controller"),
        Port("wob_setpoint", "N", "WOB set-point for the autodriller"),
        Port("soft_mode", "1", "True once sustained stick-slip was detected: the top drive runs its "
             "soft-speed gains (latched)", kind=bool),
        Port("stick_slip_estimate", "1", "Severity (max - min)/(2 mean) of the bit speed estimated from "
             "surface torque and speed over the window (0 until the window is full)"),
        Port("detection_time", "s", "Time sustained stick-slip was detected (-1: not yet)"),
    )
    settings = (
        Setting("torsional_stiffness", "N.m/rad", 752.3, "Static torsional stiffness k_t of the string "
                "between top and bit (pipe and collars in series; default: the schema defaults)",
                low=0.0, low_open=True),
        Setting("window", "s", 10.0, "Sliding window of the severity estimate (about 4 stick-slip periods)",
                low=0.0, low_open=True),
        Setting("filter_time", "s", 0.2, "Low-pass time constant of the estimated bit speed (0: none)", low=0.0),
        Setting("threshold", "1", 0.5, "Estimated severity above which the string sticks and slips",
                low=0.0, low_open=True),
        Setting("hold_time", "s", 5.0, "How long the estimate must stay above the threshold (sustained)",
                low=0.0),
        Setting("min_speed", "rad/s", 1.0, "Mean estimated bit speed below which nothing is detected "
                "(the string is not turning)", low=0.0),
        Setting("enabled", "", True, "False: monitor only (detect and report, never engage)", kind=bool),
        Setting("rescue_speed", "rad/s", 0.0, "Speed set-point after detection (0: keep the request)", low=0.0),
        Setting("rescue_wob", "N", 0.0, "WOB set-point after detection (0: keep the request)", low=0.0),
        Setting("omega_rate", "rad/s2", 1.0, "Largest rate of change of the speed set-point toward "
                "rescue_speed", low=0.0, low_open=True),
        Setting("wob_rate", "N/s", 2e3, "Largest rate of change of the WOB set-point toward rescue_wob",
                low=0.0, low_open=True),
        Setting("initial_speed", "rad/s", 20.0, "Speed set-point before the first step", low=0.0),
        Setting("initial_wob", "N", 44e3, "WOB set-point before the first step", low=0.0),
    )
    state_names = ("time", "speed", "wob", "above", "soft", "detected_at") + stick_slip.state_names()

    def _reset_state(self) -> None:
        x, s = self._x, self.settings
        stick_slip.reset(x)
        x["speed"], x["wob"] = s["initial_speed"], s["initial_wob"]
        x["detected_at"] = -1.0

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        x, s = self._x, self.settings
        filled = x["blocks_filled"], x["next_block"]
        stick_slip.advance(x, dt, inputs["surface_speed"], inputs["surface_torque"], s["torsional_stiffness"],
                           s["filter_time"], s["window"], s["min_speed"])
        x["time"] = t + dt
        if (x["blocks_filled"], x["next_block"]) != filled:        # a block closed: a fresh estimate
            self._judge(s["window"] / stick_slip.BLOCKS)
        self._steer(dt, inputs)

    def _judge(self, block: float) -> None:
        x, s = self._x, self.settings
        x["above"] = x["above"] + block if x["severity"] > s["threshold"] else 0.0
        if x["detected_at"] < 0.0 and x["above"] >= s["hold_time"] + block * (1.0 - 1e-9):
            x["detected_at"] = x["time"]
            x["soft"] = 1.0 if s["enabled"] else 0.0

    def _steer(self, dt: float, inputs: Mapping[str, Any]) -> None:
        x, s = self._x, self.settings
        speed, wob = float(inputs["requested_speed"]), float(inputs["requested_wob"])
        if x["soft"] == 0.0:
            x["speed"], x["wob"] = speed, wob
            return
        target_speed = s["rescue_speed"] if s["rescue_speed"] > 0.0 else speed
        target_wob = s["rescue_wob"] if s["rescue_wob"] > 0.0 else wob
        x["speed"] += _clip(target_speed - x["speed"], s["omega_rate"] * dt)
        x["wob"] += _clip(target_wob - x["wob"], s["wob_rate"] * dt)

    def _outputs(self) -> dict[str, float]:
        x = self._x
        return {"speed_setpoint": x["speed"], "wob_setpoint": x["wob"], "soft_mode": x["soft"] != 0.0,
                "stick_slip_estimate": x["severity"], "detection_time": x["detected_at"]}


def _clip(delta: float, limit: float) -> float:
    return max(-limit, min(limit, delta))
