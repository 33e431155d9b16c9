"""Nonlinear simulator: steady drilling, step independence, convergence, state, bad input, memory."""
import math

import numpy as np
import pytest

from drillstring import DrillStringParams, ParameterError, steady_state
from drillstring.simulator import MAX_BUFFER_GROWTH, SimulationError, Simulator, simulate

STEADY = {"simulation.bit_speed_perturbation": 0.0}
STICK_SLIP = {"operating.omega": 40.0, "operating.wob": 100e3, "simulation.bit_speed_perturbation": -1.0}


def test_steady_drilling_is_exact():
    params = DrillStringParams(**STEADY)
    st = steady_state(params)
    r = simulate(params, 5.0, output_interval=0.05)
    np.testing.assert_allclose(r.bit_speed, params.operating.omega, rtol=1e-10)
    np.testing.assert_allclose(r.wob, params.operating.wob, rtol=1e-10)
    np.testing.assert_allclose(r.tob, st.bit_torque, rtol=1e-9)
    np.testing.assert_allclose(r.delay, 2 * math.pi / (4 * params.operating.omega), rtol=1e-9)
    np.testing.assert_allclose(r.depth_of_cut, st.depth_of_cut, rtol=1e-9)
    np.testing.assert_allclose(r.bit_depth, st.penetration_rate * r.time, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.bit_velocity, st.penetration_rate, rtol=1e-9)
    # torque at the top = bit torque + steady mud torque along the string
    np.testing.assert_allclose(r.surface_torque, st.bit_torque + st.mud_torque, rtol=1e-9)
    assert not r.stuck.any() and not r.off_bottom.any()


def test_results_do_not_depend_on_the_communication_step():
    params = DrillStringParams(**STICK_SLIP)
    fine = simulate(params, 6.0, output_interval=0.001)
    coarse = simulate(params, 6.0, output_interval=0.05)
    assert fine.stuck.any(), "the run must go through stick phases"
    for name in ("bit_speed", "wob", "tob", "depth_of_cut", "delay", "bit_depth"):
        a, b = fine.outputs[name][::50], coarse.outputs[name]
        scale = np.abs(a).max()
        assert np.abs(a - b).max() <= 1e-8 * scale, name


def test_odd_communication_steps_agree_within_integration_tolerance():
    params = DrillStringParams(**STICK_SLIP)
    ref = simulate(params, 3.0, output_interval=0.03)
    odd = simulate(params, 3.0, output_interval=0.0075)   # 8 internal steps of 0.9375 ms
    diff = np.abs(ref.bit_speed - odd.bit_speed[::4]).max()
    assert diff < 1e-2 * params.operating.omega


def _run(time_step, t_end=4.0, changes=STICK_SLIP):
    # the fixed step's convergence (the default "auto" is bs3_adaptive, whose time_step is its first step)
    params = DrillStringParams(**{**changes, "simulation.time_step": time_step, "simulation.integrator": "bs3"})
    return simulate(params, t_end, output_interval=0.01)


def test_convergence_in_the_internal_step_smooth_regime():
    changes = {"operating.omega": 40.0, "operating.wob": 100e3, "simulation.bit_speed_perturbation": -0.3}
    ref = _run(0.25e-3, changes=changes)
    errors = [np.abs(_run(h, changes=changes).bit_speed - ref.bit_speed).max() for h in (4e-3, 2e-3)]
    assert not ref.stuck.any()
    # RK4 is fourth order, but the initial kick is a velocity jump that the delay carries to
    # t = tau, 2 tau, ... (derivative discontinuities of the DDE): second order overall
    assert errors[0] / errors[1] > 3.0, errors
    assert errors[1] < 1e-5 * 40.0   # 2 ms: 1e-5 of the surface speed


def test_convergence_in_the_internal_step_through_stick_slip():
    ref = _run(0.25e-3)
    assert ref.stuck.any()
    errors = [np.abs(_run(h).bit_speed - ref.bit_speed).max() for h in (2e-3, 1e-3, 0.5e-3)]
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[1] < 0.05 * 40.0   # 1 ms: within 5 % of the surface speed through stick-slip


def test_state_restore_redo_is_bitwise_identical():
    sim = Simulator(DrillStringParams(**STICK_SLIP))
    for _ in range(100):
        sim.step(0.01)
    saved = sim.get_state()
    for _ in range(50):
        sim.step(0.02)
    first = sim.outputs()
    sim.set_state(saved)
    for _ in range(50):
        sim.step(0.02)
    assert sim.outputs() == first
    with pytest.raises(ValueError, match="state"):
        sim.set_state({"z": np.zeros(3)})


