"""Importing a package loads none of the packages it must not depend on."""
import subprocess
import sys


def _assert_imports_load_none_of(imports: str, banned: tuple[str, ...]) -> None:
    """Run ``imports`` in a fresh interpreter; no top-level package of ``banned`` may load."""
    code = (f"import sys; {imports}; "
            f"bad = [m for m in sys.modules if m.split('.')[0] in {banned!r}]; "
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_drillstring_imports_no_matplotlib_fmpy_or_stability():
    _assert_imports_load_none_of(
        "import drillstring; from drillstring import simulate, linear_model; import drillstring.simulator",
        ("matplotlib", "fmpy", "pythonfmu", "drillstring_stability", "tqdm"))


def test_stability_core_imports_no_matplotlib():
    _assert_imports_load_none_of("import drillstring_stability, drillstring_stability.analysis",
                                 ("matplotlib", "fmpy"))


def test_importing_rig_control_loads_no_numpy():
    # the controller FMUs ship rig_control (and value_ranges) without numpy
    _assert_imports_load_none_of(
        "import rig_control, rig_control.pi, rig_control.soft_speed, rig_control.z_torque, "
        "rig_control.autodriller, rig_control.setpoints",
        ("numpy", "drillstring", "fmpy", "pythonfmu"))


def test_rigsim_loads_nothing_of_the_drill_string():
    # the generic SSP engine: every module of it, and the drill string's packages stay unloaded
    from pathlib import Path
    folder = Path(__file__).resolve().parents[1] / "fmu_src" / "rigsim"
    modules = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
    _assert_imports_load_none_of("; ".join(f"import rigsim.{m}" for m in modules),
                                 ("drillstring", "drillstring_stability", "rig_control", "drillrig",
                                  "value_ranges"))
