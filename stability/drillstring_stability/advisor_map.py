"""The chart an advisor steers by, as plain data (``rig_control.advisor.Advisor``'s ``chart``).

Kept apart from :mod:`drillstring_stability.margin` (what ``drillstring.fmu`` runs behind
its margin outputs), so that the FMU bundles only the point analysis, not the charts.
"""
from __future__ import annotations

import numpy as np

from drillstring import DrillStringParams
from drillstring.model import bit_rock_constants

from .analysis import DEFAULT_P, top_boundary_text
from .chart import compute_chart

__all__ = ["stability_map"]


def stability_map(params: DrillStringParams, omega_min: float, omega_max: float, wob_min: float,
                  wob_max: float, n_omega: int = 41, n_wob: int = 41, p: int = DEFAULT_P) -> dict:
    """The chart an advisor steers by, as plain data (rig_control.advisor.Advisor's ``chart``).

    A :func:`~drillstring_stability.compute_chart` over the rig's limits: ``omega`` (rad/s)
    and ``wob`` (N) node lists, ``growth_rate`` rows (one per wob) of floats (NaN where
    there is no cutting), the bit-rock constants that give the depth of cut
    (``cut_force`` = a eps zeta N/m, ``friction_load`` = sigma a l N, Eq. 18) and
    ``top_boundary``, the assumption of the chart.
    """
    bit = bit_rock_constants(params)
    wob_low = max(wob_min, bit.friction_force * 1.001)
    chart = compute_chart(params, np.linspace(max(omega_min, 0.5), omega_max, n_omega),
                          np.linspace(wob_low, wob_max, n_wob), p)
    return {"omega": [float(v) for v in chart.omega], "wob": [float(v) for v in chart.wob],
            "growth_rate": [[float(v) for v in row] for row in chart.growth_rate],
            "cut_force": float(bit.cut_force), "friction_load": float(bit.friction_force),
            "top_boundary": top_boundary_text(params)}