def _fresh_rhs(sim):
    """The right-hand side at the simulator's current state, computed anew."""
    from drillstring import kernel

    dz = np.zeros_like(sim.z)
    info = np.zeros_like(sim._info)
    scratch = np.zeros(sim._work.shape[1])
    hint = sim.hint.copy()
    status = kernel.rhs(sim.time, sim.z, sim.theta[0], sim._u, sim.model, sim.times, sim.values, sim.meta, hint,
                        dz, info, scratch)
    assert status == 0
    return dz, info


def test_the_carried_first_right_hand_side_is_the_one_at_the_new_state():
    """A step reuses the last right-hand side of the step before (first-same-as-last across
    calls): it must be the right-hand side at the state the next step starts from, also
    through stick phases (thinned history) and after a surface-speed jump."""
    from drillstring import kernel

    sim = Simulator(DrillStringParams(**STICK_SLIP))
    checked = stuck = 0
    for k in range(1, 3001):
        sim.step(1e-3, 40.0 if k < 2000 else 35.0)
        if k % 50 == 0 or k == 2000:
            assert sim._work[kernel.W_CARRY_KEY, 0] == 1.0
            dz, info = _fresh_rhs(sim)
            np.testing.assert_allclose(sim._work[0, :len(dz)], dz, rtol=1e-13, atol=1e-13 * np.abs(dz).max())
            np.testing.assert_allclose(sim._info, info, rtol=1e-13, atol=1e-10)
            checked += 1
            stuck += bool(info[kernel.I_STUCK] > 0.5)
    assert checked == 60 and stuck > 0


def test_a_state_changed_between_steps_is_not_stepped_with_a_stale_right_hand_side():
    sim = Simulator(DrillStringParams(**STICK_SLIP))
    for _ in range(500):
        sim.step(1e-3)
    state = sim.get_state()
    state["z"][1] += 1e-3
    restored = Simulator(DrillStringParams(**STICK_SLIP))
    restored.set_state({k: v for k, v in state.items() if k != "carry"})   # no carry: computed anew
    sim.z[1] += 1e-3                                                        # changed in place
    for _ in range(200):
        sim.step(1e-3)
        restored.step(1e-3)
    np.testing.assert_array_equal(sim.z, restored.z)


def test_bad_inputs_are_refused_with_clear_errors():
    sim = Simulator(DrillStringParams())
    with pytest.raises(ValueError, match="omega_top = nan rad/s"):
        sim.step(0.01, omega_top=float("nan"))
    with pytest.raises(ValueError, match="hook_load = .* N"):
        sim.step(0.01, hook_load=-1e7)
    with pytest.raises(ValueError, match="dt = 0.0 s"):
        sim.step(0.0)
    with pytest.raises(ValueError, match="dt = -1"):
        sim.step(-1.0)
    assert sim.time == 0.0
    with pytest.raises(ParameterError):
        simulate(DrillStringParams().replace(**{"mud.n_f": 2.0}), 1.0)
    with pytest.raises(ValueError, match="t_end"):
        simulate(DrillStringParams(), -1.0)


def test_a_long_surface_stop_sticks_the_bit_with_bounded_memory():
    """A connection: the rotary table stops for 10 minutes, the bit sticks, the delay grows
    with the stop, the thinned history (one sample per 50 ms while stuck) holds it."""
    params = DrillStringParams(**STEADY)
    sim = Simulator(params)
    capacity = len(sim.times)
    sim.step(1.0)
    for _ in range(600):
        sim.step(1.0, omega_top=0.0)
    out = sim.outputs()
    assert out["stuck"] and out["delay"] > 599.0
    assert len(sim.times) <= 2 * capacity   # thinned while stuck: at most one doubling
    for _ in range(60):            # rotation resumes: drilling goes on, the delay is back to ~tau0
        sim.step(1.0)
    assert not sim.outputs()["stuck"] or sim.outputs()["delay"] < 5.0
    assert 0.03 < sim.outputs()["delay"] < 2.0


