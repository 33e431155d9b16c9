"""The fast default kernel (Bogacki-Shampine 3(2) at 1 ms, 8 mud nodes per section) against
a fine reference of the previous scheme (classical RK4 at 0.25 ms, 16 mud nodes per
section) through the default stick-slip from rest (issue 7 item 4: within 0.05 rad/s)."""
import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring.simulator import Simulator, simulate

T_END = 20.0
REFERENCE = {"simulation.time_step": 0.25e-3, "simulation.integrator": "rk4", "modes.mud_quadrature_nodes": 16}


@pytest.fixture(scope="module")
def reference():
    return simulate(DrillStringParams(**REFERENCE), T_END, output_interval=0.01)


def test_the_reference_run_is_stick_slip(reference):
    omega = DrillStringParams().operating.omega
    assert reference.stuck.any()
    assert reference.bit_speed.min() == 0.0 and reference.bit_speed.max() > 1.7 * omega


@pytest.mark.parametrize("changes, bound", [
    ({}, 0.05),                                      # the defaults: the tolerance
    ({"simulation.integrator": "rk4"}, 0.03),        # RK4 at 1 ms, 8 mud nodes
    ({"simulation.time_step": 0.5e-3}, 0.02),        # the default scheme converges
])
def test_bit_speed_trace_stays_within_tolerance_of_the_fine_reference(reference, changes, bound):
    params = DrillStringParams(**changes)
    run = simulate(params, T_END, output_interval=0.01)
    error = np.abs(run.bit_speed - reference.bit_speed).max()
    assert error < bound, f"{changes}: max |bit speed - reference| = {error:.4f} rad/s"
    # the stick phases are the reference's (same samples stuck, but for the edges)
    assert np.mean(run.stuck != reference.stuck) < 0.01


def test_simulate_and_step_calls_give_the_same_trace():
    """simulate() with held inputs runs its intervals in one compiled loop: the same steps
    and arithmetic as Simulator.step calls (what the FMU does), with the fixed step (bs3_adaptive
    samples the dense output instead: tests/test_adaptive.py)."""
    params = DrillStringParams(**{"simulation.integrator": "bs3"})
    run = simulate(params, 3.0, output_interval=0.05)
    sim = Simulator(params)
    speeds = [sim.outputs()["bit_speed"]]
    for k in range(60):
        sim.step(run.time[k + 1] - run.time[k])
        speeds.append(sim.outputs()["bit_speed"])
    assert np.array_equal(np.array(speeds), run.bit_speed)
    assert sim.time == pytest.approx(3.0)


def test_integrator_choice_is_validated():
    from drillstring import ParameterError

    with pytest.raises(ParameterError, match="simulation.integrator"):
        DrillStringParams(**{"simulation.integrator": "euler"})
