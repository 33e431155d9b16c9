"""Where the severity map says so: the set-point the stick-slip supervisor moves to.

The supervisor's first answer is the loop (soft-speed gains on the top drive); a map
of the string under that loop (``python -m drillstring_stability severity``'s
``severity.csv``, computed for the rig's string) says whether the request drills
smoothly there. :func:`rescue_point` reads it: the request is kept where the map's node
nearest to it has a severity at most ``smooth``; otherwise the smooth node with the
highest mean rate of penetration among those that ask no more than the request of
either (speed and WOB), else the smooth node nearest the request (distances scaled by
the map's spans); None when the map has no smooth node.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

__all__ = ["SMOOTH", "read_map", "rescue_point"]

#: a node drills smoothly at or below this severity (the rescue scenario's own bar)
SMOOTH = 0.05


def read_map(path) -> list[tuple[float, float, float, float]]:
    """Rows (omega rad/s, wob N, severity, mean_rop m/s) of a ``severity.csv``, finite ones
    only (ValueError naming the file and what is missing)."""
    path = Path(path)
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ("omega", "wob", "severity", "mean_rop") if c not in (reader.fieldnames or ())]
        if missing:
            raise ValueError(f"{path}: not a severity map (no column {', '.join(missing)}); "
                             "expected severity.csv of `python -m drillstring_stability severity`")
        rows = []
        for r in reader:
            try:
                row = tuple(float(r[c]) for c in ("omega", "wob", "severity", "mean_rop"))
            except ValueError:
                continue                          # a failed point: empty cells
            if all(math.isfinite(v) for v in row):
                rows.append(row)
    return rows


def rescue_point(rows, omega: float, wob: float, smooth: float = SMOOTH) -> tuple[float, float] | None:
    """The (omega, wob) to move to, or None to keep the request (see the module docstring)."""
    if not rows:
        return None
    span_o = (max(r[0] for r in rows) - min(r[0] for r in rows)) or 1.0
    span_w = (max(r[1] for r in rows) - min(r[1] for r in rows)) or 1.0

    def distance(r):
        return math.hypot((r[0] - omega) / span_o, (r[1] - wob) / span_w)

    if min(rows, key=distance)[2] <= smooth:
        return None
    calm = [r for r in rows if r[2] <= smooth]
    if not calm:
        return None
    below = [r for r in calm if r[0] <= omega and r[1] <= wob]
    pick = max(below, key=lambda r: (r[3], -distance(r))) if below else min(calm, key=distance)
    return pick[0], pick[1]
