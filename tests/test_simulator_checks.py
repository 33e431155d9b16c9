"""Issue 16 point 3: the simulator checks before it moves; the hanging string's Newton solve
converges to a tolerance or says why not; the state layout in one place; a public info."""
import math

import numpy as np
import pytest

from drillstring import DrillStringParams, kernel
from drillstring import simulator as simulator_module
from drillstring.layout import StateLayout, state_layout
from drillstring.linear import linear_model
from drillstring.simulator import SimulationError, Simulator, simulate

STICK_SLIP = {"operating.omega": 40.0, "operating.wob": 100e3, "simulation.bit_speed_perturbation": -1.0}


def _assert_state_unchanged(sim, before):
    after = sim.get_state()
    assert after.keys() == before.keys()
    for key in before:
        assert np.array_equal(after[key], before[key], equal_nan=True), key
    assert sim.failed == ""


def _stepped(params=STICK_SLIP):
    sim = Simulator(DrillStringParams(**params))
    sim.step(0.3)
    return sim


@pytest.mark.parametrize("lengths", [[0.01, 0.01, -0.01], [0.01, math.nan], [0.01, 0.01, 0.01, math.inf],
                                     [0.01, 0.0]])
def test_run_intervals_with_a_bad_later_length_leaves_the_state_bitwise_unchanged(lengths):
    sim = _stepped()
    before = sim.get_state()
    record = np.full((len(lengths) + 1, len(kernel.INFO_FIELDS)), -7.0)
    with pytest.raises(ValueError, match="interval lengths must be finite numbers > 0 s: interval"):
        sim.run_intervals(lengths, record)
    _assert_state_unchanged(sim, before)
    assert np.all(record == -7.0)
    # and it steps on as if nothing had been asked
    fresh = _stepped()
    r1 = np.zeros((3, len(kernel.INFO_FIELDS)))
    r2 = np.zeros((3, len(kernel.INFO_FIELDS)))
    sim.run_intervals([0.01, 0.02], r1)
    fresh.run_intervals([0.01, 0.02], r2)
    assert np.array_equal(r1[1:], r2[1:])


@pytest.mark.parametrize("bad", [
    dict(record_rows=2),                         # one row short for 2 intervals
    dict(record_cols=3),
    dict(record_dtype=np.float32),
    dict(record_list=True),
    dict(hook_load=1e12),
    dict(omega_top=math.nan),
    dict(block_velocity=100.0),
])
def test_run_intervals_refuses_a_bad_record_or_input_before_it_moves(bad):
    sim = _stepped()
    before = sim.get_state()
    lengths = [0.01, 0.01]
    rows = bad.get("record_rows", len(lengths) + 1)
    cols = bad.get("record_cols", len(kernel.INFO_FIELDS))
    record = np.zeros((rows, cols), dtype=bad.get("record_dtype", np.float64))
    if bad.get("record_list"):
        record = record.tolist()
    inputs = {k: v for k, v in bad.items() if not k.startswith("record")}
    with pytest.raises(ValueError) as err:
        sim.run_intervals(lengths, record, **inputs)
    text = str(err.value)
    assert ("record" in text) if any(k.startswith("record") for k in bad) else (next(iter(inputs)) in text)
    _assert_state_unchanged(sim, before)


def test_run_intervals_after_a_failure_raises_without_moving():
    sim = _stepped()
    sim._failed = "a blow-up at t = 1 s"
    before = sim.get_state()
    with pytest.raises(SimulationError, match="failed earlier"):
        sim.run_intervals([0.01, 0.01], np.zeros((3, len(kernel.INFO_FIELDS))))
    assert np.array_equal(sim.get_state()["z"], before["z"]) and sim.time == before["time"][0]


@pytest.mark.parametrize("method", ["step_to", "advance_to"])
@pytest.mark.parametrize("t_end, start_time, name", [(math.inf, 0.0, "t_end"), (math.nan, 0.0, "t_end"),
                                                     (1.0, math.nan, "start_time"),
                                                     (1.0, -math.inf, "start_time")])
