"""Section properties of a tube (pipe, collar, a case's component): one copy of each formula.

Plain Python (no numpy): :mod:`drillstring.model` (the paper's two sections),
:mod:`drillstring.well` (a case's components) and ``rig_control.tuning`` (the pipe's
torsional impedance, the string's axial stiffness) use them.
"""
from __future__ import annotations

import math

__all__ = ["annulus_area", "polar_moment"]


def annulus_area(outer_diameter: float, inner_diameter: float) -> float:
    """Cross-section area of a tube, pi (Do^2 - Di^2) / 4 (m2)."""
    return math.pi / 4.0 * (outer_diameter ** 2 - inner_diameter ** 2)


def polar_moment(outer_diameter: float, inner_diameter: float) -> float:
    """Polar moment of area of a tube, J = pi (Do^4 - Di^4) / 32 (m4)."""
    return math.pi / 32.0 * (outer_diameter ** 4 - inner_diameter ** 4)
