"""Importing the model core loads no plotting, FMI or stability code."""
import subprocess
import sys


def test_drillstring_imports_no_matplotlib_fmpy_or_stability():
    code = ("import sys, drillstring; from drillstring import simulate, linear_model; "
            "import drillstring.simulator; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('matplotlib', 'fmpy', 'pythonfmu', 'drillstring_stability', 'tqdm')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr


def test_stability_core_imports_no_matplotlib():
    code = ("import sys, drillstring_stability, drillstring_stability.analysis; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'fmpy')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
