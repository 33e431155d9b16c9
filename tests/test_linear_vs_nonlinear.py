"""The linear model (A, B) is the Jacobian of the nonlinear right-hand side at steady drilling.

Finite differences of the compiled kernel (the FMU's physics) against the matrices that the
stability module uses: A from perturbing the current state with a steady history, B from
perturbing the stored history (a constant offset of y in the past).
"""
import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring import kernel
from drillstring.delay_buffer import buffer_allocate, buffer_push, hint_allocate
from drillstring.linear import linear_model
from drillstring.simulator import Simulator

from pathlib import Path

WELL_A = Path(__file__).resolve().parents[1] / "examples" / "cases" / "well_a.toml"


def _params(changes: dict) -> DrillStringParams:
    """The paper's defaults with ``changes``; ``case = "well_a"``: Well A on bottom, drilling."""
    changes = dict(changes)
    if changes.pop("case", None) == "well_a":
        return DrillStringParams.from_toml(WELL_A).replace(**{"well.hole_depth": 2500.0, **changes})
    return DrillStringParams(**changes)


def _rhs(sim, y, history_offset=None):
    """dy/dt of the kernel at t = 0 for the linear state y (deviation from steady drilling)
    and a steady past shifted by history_offset (positions y).

    The kernel's state is [y, y', line stretch] with, in torque mode, the absolute top
    speed as the last velocity: the steady Omega is added to it and taken off the result.
    """
    lin_n = sim._n
    basis, steady = sim.basis, sim.steady
    omega, v0, h = steady.omega, steady.penetration_rate, sim.time_step
    angle_shift = pos_shift = 0.0
    nx = basis.n_axial
    if history_offset is not None:
        pos_shift = history_offset[0] + basis.eta_bit @ history_offset[1:1 + nx]
        angle_shift = sim.model.psi_bit @ history_offset[1 + nx:lin_n]
    z = np.zeros(2 * lin_n + 1)
    z[:2 * lin_n] = y
    z[2 * lin_n] = sim.z[2 * lin_n]   # the line stretch carrying H0 (block_velocity mode)
    if sim.torque_mode:
        z[2 * lin_n - 1] += omega
    times, values, meta = buffer_allocate(400)
    for k in range(399, 0, -1):  # strictly before t = 0: the current state is the newest sample
        t = -k * h
        buffer_push(times, values, meta, t, omega * t + angle_shift, omega, v0 * t + pos_shift, v0)
    dz = np.zeros_like(z)
    info = np.zeros(len(kernel.INFO_FIELDS))
    scratch = np.zeros(64)
    hint = hint_allocate(399)
    u = np.array([omega, steady.hook_load, steady.surface_torque, v0])
    status = kernel.rhs(0.0, z, 0.0, u, sim.model, times, values, meta, hint, dz, info, scratch)
    assert status == 0
    if sim.torque_mode:
        dz[lin_n - 1] -= omega   # theta is measured from Omega t
    return dz[:2 * lin_n]


@pytest.mark.parametrize("changes", [
    {},
    {"operating.omega": 35.0, "operating.wob": 60e3},
    {"mud.on_rigid_body": True, "modes.n_axial": 2, "modes.n_torsional": 2},
    {"mud.on_axial": False, "mud.n_f": 0.8},
    {"modes.mud_quadrature_nodes": 5, "mud.on_rigid_body": True},   # the mud node set of the kernel
    {"top_drive.mode": "torque"},
    {"top_drive.mode": "torque", "operating.omega": 35.0, "operating.wob": 60e3, "modes.n_torsional": 2,
     "mud.on_rigid_body": True, "top_drive.inertia": 500.0},
    # a real well: N components along a survey, buoyancy, wall contact (issue 13 point 4)
    {"case": "well_a", "operating.omega": 10.0, "operating.wob": 60e3},
    {"case": "well_a", "top_drive.mode": "torque", "modes.frequency_cutoff": 2.0, "mud.on_rigid_body": True},
    {"case": "well_a", "contact.tension_coupling": False, "contact.stribeck_speed": 0.5},
])
def test_A_and_B_are_the_jacobian_of_the_nonlinear_rhs(changes):
    params = _params(changes)
    lin = linear_model(params)
    sim = Simulator(params)
    n2 = lin.A.shape[0]
    n = n2 // 2
    z0 = np.zeros(n2)
    # scale of each coordinate for the difference step
    scale = np.concatenate([np.full(n, 1e-6), np.full(n, 1e-5)])
    jac_a = np.zeros_like(lin.A)
    for j in range(n2):
        dz = np.zeros(n2)
        dz[j] = scale[j]
        jac_a[:, j] = (_rhs(sim, z0 + dz) - _rhs(sim, z0 - dz)) / (2 * scale[j])
    jac_b = np.zeros_like(lin.B)
    for j in range(n):
        off = np.zeros(n)
        off[j] = scale[j]
        jac_b[:, j] = (_rhs(sim, z0, off) - _rhs(sim, z0, -off)) / (2 * scale[j])
    # compare column by column, relative to each column's size
    for ref, fd, name in ((lin.A, jac_a, "A"), (lin.B, jac_b, "B")):
        for j in range(ref.shape[1]):
            tol = 1e-5 * max(np.abs(ref[:, j]).max(), 1e-9)
            err = np.abs(fd[:, j] - ref[:, j]).max()
            assert err <= tol, f"{name}[:, {lin.names[j]}]: max |FD - linear| = {err:.3e} > {tol:.3e}"


@pytest.mark.parametrize("changes", [{}, {"top_drive.mode": "torque"}, {"hoisting.mode": "block_velocity"},
                                     {"case": "well_a"}, {"case": "well_a", "top_drive.mode": "torque"}])
def test_steady_state_is_an_equilibrium_of_the_nonlinear_model(changes):
    sim = Simulator(_params(changes))
    dz = _rhs(sim, np.zeros(2 * sim._n))
    assert np.abs(dz).max() < 1e-9
