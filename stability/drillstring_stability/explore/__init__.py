"""The stability explorer: the chart, the severity and the rig at one point, live in the
browser (``python -m drillstring_stability explore [--params CASE.toml] [--port 8050]``).

A Dash app (the ``explore`` extra: ``pip install 'drillstring[explore]'``).  Only
:mod:`.app`, :mod:`.layout` and :mod:`.callbacks` import the web framework; the work is
in modules without it: :mod:`.form` (the schema as a form), :mod:`.session` (charts),
:mod:`.jobs` and :mod:`.child` (background work, progress, cancel), :mod:`.point_run`
(the nonlinear run at a point), :mod:`.rig_compare` (the rig's controllers there),
:mod:`.exports` and :mod:`.figures`.  Nothing of drillstring or of drillstring_stability's
computing modules imports this package.
"""
from __future__ import annotations

__all__ = ["missing_framework"]


def missing_framework() -> str | None:
    """Why the app cannot start (the web framework not installed), or None."""
    try:
        import dash  # noqa: F401
    except ImportError as exc:
        return (f"explore needs the web framework of the 'explore' extra ({exc}): "
                "pip install 'drillstring[explore]'")
    return None
