"""The Galerkin matrices of the axial and torsional weak forms (paper Eqs. 49-50), one copy
for the paper's two sections (:mod:`drillstring.model`) and a well case's components
(:mod:`drillstring.well_model`)."""
from __future__ import annotations

import numpy as np

__all__ = ["galerkin_matrices"]


def galerkin_matrices(w, eta, deta, psi, dpsi, axial_inertia, axial_stiffness, rotary_inertia,
                      torsional_stiffness) -> dict[str, np.ndarray]:
    """M1, K1, C2, K2 (axial) and M2, K4, C4, K5 (torsional) on the quadrature ``w`` (q,)
    with the shapes and slopes (n, q) and the per-length properties at the nodes (q,):
    rho A (mass), EA, rho J (rotary inertia), GJ."""
    def gram(f, a, b):  # integral f a b^T
        return (a * (f * w)) @ b.T

    # Galerkin of Eq. (20): rho A [u_tt + 2 u_r' u_xt + u_r'' (1 + u_x) + u_r'^2 u_xx] = EA u_xx ...
    return {
        "M1": gram(axial_inertia, eta, eta),
        "K1": gram(axial_stiffness, deta, deta),      # int EA eta' eta'^T (weak form, free ends)
        "C2": gram(axial_inertia, eta, deta),         # int rho A eta eta'^T  (also K3)
        "K2": -gram(axial_inertia, deta, deta),       # int rho A eta eta''^T by parts (junction terms cancel
                                                      # when the sections share one wave speed)
        "M2": gram(rotary_inertia, psi, psi),
        "K4": gram(torsional_stiffness, dpsi, dpsi),
        "C4": gram(rotary_inertia, psi, dpsi),        # also K6
        "K5": -gram(rotary_inertia, dpsi, dpsi),
    }
