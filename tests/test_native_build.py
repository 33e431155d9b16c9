"""build/native.py: compiling the native FMI layer and putting it into an FMU."""
from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "build"))
import native  # noqa: E402

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native layer is Linux only")


def test_without_a_compiler_the_build_keeps_pythonfmus_library_and_says_so(monkeypatch):
    said = []
    monkeypatch.setattr(native, "compiler", lambda: None)
    assert native.compile_native(said.append) is None
    assert len(said) == 1 and "no C compiler" in said[0] and "pythonfmu" in said[0]


def test_the_layer_compiles_and_the_loader_has_no_python_symbols():
    libs = native.compile_native(lambda *a: None)
    assert libs is not None and libs.python_version == f"{sys.version_info.major}.{sys.version_info.minor}"
    data = libs.loader.read_bytes()
    assert b"Py_IsInitialized" in data                # looked up at run time (dlsym) ...
    import subprocess

    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(libs.loader)], capture_output=True, text=True)
    if undefined.returncode == 0:                     # ... never linked against
        assert not [ln for ln in undefined.stdout.splitlines() if " Py" in ln or " _Py" in ln], undefined.stdout
        exported = subprocess.run(["nm", "-D", "--defined-only", str(libs.loader)], capture_output=True, text=True)
        for name in ("fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SerializeFMUstate", "fmi2GetRealStatus"):
            assert f" {name}" in exported.stdout, name


def test_the_runtime_record_names_the_building_python_and_its_packages():
    text = native.runtime_text(("numpy",))
    lines = dict(ln.split("=", 1) for ln in text.splitlines() if "=" in ln and not ln.startswith(("#", "path=")))
    paths = [ln[5:] for ln in text.splitlines() if ln.startswith("path=")]
    import numpy

    assert lines["version"] == native.python_version() and Path(lines["libpython"]).is_file()
    assert lines["home"] == sys.base_prefix
    assert str(Path(numpy.__file__).parents[1]) in paths          # site-packages holding numpy
    assert any(Path(p, "os.py").is_file() for p in paths)          # the standard library


def test_install_and_remove_the_native_layer_in_a_built_fmu(tmp_path, tmp_path_factory):
    from rigsim_fmus import drillstring_fmu

    fmu = drillstring_fmu(tmp_path_factory)
    assert native.native_in(fmu)
    old = native.with_pythonfmu_layer(fmu, tmp_path / "old.fmu")
    assert not native.native_in(old)
    with zipfile.ZipFile(old) as zf:
        assert "resources/python_runtime.txt" not in zf.namelist()
    native.install_native(old, native.compile_native(lambda *a: None))
    assert native.native_in(old)
    with zipfile.ZipFile(old) as zf, zipfile.ZipFile(fmu) as ref:
        assert sorted(zf.namelist()) == sorted(ref.namelist())