def test_step_to_and_advance_to_refuse_an_end_time_that_is_not_a_number(method, t_end, start_time, name):
    sim = _stepped()
    nominal = sim.nominal_inputs
    before = sim.get_state()
    with pytest.raises(ValueError, match=f"{name} = "):
        getattr(sim, method)(t_end, 0.01, nominal["omega_top"], nominal["hook_load"],
                             nominal["top_drive_torque"], nominal["block_velocity"], start_time)
    _assert_state_unchanged(sim, before)
    # every problem at once: a bad input is named beside the bad time
    with pytest.raises(ValueError, match="hook_load = "):
        getattr(sim, method)(t_end, 0.01, nominal["omega_top"], 1e12, 0.0, 0.0, start_time)
    _assert_state_unchanged(sim, before)


@pytest.mark.parametrize("args", [dict(dt=-1.0), dict(dt=math.nan), dict(omega_top=1e9),
                                  dict(hook_load=math.inf)])
def test_step_and_step_to_refuse_bad_arguments_before_they_move(args):
    sim = _stepped()
    before = sim.get_state()
    nominal = sim.nominal_inputs
    dt = args.get("dt", 0.01)
    with pytest.raises(ValueError):
        sim.step(dt, args.get("omega_top"), args.get("hook_load"))
    _assert_state_unchanged(sim, before)
    with pytest.raises(ValueError):
        sim.step_to(math.nan if "dt" in args else sim.time + 0.01, dt, args.get("omega_top", nominal["omega_top"]),
                    args.get("hook_load", nominal["hook_load"]), 0.0, 0.0)
    _assert_state_unchanged(sim, before)


@pytest.mark.parametrize("status, done, length", [(0, 0, 0.01), (99, 0, 0.01), (kernel.STATUS_GROW, -1, 0.01),
                                                  (kernel.STATUS_GROW, 10 ** 6, 0.01),
                                                  (kernel.STATUS_GROW, 0, math.inf),
                                                  (kernel.STATUS_GROW, 0, -0.01)])
def test_finish_step_refuses_a_result_no_step_gives(status, done, length):
    sim = _stepped()
    before = sim.get_state()
    with pytest.raises(ValueError, match="finish_step"):
        sim.finish_step(status, done, length)
    _assert_state_unchanged(sim, before)


HANGING = [{"hoisting.initial_clearance": 1.0},
           {"top_drive.mode": "torque", "hoisting.initial_clearance": 1.0},
           {"hoisting.mode": "block_velocity", "hoisting.initial_clearance": 0.1},
           {"top_drive.mode": "torque", "hoisting.mode": "block_velocity", "hoisting.initial_clearance": 0.1}]


@pytest.mark.parametrize("case", HANGING)
def test_the_hanging_string_is_solved_to_the_residual_tolerance(case):
    sim = Simulator(DrillStringParams(**case))
    assert 1 <= sim._hang_iterations < simulator_module.HANG_MAX_ITERATIONS
    assert sim._hang_residual <= simulator_module.HANG_TOLERANCE * 100.0
    # the string hangs still: every elastic acceleration (and the rigid body's, held by the
    # line in block_velocity mode) vanishes at the solved state
    lay = sim.layout
    sim2 = Simulator(DrillStringParams(**case))
    dz = np.zeros_like(sim2.z)
    sim2._history_far_below()
    z = np.zeros(lay.size)          # at rest: the speeds 0 (x' = -V0), the solved positions
    z[lay.drift_speed] = -sim2.steady.penetration_rate
    z[lay.elastic] = sim.z[lay.elastic]
    z[lay.line_stretch] = sim.z[lay.line_stretch]
    kernel.rhs(0.0, z, 0.0, sim2._nominal, sim2.model, sim2.times, sim2.values, sim2.meta, sim2.hint, dz,
               np.zeros(len(kernel.INFO_FIELDS)), sim2._work[5])
    assert np.abs(dz[lay.speed(lay.elastic)]).max() < 1e-9
    if sim2.block_mode:
        assert abs(dz[lay.drift_speed]) < 1e-9


