"""The well path of a survey by minimum curvature: positions, tangents, dogleg severity.

Between two stations the path is the circular arc (minimum curvature) through both
stations' directions: the dogleg ``beta = 2 asin(|t2 - t1|/2)`` (t the unit tangents),
the ratio factor ``RF = (2/beta) tan(beta/2)`` (1 for a straight segment) and

    dN = dMD/2 (sin I1 cos A1 + sin I2 cos A2) RF
    dE = dMD/2 (sin I1 sin A1 + sin I2 sin A2) RF
    dTVD = dMD/2 (cos I1 + cos I2) RF.

Inside a segment the tangent turns at a constant rate in the plane of the arc (spherical
interpolation of t1 to t2), so a point at measured depth s has the tangent
``[sin((1 - f) beta) t1 + sin(f beta) t2] / sin(beta)``, f = (s - MD1)/dMD, and the position
of the arc from station 1 to it.  Coordinates: north, east, true vertical depth (down).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["WellPath", "minimum_curvature", "tangent_vectors", "well_path"]


def tangent_vectors(inclination, azimuth) -> np.ndarray:
    """Unit tangents (north, east, down) of inclinations and azimuths in radians: (n, 3)."""
    inc = np.asarray(inclination, float).reshape(-1)
    azi = np.asarray(azimuth, float).reshape(-1)
    return np.stack([np.sin(inc) * np.cos(azi), np.sin(inc) * np.sin(azi), np.cos(inc)], axis=1)


def _dogleg(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Angle between unit tangents, rows of t1 and t2 (rad), accurate for small angles."""
    chord = np.linalg.norm(t2 - t1, axis=-1)
    return 2.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0))


def _ratio_factor(beta: np.ndarray) -> np.ndarray:
    beta = np.asarray(beta, float)
    small = beta < 1e-4
    safe = np.where(small, 1.0, beta)
    return np.where(small, 1.0 + beta ** 2 / 12.0, 2.0 / safe * np.tan(0.5 * safe))


def _slerp(t1: np.ndarray, t2: np.ndarray, beta: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Tangent a fraction f along the arc from t1 to t2 (rows), dogleg beta."""
    f = f[:, None]
    b = beta[:, None]
    small = b < 1e-9
    sb = np.where(small, 1.0, np.sin(b))
    out = np.where(small, (1.0 - f) * t1 + f * t2, (np.sin((1.0 - f) * b) * t1 + np.sin(f * b) * t2) / sb)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@dataclass(frozen=True)
class WellPath:
    """A survey's stations with their minimum-curvature positions and doglegs."""

    md: np.ndarray            # (k,) m
    tangent: np.ndarray       # (k, 3) unit tangents (north, east, down)
    position: np.ndarray      # (k, 3) north, east, TVD (m)
    dogleg: np.ndarray        # (k-1,) rad, per segment

    @property
    def inclination(self) -> np.ndarray:
        """Inclination at the stations (rad)."""
        return np.arccos(np.clip(self.tangent[:, 2], -1.0, 1.0))

    @property
    def dogleg_severity(self) -> np.ndarray:
        """Dogleg severity of each segment (rad/m); times 180/pi*30: deg/30 m."""
        return self.dogleg / np.diff(self.md)

    @property
    def tvd(self) -> np.ndarray:
        return self.position[:, 2]

    @property
    def horizontal_departure(self) -> np.ndarray:
        """Horizontal distance from the wellhead (m)."""
        return np.hypot(self.position[:, 0], self.position[:, 1])

    def at(self, md) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 3) and unit tangents (n, 3) at measured depths ``md`` (within the
        survey, md[0] <= s <= md[-1]), on the minimum-curvature arcs."""
        s = np.asarray(md, float).reshape(-1)
        if s.size and (s.min() < self.md[0] - 1e-9 or s.max() > self.md[-1] + 1e-9):
            raise ValueError(f"measured depth outside the survey [{self.md[0]:g}, {self.md[-1]:g}] m")
        j = np.clip(np.searchsorted(self.md, s, side="right") - 1, 0, len(self.md) - 2)
        d_md = self.md[j + 1] - self.md[j]
        f = np.clip((s - self.md[j]) / d_md, 0.0, 1.0)
        t1, t2, beta = self.tangent[j], self.tangent[j + 1], self.dogleg[j]
        t = _slerp(t1, t2, beta, f)
        sub = f * beta                                   # dogleg from station j to s
        step = (s - self.md[j])[:, None] * 0.5 * (t1 + t) * _ratio_factor(sub)[:, None]
        return self.position[j] + step, t


def minimum_curvature(md, inclination_deg, azimuth_deg) -> WellPath:
    """The :class:`WellPath` of survey stations (measured depth m, inclination and azimuth
    in degrees), starting at the wellhead (position 0 at the first station)."""
    md = np.asarray(md, float)
    t = tangent_vectors(np.radians(inclination_deg), np.radians(azimuth_deg))
    beta = _dogleg(t[:-1], t[1:])
    steps = 0.5 * np.diff(md)[:, None] * (t[:-1] + t[1:]) * _ratio_factor(beta)[:, None]
    pos = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    return WellPath(md=md, tangent=t, position=pos, dogleg=beta)


def well_path(well) -> WellPath:
    """The :class:`WellPath` of a :class:`drillstring.well.Well`'s survey."""
    s = well.survey
    return minimum_curvature([x.md for x in s], [x.inclination for x in s], [x.azimuth for x in s])

