"""The project's native FMI 2.0 layer: compile it and put it into a built FMU.

    python build/native.py                      # compile only; prints the libraries

Used by ``build/build_fmu.py`` and ``build/build_controllers.py`` (so ``make fmu`` and
``make rig`` build it with the system compiler against the building Python's headers):

* :func:`compile_native` compiles ``fmu_src/native/fmi2_loader.c`` (the FMU's own
  library, no Python symbols) and ``fmi2_bridge.c`` (the Python bridge) into
  ``out/native/<digest>/`` (cached by the sources, the compiler and the Python);
  without a C compiler or Python's headers it returns None and says so in one line;
* :func:`install_native` replaces pythonfmu's ``binaries/linux64/<id>.so`` of a built
  FMU with the loader, adds the bridge beside it and records in
  ``resources/python_runtime.txt`` which Python built the FMU (its libpython, home,
  executable and the ``sys.path`` entries holding the standard library and the
  packages the FMU needs), which the loader starts in a host without Python.

The ``win64`` binary stays pythonfmu's (untested).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "fmu_src" / "native"
CACHE = ROOT / "out" / "native"
LOADER_SOURCES = ("fmi2_loader.c", "fmi2_bridge.h", "fmi2_types.h")
BRIDGE_SOURCES = ("fmi2_bridge.c", "fmi2_bridge.h", "fmi2_types.h")
BRIDGE_NAME = "fmi2_python_bridge.so"      # the loader's BRIDGE_FILE
RUNTIME_NAME = "python_runtime.txt"        # the loader's RUNTIME_FILE
PLATFORM_DIR = "binaries/linux64"
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Wno-unused-parameter",
          "-Wno-missing-field-initializers", "-Wno-format-truncation")


@dataclass(frozen=True)
class NativeLibraries:
    """The two compiled libraries and the Python version they are for."""

    loader: Path
    bridge: Path
    python_version: str


def sources() -> list[Path]:
    """The native layer's source files (a build older than any of them is stale)."""
    return sorted(NATIVE.glob("*.[ch]")) + [Path(__file__).resolve()]


def compiler() -> str | None:
    """The system C compiler (``CC``, else cc or gcc), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def python_version() -> str:
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def compile_native(say=print) -> NativeLibraries | None:
    """Compile (or reuse) the loader and the bridge; None, said in one line, without a
    compiler, without Python's headers, or off Linux."""
    if not sys.platform.startswith("linux"):
        say(f"native FMI layer: {sys.platform} is not Linux; keeping pythonfmu's binaries")
        return None
    cc = compiler()
    include = sysconfig.get_paths()["include"]
    if cc is None:
        say("native FMI layer: no C compiler (cc, gcc or $CC) found; keeping pythonfmu's binaries "
            "(non-Python hosts then need libpython preloaded)")
        return None
    if not (Path(include) / "Python.h").is_file():
        say(f"native FMI layer: Python.h not found in {include}; keeping pythonfmu's binaries")
        return None
    digest = hashlib.sha256()
    for p in sources():
        digest.update(p.name.encode() + b"\0" + p.read_bytes())
    digest.update(f"{cc}\0{include}\0{sys.version}\0{' '.join(CFLAGS)}".encode())
    out = CACHE / digest.hexdigest()[:16]
    loader, bridge = out / "loader.so", out / BRIDGE_NAME
    if loader.is_file() and bridge.is_file():
        return NativeLibraries(loader, bridge, python_version())
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        jobs = [
            ([cc, *CFLAGS, f'-DDRILLSTRING_PYTHON_VERSION="{python_version()}"', "-o", f"{tmp}/loader.so",
              str(NATIVE / "fmi2_loader.c"), "-ldl", "-lpthread"], loader),
            ([cc, *CFLAGS, f"-I{include}", "-o", f"{tmp}/{BRIDGE_NAME}", str(NATIVE / "fmi2_bridge.c")], bridge),
        ]
        for cmd, target in jobs:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise SystemExit(f"native FMI layer: compiling {target.name} failed:\n{' '.join(cmd)}\n"
                                 f"{proc.stdout}{proc.stderr}")
            os.replace(Path(tmp) / Path(cmd[cmd.index('-o') + 1]).name, target)
    say(f"native FMI layer: compiled with {cc} for Python {python_version()} ({out})")
    return NativeLibraries(loader, bridge, python_version())