def test_the_hanging_string_raises_with_the_residual_when_newton_does_not_converge(monkeypatch):
    monkeypatch.setattr(simulator_module, "HANG_MAX_ITERATIONS", 1)
    with pytest.raises(SimulationError, match=r"did not converge: largest residual [0-9.e+-]+ after 1 Newton"):
        Simulator(DrillStringParams(**HANGING[0]))
    monkeypatch.setattr(simulator_module, "HANG_MAX_ITERATIONS", 20)
    Simulator(DrillStringParams(**HANGING[0]))


@pytest.mark.parametrize("case", [{}, {"top_drive.mode": "torque"}, {"hoisting.mode": "block_velocity"},
                                  {"top_drive.mode": "torque", "hoisting.mode": "block_velocity",
                                   "modes.n_axial": 2, "modes.n_torsional": 2}])
def test_the_state_layout_is_the_kernels(case):
    """The layout's offsets are those the compiled kernel indexes: positions move at their
    speeds, the top speed is the surface speed, the line stretch is the last entry."""
    sim = Simulator(DrillStringParams(**case))
    lay = sim.layout
    assert isinstance(lay, StateLayout) and lay == state_layout(sim.basis.n_axial, sim.basis.n_torsional,
                                                                 sim.torque_mode)
    assert lay.size == len(sim.z) and lay.n == sim._n and lay.n_torsional_coordinates == sim.model.psi.shape[0]
    rng = np.random.default_rng(1)
    z = sim.z + 1e-4 * rng.standard_normal(len(sim.z))
    dz = np.zeros_like(z)
    info = np.zeros(len(kernel.INFO_FIELDS))
    kernel.rhs(0.0, z, sim.theta[0], sim._u, sim.model, sim.times, sim.values, sim.meta, sim.hint, dz, info,
               sim._work[5])
    positions = range(lay.n)
    assert np.array_equal(dz[list(positions)], z[[lay.speed(i) for i in positions]])
    assert np.array_equal(dz[lay.axial], z[lay.axial_speeds])
    assert np.array_equal(dz[lay.torsional], z[lay.torsional_speeds])
    assert lay.torsional_speeds.start == sim._jump_start
    if sim.torque_mode:
        assert info[kernel.I_SURFACE_SPEED] == z[lay.top_speed]
        assert lay.top_angle == lay.n - 1
    else:
        with pytest.raises(ValueError):
            lay.top_angle
    if sim.block_mode:
        # the line's force is its stiffness times the stretch (the kernel's S_LINE_STIFFNESS)
        assert info[kernel.I_LINE_FORCE] == pytest.approx(
            sim.model.scalars[kernel.S_LINE_STIFFNESS] * z[lay.line_stretch]
            + sim.model.scalars[kernel.S_LINE_DAMPING] * dz[lay.line_stretch], rel=1e-12)
    lin = linear_model(sim.params)
    assert lin.A.shape == (lay.linear_size, lay.linear_size) and lin.B.shape == (lay.linear_size, lay.n)
    assert len(lin.names) == lay.linear_size and lin.names[lay.drift] == "x"
    assert lin.names[lay.axial.start] == "r1" and lin.names[lay.torsional.start] == "s1"


def test_info_is_a_public_copy_and_simulate_records_it():
    params = DrillStringParams(**STICK_SLIP)
    sim = Simulator(params)
    info = sim.info
    assert info.shape == (len(kernel.INFO_FIELDS),)
    assert np.array_equal(info, sim._info) and info is not sim._info
    info[:] = -1.0
    assert not np.array_equal(sim.info, info)     # a copy: the simulator's is untouched
    result = simulate(params, 0.2, output_interval=0.05)
    start = Simulator(params).info
    assert result.bit_speed[0] == start[kernel.I_BIT_SPEED] and result.wob[0] == start[kernel.I_WOB]
    # callable inputs take the per-step path (it records sim.info too)
    stepped = simulate(params, 0.2, output_interval=0.05, omega_top=lambda t: params.operating.omega)
    np.testing.assert_array_equal(stepped.bit_speed, result.bit_speed)
