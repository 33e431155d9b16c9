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
