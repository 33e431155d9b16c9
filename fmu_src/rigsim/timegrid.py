"""The communication-step grid of a run: one check for the FMPy master and the Ecos runner."""
from __future__ import annotations

import math

__all__ = ["communication_steps"]


def communication_steps(t_start: float, t_end: float, step: float) -> int:
    """The number of communication steps of ``step`` seconds from ``t_start`` to ``t_end``.

    Raises
    ------
    ValueError
        unless ``step`` is a finite number > 0 and ``t_end - t_start`` a positive whole
        number of steps (to 1e-9 of ``max(1, |t_end|)``).
    """
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ValueError(f"communication step {step!r} s: must be a finite number > 0")
    span = t_end - t_start
    if not math.isfinite(span):
        raise ValueError(f"t_end - t_start = {span:g} s must be a positive multiple "
                         f"of the communication step {step:g} s")
    n_steps = int(round(span / step))
    if n_steps < 1 or abs(t_start + n_steps * step - t_end) > 1e-9 * max(1.0, abs(t_end)):
        raise ValueError(f"t_end - t_start = {span:g} s must be a positive multiple "
                         f"of the communication step {step:g} s")
    return n_steps