def _isolated_path(python: str) -> list[str]:
    """The standard library's entries of ``sys.path`` (python -I -S)."""
    proc = subprocess.run([python, "-I", "-S", "-c", "import sys; print('\\n'.join(p for p in sys.path if p))"],
                          capture_output=True, text=True, check=True)
    return proc.stdout.split("\n")[:-1]


def runtime_text(packages=("numpy", "scipy", "numba")) -> str:
    """``resources/python_runtime.txt``: the building Python and the folders of the
    packages the FMU imports beyond the standard library (``key=value`` lines)."""
    import importlib.util

    var = sysconfig.get_config_var
    libpython = os.path.join(var("LIBDIR") or "", var("INSTSONAME") or "")
    paths = _isolated_path(sys.executable)
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            raise SystemExit(f"native FMI layer: the FMU needs {name}, which this Python ({sys.executable}) lacks")
        folder = str(Path(list(spec.submodule_search_locations)[0]).parent)
        if folder not in paths:
            paths.append(folder)
    lines = ["# The Python that built this FMU (build/native.py); the FMU's library starts it in a",
             "# host without Python. DRILLSTRING_FMU_PYTHON=/path/to/python overrides it.",
             f"version={python_version()}", f"libpython={libpython}", f"home={sys.base_prefix}",
             f"executable={sys.executable}"] + [f"path={p}" for p in paths]
    return "\n".join(lines) + "\n"


def install_native(fmu: Path, libs: NativeLibraries, packages=("numpy", "scipy", "numba")) -> None:
    """Put the native layer into a built FMU (in place): loader as the linux64 library,
    the bridge beside it, the runtime record in resources/."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
        libraries = [n for n in names if n.startswith(PLATFORM_DIR + "/") and n.endswith(".so")
                     and not n.endswith("/" + BRIDGE_NAME)]
        if len(libraries) != 1:
            raise SystemExit(f"{fmu}: expected one {PLATFORM_DIR} library, found {libraries}")
        keep = [(info, zf.read(info)) for info in zf.infolist()
                if info.filename not in (*libraries, f"{PLATFORM_DIR}/{BRIDGE_NAME}", f"resources/{RUNTIME_NAME}")]
    tmp = fmu.with_suffix(".native.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as out:
        for info, data in keep:
            out.writestr(info, data)
        for arc, src in ((libraries[0], libs.loader), (f"{PLATFORM_DIR}/{BRIDGE_NAME}", libs.bridge)):
            info = zipfile.ZipInfo(arc, date_time=(2026, 1, 1, 0, 0, 0))
            info.external_attr = 0o755 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            out.writestr(info, Path(src).read_bytes())
        out.writestr(f"resources/{RUNTIME_NAME}", runtime_text(packages))
    os.replace(tmp, fmu)


def with_pythonfmu_layer(fmu: Path, dest: Path) -> Path:
    """A copy of a built FMU whose linux64 library is pythonfmu 0.7's own again (the
    layer the native one replaced), for benchmarks that measure both in one run."""
    import pythonfmu

    lib = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    with zipfile.ZipFile(fmu) as zf, zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_DEFLATED) as out:
        for info in zf.infolist():
            name = info.filename
            if name in (f"{PLATFORM_DIR}/{BRIDGE_NAME}", f"resources/{RUNTIME_NAME}"):
                continue
            data = lib.read_bytes() if name.startswith(PLATFORM_DIR + "/") and name.endswith(".so") else zf.read(info)
            out.writestr(info, data)
    return Path(dest)


def native_in(fmu: Path) -> bool:
    """True when a built FMU carries the project's native layer."""
    with zipfile.ZipFile(fmu) as zf:
        return f"{PLATFORM_DIR}/{BRIDGE_NAME}" in zf.namelist()


if __name__ == "__main__":
    libs = compile_native()
    print(libs if libs else "no native layer")
