"""Optional numba compilation of the numerical kernels (one implementation of the physics).

The kernels are plain Python/numpy functions written in numba's subset.  With numba
installed (it is a declared dependency, also in the FMU's requirements) they are compiled
with ``cache=True``; without it, or with ``DRILLSTRING_NO_JIT=1`` in the environment, the
very same functions run as plain Python (slow, but identical physics).
"""
from __future__ import annotations

import os

__all__ = ["njit", "JIT_ENABLED", "source_digest"]

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def source_digest() -> str:
    """SHA-256 over the package's Python sources (names and contents)."""
    import hashlib

    digest = hashlib.sha256()
    for name in sorted(os.listdir(_PACKAGE_DIR)):
        if name.endswith(".py"):
            digest.update(name.encode())
            with open(os.path.join(_PACKAGE_DIR, name), "rb") as handle:
                digest.update(handle.read())
    return digest.hexdigest()


def _invalidate_stale_cache() -> None:
    """Drop numba cache files compiled from other sources than the present ones.

    numba checks the stamp of a function's own file only: a kernel calling a changed law
    in another module would load stale machine code.  A digest of all sources, kept
    beside the cache files, detects that; on mismatch the package's cache is cleared.
    """
    cache_dir = os.path.join(_PACKAGE_DIR, "__pycache__")
    stamp = os.path.join(cache_dir, "numba_sources.sha256")
    try:
        current = source_digest()
        with open(stamp) as handle:
            if handle.read().strip() == current:
                return
    except OSError:
        pass
    try:
        os.makedirs(cache_dir, exist_ok=True)
        for name in os.listdir(cache_dir):
            if name.endswith((".nbi", ".nbc")):
                os.remove(os.path.join(cache_dir, name))
        with open(stamp, "w") as handle:
            handle.write(current)
    except OSError:  # read-only location: numba falls back to its user-wide cache
        pass

JIT_ENABLED = False
if os.environ.get("DRILLSTRING_NO_JIT", "") not in ("1", "true", "yes"):
    try:  # pragma: no cover - depends on the environment
        import numba as _numba

        JIT_ENABLED = True
        _invalidate_stale_cache()
    except ImportError:  # pragma: no cover
        _numba = None


def njit(*args, **kwargs):
    """``numba.njit(cache=True, ...)`` when numba is available, else the identity."""
    if JIT_ENABLED:
        kwargs.setdefault("cache", True)
        return _numba.njit(*args, **kwargs)
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return args[0]
    return lambda func: func
