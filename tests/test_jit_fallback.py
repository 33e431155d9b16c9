"""One implementation of the physics: the kernels without numba give the compiled results."""
import json
import os
import subprocess
import sys

import pytest

SCRIPT = """
import json
from drillstring import DrillStringParams
from drillstring.simulator import simulate
from drillstring._jit import JIT_ENABLED
r = simulate(DrillStringParams(**{"operating.omega": 40.0, "operating.wob": 100e3}), 0.3,
             output_interval=0.05)
print(json.dumps({"jit": JIT_ENABLED, "bit_speed": r.bit_speed.tolist(), "wob": r.wob.tolist(),
                  "delay": r.delay.tolist()}))
"""


def _run(no_jit: bool) -> dict:
    env = dict(os.environ)
    env.pop("DRILLSTRING_NO_JIT", None)
    if no_jit:
        env["DRILLSTRING_NO_JIT"] = "1"
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_plain_python_kernels_match_the_compiled_ones():
    compiled, plain = _run(False), _run(True)
    assert compiled["jit"] and not plain["jit"]
    for name in ("bit_speed", "wob", "delay"):
        for a, b in zip(compiled[name], plain[name]):
            assert abs(a - b) <= 1e-9 * max(1.0, abs(a)), (name, a, b)
