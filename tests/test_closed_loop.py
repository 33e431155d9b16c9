"""drillrig.closed_loop: each controller as a linear feedback on the string's linear model
(the mechanism behind soft_speed's tuning, issue 15 point 5)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from drillstring import DrillStringParams
from drillstring.linear import linear_model
from rig_control import tuning

from drillrig.closed_loop import (closed_loop_matrices, controller_model, damping_ratio, first_mode_roots,
                                  reflection, weakest_first_mode)

P = DrillStringParams()
Z, W1, J = tuning.pipe_impedance(P), tuning.stick_slip_frequency(P), P["top_drive.inertia"]


def _weakest(factor):
    return damping_ratio(weakest_first_mode(P, "soft_speed", tuning.soft_speed_settings(P, factor))[0])


def test_the_pi_feedback_is_the_models_own_speed_loop():
    s = tuning.soft_speed_settings(P)
    ours = first_mode_roots(*closed_loop_matrices(P, controller_model("soft_speed", s)), W1)
    own = linear_model(P.replace(**{"top_drive.mode": "torque", "stability.top_boundary": "speed_loop",
                                    "stability.speed_kp": s["kp"], "stability.speed_ki": s["ki"]}))
    theirs = first_mode_roots(own.A, own.B, own.tau, W1)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)


def test_the_tuned_top_drive_splits_the_first_mode():
    roots = weakest_first_mode(P, "soft_speed", tuning.soft_speed_settings(P))[1]
    assert len(roots) == 2 and roots[0].imag < W1 < roots[1].imag          # 2.34 and 2.71 rad/s
    assert [r.imag for r in roots] == pytest.approx([2.341, 2.711], abs=2e-3)


def test_damping_of_the_weaker_root_against_kp():
    assert _weakest(1.0) == pytest.approx(0.0078, abs=3e-4)
    assert _weakest(10.0) == pytest.approx(0.072, abs=2e-3)
    assert _weakest(30.0) == pytest.approx(0.024, abs=1e-3)
    assert _weakest(10.0) > max(_weakest(3.0), _weakest(30.0))             # the optimum near 10 Z
    stiff = damping_ratio(weakest_first_mode(P, "pi", tuning.pi_settings(P))[0])
    assert stiff == pytest.approx(0.0004, abs=1e-4)


def test_reflection_coefficients_at_w1():
    assert abs(reflection("soft_speed", tuning.soft_speed_settings(P, 1.0), J, Z, W1)) < 1e-3   # matched
    assert abs(reflection("soft_speed", tuning.soft_speed_settings(P), J, Z, W1)) == pytest.approx(9 / 11, abs=1e-3)
    assert abs(reflection("z_torque", tuning.z_torque_settings(P), J, Z, W1)) == pytest.approx(0.161, abs=1e-3)
    assert abs(reflection("pi", tuning.pi_settings(P), J, Z, W1)) > 0.99


def test_z_torque_leaves_no_standing_first_mode():
    weak, roots = weakest_first_mode(P, "z_torque", tuning.z_torque_settings(P))
    assert all(abs(r.imag - W1) > 0.5 * W1 for r in roots) and damping_ratio(weak) > 0.2


def test_the_report_command_prints_each_controller():
    proc = subprocess.run([sys.executable, "-m", "drillrig", "report"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line.split() for line in proc.stdout.splitlines() if line[:1].isalpha()}
    assert rows["pi"][3:5] == ["0.999", "0.00042"]
    assert rows["soft_speed"][3:5] == ["0.818", "0.07221"]
    assert rows["z_torque"][3] == "0.161"
