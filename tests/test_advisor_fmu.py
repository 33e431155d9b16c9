"""rig_advisor.fmu: the advisor computes its chart from the string's schema at initialization.

Run in a subprocess (the FMU's bundled drillstring must not be shadowed) with FMPy's
simulate_fmu; compared with the plain Advisor built in this process on the same chart.
"""
import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_RUN = r'''
import json, sys
import numpy as np
from fmpy import simulate_fmu
fmu, out = sys.argv[1], sys.argv[2]
logs = []
def logger(*args):
    logs.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))
inputs = np.array([(0.0, 40.0, 60e3)], dtype=[("time", float), ("requested_speed", float),
                                            ("requested_wob", float)])
res = {}
# margin 1e-3 (not the default): its target is reached on exact multiples of the rate steps,
# so the FMU's set-points equal the plain law's bitwise
for name, start in (("ok", {"string_parameters": "[mud]\nk_f = 1.99\n", "chart_points": 15, "margin": 1e-3}),
                    ("none", {"omega_min": 5.0, "omega_max": 12.0, "wob_min": 50e3, "wob_max": 80e3,
                              "chart_points": 9})):
    logs.clear()
    r = simulate_fmu(fmu, stop_time=20.0, output_interval=0.1, start_values=start, input=inputs,
                     output=["speed_setpoint", "wob_setpoint", "advised_growth_rate", "advised_decay_time"],
                     debug_logging=True,
                     logger=logger)
    res[name] = {"speed": r["speed_setpoint"].tolist(), "wob": r["wob_setpoint"].tolist(),
                 "growth": r["advised_growth_rate"].tolist(), "decay": r["advised_decay_time"].tolist(),
                 "logs": list(logs),
                 "module": sys.modules["drillstring"].__file__}
open(out, "w").write(json.dumps(res))
'''


@pytest.fixture(scope="module")
def advisor_fmu(tmp_path_factory):
    dest = tmp_path_factory.mktemp("advisor_fmu")
    proc = subprocess.run([sys.executable, str(ROOT / "build" / "build_controllers.py"), "--dest", str(dest),
                           "-q", "advisor"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return dest / "rig_advisor.fmu"


@pytest.mark.slow
def test_advisor_fmu_steers_like_the_plain_law_and_reports_no_stable_point(advisor_fmu, tmp_path):
    from fmpy.validation import validate_fmu

    from drillstring import DrillStringParams
    from drillstring_stability.advisor_map import stability_map
    from rig_control.advisor import Advisor

    assert validate_fmu(str(advisor_fmu)) == []
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(_RUN))
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, str(script), str(advisor_fmu), str(tmp_path / "out.json")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads((tmp_path / "out.json").read_text())
    assert "resources" in res["ok"]["module"]            # the FMU's own drillstring
    plain = Advisor(stability_map(DrillStringParams(), 5.0, 60.0, 10e3, 80e3, n_omega=15, n_wob=15), margin=1e-3)
    target = plain.advise(40.0, 60e3)
    y = plain.initial_outputs({"requested_speed": 40.0, "requested_wob": 60e3})
    speeds, wobs = [y["speed_setpoint"]], [y["wob_setpoint"]]
    for k in range(200):
        y = plain.step(0.1 * k, 0.1, {"requested_speed": 40.0, "requested_wob": 60e3})
        speeds.append(y["speed_setpoint"])
        wobs.append(y["wob_setpoint"])
    assert res["ok"]["speed"] == speeds and res["ok"]["wob"] == wobs
    assert (speeds[-1], wobs[-1]) == target[:2] and target[1] < 60e3
    # the target's time to a tenth, ln(10) / -growth rate
    assert res["ok"]["growth"][-1] <= -1e-3 and res["ok"]["growth"][-1] == target[2]
    assert res["ok"]["decay"][-1] == pytest.approx(math.log(10) / -res["ok"]["growth"][-1])
    # no stable point within the limits: said at initialization, the request passes
    assert any("no point with growth rate" in m and "omega [5, 12] rad/s" in m for m in res["none"]["logs"])
    assert res["none"]["speed"][-1] == 40.0 or res["none"]["speed"][-1] == pytest.approx(
        min(40.0, 20.0 + 1.0 * 20.0))
    assert res["none"]["wob"][-1] == pytest.approx(60e3)