def test_a_stick_longer_than_the_growth_limit_fails_cleanly():
    params = DrillStringParams(**{**STEADY, "simulation.max_delay": 0.1})
    sim = Simulator(params)
    start = len(sim.times)
    sim.step(1.0)
    with pytest.raises(SimulationError, match=r"delay \(.* s\) exceeds what the history holds"):
        for _ in range(400):
            sim.step(0.5, omega_top=0.0)
    assert MAX_BUFFER_GROWTH * start >= len(sim.times) > start
    assert 5.0 < sim.outputs()["delay"] < 200.0   # 16 x 117 samples, 1000 kept before the crossing
    with pytest.raises(SimulationError, match="failed earlier"):
        sim.step(0.5)


@pytest.mark.slow
def test_long_run_through_stick_slip_and_bit_bounce_has_bounded_memory():
    params = DrillStringParams(**{"operating.omega": 6.0, "operating.wob": 30e3,
                                  "simulation.bit_speed_perturbation": -1.0})
    sim = Simulator(params)
    start = len(sim.times)
    stuck = off = 0
    for _ in range(6000):   # 300 s
        sim.step(0.05)
        out = sim.outputs()
        stuck += out["stuck"]
        off += out["off_bottom"]
        assert all(np.isfinite(v) for v in out.values())
    assert stuck > 0 and off > 0, (stuck, off)
    assert len(sim.times) <= MAX_BUFFER_GROWTH * start
    assert sim.time == pytest.approx(300.0)


def test_operating_point_change_mid_run_moves_the_implied_inputs():
    params = DrillStringParams(**STEADY)
    sim = Simulator(params)
    sim.step(1.0)
    assert sim.outputs()["bit_speed"] == pytest.approx(20.0, rel=1e-9)
    sim.set_operating_point(omega=21.0, wob=42e3)
    target = steady_state(params.replace(**{"operating.omega": 21.0, "operating.wob": 42e3}))
    assert sim.nominal_omega_top == 21.0 and sim.nominal_hook_load == pytest.approx(target.hook_load)
    outs = []
    for _ in range(6000):   # 60 s: the string drifts to the new steady drilling (weakly damped
        sim.step(0.01)      # torsional oscillation about it)
        outs.append((sim.outputs()["bit_speed"], sim.outputs()["wob"], sim.outputs()["delay"]))
    speed, wob, delay = np.mean(outs[-2400:], axis=0)   # mean over ~10 torsional periods
    assert speed == pytest.approx(21.0, rel=2e-3)
    assert wob == pytest.approx(42e3, rel=2e-3)
    assert delay == pytest.approx(2 * math.pi / (4 * 21.0), rel=5e-3)   # mean of 1/speed: above
    with pytest.raises(ParameterError, match="operating.wob"):
        sim.set_operating_point(omega=25.0, wob=1000.0)


def test_an_unstable_internal_step_is_reported_as_a_blow_up():
    # 30 axial modes (highest ~ 60 Hz) with a fixed 20 ms bs3 step: outside its stability region
    sim = Simulator(DrillStringParams(**{"simulation.time_step": 0.02, "modes.n_axial": 30,
                                         "simulation.integrator": "bs3"}))
    with pytest.raises(SimulationError, match="blew up"):
        for _ in range(50):
            sim.step(0.1)
    assert math.isfinite(sim.time)


def test_timed_inputs_run_in_one_compiled_loop_as_step_by_step():
    """simulate() with inputs as functions of time (Simulator.run_schedule) takes the very
    steps and arithmetic of Simulator.step called interval by interval (bitwise)."""
    import math
    import numpy as np
    from drillstring import DrillStringParams, simulate
    from drillstring.simulator import Simulator
    p = DrillStringParams(**{"simulation.integrator": "bs3"})    # the fixed step both ways
    speed = lambda t: 20.0 + 3.0 * math.sin(2.0 * t)  # noqa: E731
    r = simulate(p, 3.0, output_interval=0.01, omega_top=speed)
    sim = Simulator(p)
    bit = [sim.outputs()["bit_speed"]]
    times = np.linspace(0.0, 3.0, 301)          # simulate's output grid (its interval starts)
    for k in range(300):
        sim.step(times[k + 1] - times[k], omega_top=speed(times[k]))
        bit.append(sim.outputs()["bit_speed"])
    np.testing.assert_array_equal(r.bit_speed, np.array(bit))
    # a bad input anywhere in the schedule is refused before anything moves
    sim = Simulator(p)
    lengths = np.full(4, 0.01)
    inputs = np.tile(sim._nominal, (4, 1))
    inputs[2, 0] = math.nan
    record = np.zeros((5, len(sim.info)))
    import pytest
    with pytest.raises(ValueError, match="interval 2"):
        sim.run_schedule(lengths, inputs, record)
    assert sim.time == 0.0
