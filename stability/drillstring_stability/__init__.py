"""drillstring_stability: stability charts of steady drilling by semi-discretization.

Depends on :mod:`drillstring` (the same parameter schema, modal matrices and laws as the
FMU's nonlinear model); matplotlib is imported only by the plotting and report modules.
"""
from .semidiscretization import (semidiscretization_matrix, spectral_radius, multipliers,
                                 dominant_root, spectral_radius_batch, dominant_root_batch,
                                 step_matrices)
from .analysis import (linearize, analyze_point, analyze_points, PointStability, GridStability,
                       DEFAULT_P)

__all__ = ["semidiscretization_matrix", "spectral_radius", "multipliers", "dominant_root",
           "spectral_radius_batch", "dominant_root_batch", "step_matrices", "linearize",
           "analyze_point", "analyze_points", "PointStability", "GridStability", "DEFAULT_P"]

# stability charts, imported on first use (PEP 562): the point analysis alone (what
# drillstring.fmu's margin outputs run, drillstring_stability.margin) loads no chart code
_CHART_NAMES = ("StabilityChart", "compute_chart", "find_upper_boundary", "find_low_speed_boundary",
                "evaluate_points")
__all__ += list(_CHART_NAMES)


def __getattr__(name):
    if name in _CHART_NAMES:
        from . import chart
        return getattr(chart, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
