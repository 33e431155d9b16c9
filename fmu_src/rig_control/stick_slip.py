"""Stick-slip seen from the surface: what a rig measures (surface torque and speed), not the bit.

A rig measures the top-drive speed w_top and the string torque T at the top (the
top-drive sub).  Seen as one torsional spring of stiffness k_t between the top and the
bit (the string's static torsional stiffness, pipe and collars in series), the twist is
T / k_t, so the bit turns at

    w_bit_est = w_top - (dT/dt) / k_t

(the first mode's quasi-static picture: under a stiff speed loop w_top is nearly
constant and the whole stick-slip cycle is in the torque).  The estimate is low-passed
(first order, ``filter_time``: the higher modes and the sampled derivative's noise out,
the first mode in) and summarised over a sliding ``window`` as a severity like the
bit-speed one, (max - min) / (2 mean) of w_bit_est.  The window is kept as
:data:`BLOCKS` blocks of ``window / BLOCKS`` seconds (min, max, mean of each), so the
state is a fixed set of floats; the severity is refreshed at each block's end and is 0
until the window is full, or while the mean estimate is below ``min_speed`` (a string
that does not turn has no stick-slip to find).

Measured (plain-Python loop of the string from rest at the default point, 10 ms steps,
the tuned 10.1 s window and 0.2 s filter): under the stiff PI the estimate reads 1.04 to
1.13 over 20-120 s where the bit's own severity is 0.98-1.03; under soft_speed, once its
start has decayed (bit severity 0.0002 over 40-60 s), 0.019 from 30 s and 0.002 from
40 s; steady drilling under the stiff PI stays below 0.05 (``tests/test_supervisor.py``).

Plain Python: the functions act on a law's state dict (names from :func:`state_names`).
"""
from __future__ import annotations

import math

__all__ = ["BLOCKS", "state_names", "reset", "advance", "severity"]

#: blocks the sliding window is kept in
BLOCKS = 10


def state_names() -> tuple[str, ...]:
    """Names of the floats the estimate keeps in a law's state."""
    blocks = tuple(f"block_{k}_{i}" for i in range(BLOCKS) for k in ("min", "max", "mean"))
    return ("primed", "last_torque", "estimate", "block_time", "cur_min", "cur_max", "cur_sum",
            "cur_time", "blocks_filled", "next_block", "severity") + blocks


def reset(x: dict) -> None:
    """The estimate's part of the initial state: nothing measured yet."""
    for name in state_names():
        x[name] = 0.0
    _open_block(x)


def _open_block(x: dict) -> None:
    # an empty block: cur_time = 0, its bounds set by its first sample (no inf: the state is JSON)
    x["cur_min"], x["cur_max"], x["cur_sum"], x["cur_time"] = 0.0, 0.0, 0.0, 0.0


def advance(x: dict, dt: float, surface_speed: float, surface_torque: float, stiffness: float,
            filter_time: float, window: float, min_speed: float) -> None:
    """One communication step of the estimate with the measurements held at their values at t."""
    if x["primed"] == 0.0:
        rate = 0.0
        x["estimate"] = surface_speed
        x["primed"] = 1.0
    else:
        rate = (surface_torque - x["last_torque"]) / dt
    x["last_torque"] = surface_torque
    raw = surface_speed - rate / stiffness
    a = 1.0 if filter_time == 0.0 else -math.expm1(-dt / filter_time)
    x["estimate"] += a * (raw - x["estimate"])
    _add_sample(x, x["estimate"], dt)
    if x["cur_time"] >= window / BLOCKS * (1.0 - 1e-9):
        _close_block(x, min_speed)


def _add_sample(x: dict, value: float, dt: float) -> None:
    if x["cur_time"] == 0.0:
        x["cur_min"] = x["cur_max"] = value
    else:
        x["cur_min"], x["cur_max"] = min(x["cur_min"], value), max(x["cur_max"], value)
    x["cur_sum"] += value * dt
    x["cur_time"] += dt


def _close_block(x: dict, min_speed: float) -> None:
    i = int(x["next_block"])
    x[f"block_min_{i}"], x[f"block_max_{i}"] = x["cur_min"], x["cur_max"]
    x[f"block_mean_{i}"] = x["cur_sum"] / x["cur_time"]
    x["next_block"] = float((i + 1) % BLOCKS)
    x["blocks_filled"] = min(float(BLOCKS), x["blocks_filled"] + 1.0)
    _open_block(x)
    x["severity"] = severity(x, min_speed)


def severity(x: dict, min_speed: float) -> float:
    """(max - min) / (2 mean) of the estimated bit speed over the full window; 0 before the
    window is full or while the mean is below ``min_speed``."""
    if x["blocks_filled"] < BLOCKS:
        return 0.0
    lows = [x[f"block_min_{i}"] for i in range(BLOCKS)]
    highs = [x[f"block_max_{i}"] for i in range(BLOCKS)]
    mean = sum(x[f"block_mean_{i}"] for i in range(BLOCKS)) / BLOCKS
    if mean < min_speed:
        return 0.0
    return (max(highs) - min(lows)) / (2.0 * mean)
