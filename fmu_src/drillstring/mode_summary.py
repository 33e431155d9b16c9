"""The modes the model uses, as a table a drilling engineer reads (``modes`` command)."""
from __future__ import annotations

import math

from .model import modal_basis
from .params import DrillStringParams

__all__ = ["BOUNDARY_CONDITIONS", "mode_summary"]

BOUNDARY_CONDITIONS = {
    "torsional": "top held (the surface speed imposed, Eq. 14), bit free (off bottom: no bit torque)",
    "axial": "top free (the hook load, a force, Eq. 38), bit free (off bottom: no bit force)",
}


def mode_summary(params: DrillStringParams) -> dict:
    """Natural frequencies (Hz) of the modal basis of ``params`` with the boundary conditions
    they assume, the resolution (mode counts, cut-off, nodes) and the string's sections."""
    basis = modal_basis(params)
    sections = basis.sections
    if sections is None:          # the paper's two sections
        g = params.geometry
        names, lengths = ("drill pipe", "drill collars"), (g.pipe_length, g.collar_length)
    else:
        names, lengths = sections.names, tuple(float(x) for x in sections.lengths)
    return {
        "torsional_hz": [float(w) / (2.0 * math.pi) for w in basis.torsional.frequency],
        "axial_hz": [float(w) / (2.0 * math.pi) for w in basis.axial.frequency],
        "boundary_conditions": dict(BOUNDARY_CONDITIONS),
        "n_torsional": int(basis.n_torsional), "n_axial": int(basis.n_axial),
        "frequency_cutoff_hz": params.modes.frequency_cutoff,
        "quadrature_nodes": int(len(basis.x_nodes)), "mud_contact_nodes": int(len(basis.mud_x)),
        "string_length": float(basis.L), "well_case": params.well is not None,
        "sections_from_the_top": [{"name": n, "length": float(L)} for n, L in zip(names, lengths)],
        "units": {"torsional_hz": "Hz", "axial_hz": "Hz", "string_length": "m", "length": "m"},
    }
