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

# stability charts (no matplotlib import here: plotting lives in .plotting)
from .chart import (StabilityChart, compute_chart, find_upper_boundary,  # noqa: E402
                    find_low_speed_boundary, evaluate_points)

__all__ += ["StabilityChart", "compute_chart", "find_upper_boundary", "find_low_speed_boundary",
            "evaluate_points"]
