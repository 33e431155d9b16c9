"""Issue 16 point 4: one copy of each formula (sections, hanging weight, the step grid,
the FMPy callbacks), each used where it is needed."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from drillstring import DrillStringParams
from drillstring.model import hanging_weight, modal_basis, steady_state
from drillstring.sections import annulus_area, polar_moment
from drillstring.simulator import Simulator
from rig_control import tuning
from rigsim.timegrid import communication_steps

ROOT = Path(__file__).resolve().parents[1]
OFF_BOTTOM = {"hoisting.initial_clearance": 0.5, "operating.wob": 30e3}


def test_tube_sections_are_the_models_and_the_tunings():
    params = DrillStringParams()
    g, basis = params.geometry, modal_basis(params)
    assert basis.polar == (polar_moment(g.pipe_outer_diameter, g.pipe_inner_diameter),
                           polar_moment(g.collar_outer_diameter, g.collar_inner_diameter))
    assert basis.area == (annulus_area(g.pipe_outer_diameter, g.pipe_inner_diameter),
                          annulus_area(g.collar_outer_diameter, g.collar_inner_diameter))
    z = basis.polar[0] * math.sqrt(params.material.shear_modulus * params.material.density)
    assert tuning.pipe_impedance(params) == z
    assert polar_moment(0.2, 0.0) == pytest.approx(math.pi * 0.1 ** 4 / 2, rel=1e-15)
    assert annulus_area(0.2, 0.1) == pytest.approx(math.pi * (0.01 - 0.0025), rel=1e-15)


@pytest.mark.parametrize("case", [{}, OFF_BOTTOM])
def test_the_hanging_weight_is_one_formula(case):
    params = DrillStringParams(**case)
    basis = modal_basis(params)
    st = steady_state(params, basis)
    expect = float(basis.mass * params.material.gravity - st.mud_force)
    assert hanging_weight(params) == expect == hanging_weight(params, basis, st)
    assert Simulator(params).hanging_weight == expect
    assert tuning.autodriller_settings(params)["off_bottom_hook_load"] == expect


def test_no_copy_of_the_formulas_is_left():
    """The formulas live in drillstring/sections.py and model.hanging_weight only."""
    sources = {p: p.read_text() for p in (ROOT / "fmu_src").rglob("*.py")}
    for path, text in sources.items():
        if path.name == "sections.py":
            continue
        assert "pi / 32" not in text, path
        assert "** 4 - " not in text, path
    for rel in ("drillstring/simulator.py", "rig_control/tuning.py"):
        assert "mud_force" not in sources[ROOT / "fmu_src" / rel], rel
    for rel in ("rigsim/master.py", "rigsim/ecos.py"):
        text = sources[ROOT / "fmu_src" / rel]
        assert "communication_steps(" in text and "must be a positive multiple" not in text, rel
        assert "fmi2CallbackLoggerTYPE" not in text and "addLoggerProxy" not in text, rel
    for rel in ("tests/test_fmu.py", "tests/test_controller_fmus.py"):
        text = (ROOT / rel).read_text()
        assert "fmi2_callbacks(" in text and "addLoggerProxy" not in text, rel


@pytest.mark.parametrize("t0, t_end, step, n", [(0.0, 60.0, 0.01, 6000), (0.0, 0.3, 0.1, 3), (1.0, 2.0, 0.25, 4),
                                                (0.0, 1.0 + 1e-12, 0.5, 2)])
def test_communication_steps(t0, t_end, step, n):
    assert communication_steps(t0, t_end, step) == n


@pytest.mark.parametrize("t0, t_end, step, text", [
    (0.0, 1.05, 0.1, "positive multiple of the communication step 0.1 s"),
    (0.0, 0.0, 0.1, "positive multiple"), (1.0, 0.5, 0.1, "positive multiple"),
    (0.0, math.inf, 0.1, "positive multiple"), (0.0, math.nan, 0.1, "positive multiple"),
    (0.0, 1.0, 0.0, "communication step 0.0 s: must be a finite number > 0"),
    (0.0, 1.0, math.nan, "must be a finite number > 0"), (0.0, 1.0, -0.1, "must be a finite number > 0")])
def test_communication_steps_refuses_what_is_not_a_grid(t0, t_end, step, text):
    with pytest.raises(ValueError, match=text):
        communication_steps(t0, t_end, step)


def test_the_ecos_runner_refuses_an_off_grid_run_before_it_starts(tmp_path):
    from rigsim.ecos import run_ecos
    with pytest.raises(ValueError, match="positive multiple of the communication step"):
        run_ecos(tmp_path / "missing.ssp", t_end=1.05, step=0.1)


def test_the_callbacks_import_neither_drillstring_nor_rig_control():
    code = ("import sys\nfrom rigsim.fmi_host import fmi2_callbacks\n"
            "cb = fmi2_callbacks(lambda *a: None)\n"
            "assert cb.logger and cb.allocateMemory and cb.freeMemory\n"
            "print(sorted(m for m in ('drillstring', 'rig_control', 'numba') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
