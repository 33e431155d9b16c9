"""Set-point advisor: steer the driller's request into the linearly stable region, fast.

From a stability chart of the same string, bit and mud (computed once, at
initialisation, by :func:`drillstring_stability.advisor_map.stability_map`; here plain lists),
the advisor turns the driller's requested rotary speed and WOB into advised set-points:

* the request itself when the chart's growth rate there (bilinear between chart nodes)
  is at most ``-margin`` and it lies within the rig's limits;
* otherwise the stable chart node (growth rate <= -margin, within the limits) with the
  highest rate of penetration ROP = d(W) Omega / (2 pi), d(W) = (W - sigma a l) / (a eps
  zeta) (Eqs. 18, 58), among the nodes that ask no more than the request of either
  (Omega <= requested, W <= requested); if there is none, the stable node nearest the
  request (distances scaled by the limits' spans).  Ties go to the nearest.

The outputs move toward the advised point at bounded rates (``omega_rate``, ``wob_rate``):
they never jump.  A chart without any stable node within the limits is reported when
the advisor is built (:attr:`Advisor.warning`, naming the limits and the chart's ranges)
and the request then passes through (at the same bounded rates), nothing else chosen.
The output ``advised_decay_time`` is the time (s) a torsional oscillation at the target
point takes to decay to a tenth, ln(10) / -growth rate (negative where it grows: minus
the time to grow tenfold; 0 without a chart value).
Plain Python, no numpy.

**The default margin (5e-3 1/s) and why not a minute.**  A driller accepts a torsional
oscillation that decays to a tenth within about a minute of reaching the target: growth
rate <= -ln(10) / 60 s = -0.0384 1/s (:data:`DRILLER_MARGIN`).  The rig's chart (top
boundary ``speed_loop`` with the stiff PI's gains, kp = 145 kN.m.s, ki = 725 kN.m; 31 x 31
nodes over 5-60 rad/s, 10-80 kN) reaches at most -0.0136 1/s (at 30.7 rad/s, 10 kN: a
tenth in 169 s), so no set-point within the limits meets the minute with the stiff PI
(soft_speed's chart meets it at every cutting node; the cure for the stiff PI is the
loop, not the set-point).  Towards the request (40 rad/s, 60 kN) the margin trades ROP
for damping: 1e-3 -> (36.2 rad/s, 31 kN), -0.0013 1/s, 124 m/h; 3e-3 -> 109 m/h; 5e-3 ->
(38 rad/s, 24 kN), -0.0052 1/s, 91 m/h; 7e-3 -> 74 m/h; 1e-2 -> (32.5 rad/s, 17 kN),
44 m/h.  The rig after such a move starts with a severity of about 0.02 (the first mode
excited by the ramps; 20-40 s: 0.022, 0.019, 0.022 for the 1e-3, 3e-3, 7e-3 targets); it
falls to 0.005 by the end of the README's 300 s run at exp(-280 s * margin) <= 0.25, i.e.
margin >= 5e-3: the smallest margin that makes the move's oscillation fade within the
run, at the highest ROP that allows.  (The 5e-3 target's own move excites less, 0.0007
at 20-40 s: its 10 s WOB ramp is close to 4 periods of the first mode, 2.52 s; 280-300 s:
0.0002.)  In the rig the
decay follows the chart (7e-3: severity 0.0219 -> 0.0040 over 260 s, 0.0065 1/s;
1e-2: 0.0124 -> 0.0010, 0.0097 1/s).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from .base import ControlLaw, ControlSettingError, Port, Setting

__all__ = ["Advisor", "check_chart", "decay_time", "DEFAULT_MARGIN", "DRILLER_MARGIN"]

#: what a driller accepts: an oscillation decays to a tenth within a minute, growth rate
#: <= -ln(10) / 60 s = -0.0384 1/s
DRILLER_MARGIN = math.log(10.0) / 60.0
#: the default margin (1/s): a tenth in ln(10)/5e-3 = 461 s; the most the stiff PI rig's
#: chart allows at a useful ROP (module docstring)
DEFAULT_MARGIN = 5e-3


def decay_time(growth_rate: float) -> float:
    """Time (s) an oscillation growing at ``growth_rate`` (1/s) takes to decay to a tenth,
    ln(10) / -growth_rate: negative where it grows (minus the time to grow tenfold), 0 where
    there is no growth rate (0 or NaN: outside the chart).  Finite, as FMI outputs must be."""
    if not (growth_rate == growth_rate) or growth_rate == 0.0:
        return 0.0
    return math.log(10.0) / -growth_rate


def check_chart(chart: Mapping[str, Any]) -> list[str]:
    """Problems of a chart dict (omega, wob increasing lists; growth_rate rows = wob)."""
    problems = []
    for key in ("omega", "wob", "growth_rate", "cut_force", "friction_load"):
        if key not in chart:
            problems.append(f"advisor: chart has no {key!r}")
    if problems:
        return problems
    om, wb, g = chart["omega"], chart["wob"], chart["growth_rate"]
    for name, axis in (("omega", om), ("wob", wb)):
        if len(axis) < 2 or any(not (b > a) for a, b in zip(axis[:-1], axis[1:])):
            problems.append(f"advisor: chart {name} must be at least 2 increasing values")
    if len(g) != len(wb) or any(len(row) != len(om) for row in g):
        problems.append(f"advisor: chart growth_rate must be {len(wb)} rows (wob) of {len(om)} values (omega)")
    if not chart["cut_force"] > 0:
        problems.append(f"advisor: chart cut_force = {chart['cut_force']!r} N/m must be > 0")
    return problems


class Advisor(ControlLaw):
    """Advised (speed, WOB) set-points from a stability chart; see the module docstring."""

    name = "advisor"
    description = ("Stability advisor: the driller's request if it is linearly stable with margin, "
                   "else the stable point of highest ROP within the rig limits; bounded set-point rates")
    inputs = (
        Port("requested_speed", "rad/s", "Rotary speed the driller asks for"),
        Port("requested_wob", "N", "Weight on bit the driller asks for"),
    )
    outputs = (
        Port("speed_setpoint", "rad/s", "Advised top-drive speed set-point"),
        Port("wob_setpoint", "N", "Advised WOB set-point"),
        Port("advised_growth_rate", "1/s", "Chart growth rate at the advised target point"),
        Port("advised_decay_time", "s", "Time a torsional oscillation at the advised target point takes to "
             "decay to a tenth, ln(10) / -growth rate (negative: it grows, minus the time to grow "
             "tenfold; 0: no chart value)"),
    )
    settings = (
        Setting("omega_min", "rad/s", 5.0, "Lowest rotary speed the rig may run", low=0.0),
        Setting("omega_max", "rad/s", 60.0, "Highest rotary speed the rig may run", low=0.0, low_open=True),
        Setting("wob_min", "N", 10e3, "Lowest WOB the rig may hold", low=0.0),
        Setting("wob_max", "N", 80e3, "Highest WOB the rig may hold", low=0.0, low_open=True),
        Setting("margin", "1/s", DEFAULT_MARGIN, "Required stability margin: growth rate <= -margin "
                "(5e-3: an oscillation decays to a tenth in at most ln(10)/5e-3 = 461 s; see the module "
                "docstring for why not the driller's minute, ln(10)/60 s = 0.038 1/s)", low=0.0),
        Setting("omega_rate", "rad/s2", 1.0, "Largest rate of change of the speed set-point",
                low=0.0, low_open=True),
        Setting("wob_rate", "N/s", 2e3, "Largest rate of change of the WOB set-point", low=0.0, low_open=True),
        Setting("initial_speed", "rad/s", 20.0, "Speed set-point before the first step", low=0.0),
        Setting("initial_wob", "N", 44e3, "WOB set-point before the first step", low=0.0),
    )
    state_names = ("speed", "wob", "target_speed", "target_wob", "target_growth")

    def __init__(self, chart: Mapping[str, Any], **settings: Any):
        problems = check_chart(chart)
        if problems:
            raise ControlSettingError(self.name, problems)
        self.chart = {k: chart[k] for k in ("omega", "wob", "growth_rate", "cut_force", "friction_load")}
        super().__init__(**settings)

    @classmethod
    def _check_values(cls, values: dict[str, Any], bad: set[str]) -> list[str]:
        problems = []
        for lo, hi, unit in (("omega_min", "omega_max", "rad/s"), ("wob_min", "wob_max", "N")):
            if not bad & {lo, hi} and values[lo] >= values[hi]:
                problems.append(f"{cls.name}.{lo} = {values[lo]!r} {unit}: must be below "
                                f"{cls.name}.{hi} = {values[hi]!r} {unit}")
        return problems

    def _prepare(self) -> None:
        s, c = self.settings, self.chart
        self._nodes = []            # (omega, wob, rop) of the stable nodes within the limits
        for i, w in enumerate(c["wob"]):
            for j, om in enumerate(c["omega"]):
                g = c["growth_rate"][i][j]
                if self._within(om, w) and g == g and g <= -s["margin"]:
                    self._nodes.append((om, w, self.rate_of_penetration(om, w), g))
        self.warning = ""
        if not self._nodes:
            self.warning = (f"advisor: the chart has no point with growth rate <= -{s['margin']:g} 1/s within "
                            f"the rig limits omega [{s['omega_min']:g}, {s['omega_max']:g}] rad/s, wob "
                            f"[{s['wob_min']:g}, {s['wob_max']:g}] N (chart: omega [{c['omega'][0]:g}, "
                            f"{c['omega'][-1]:g}] rad/s, wob [{c['wob'][0]:g}, {c['wob'][-1]:g}] N); the "
                            f"request passes through unchanged")
        self._cache = None

    def _within(self, omega: float, wob: float) -> bool:
        s = self.settings
        return s["omega_min"] <= omega <= s["omega_max"] and s["wob_min"] <= wob <= s["wob_max"]

    def rate_of_penetration(self, omega: float, wob: float) -> float:
        """Steady ROP (m/s) at (omega, wob): depth of cut (Eq. 18) times omega / 2 pi (Eq. 58)."""
        depth = max(0.0, (wob - self.chart["friction_load"]) / self.chart["cut_force"])
        return depth * omega / (2.0 * math.pi)

    def growth_rate(self, omega: float, wob: float) -> float:
        """Chart growth rate at (omega, wob), bilinear between nodes; NaN outside the chart."""
        om, wb, g = self.chart["omega"], self.chart["wob"], self.chart["growth_rate"]
        if not (om[0] <= omega <= om[-1] and wb[0] <= wob <= wb[-1]):
            return math.nan
        j = min(max(_bracket(om, omega), 0), len(om) - 2)
        i = min(max(_bracket(wb, wob), 0), len(wb) - 2)
        x = (omega - om[j]) / (om[j + 1] - om[j])
        y = (wob - wb[i]) / (wb[i + 1] - wb[i])
        return ((1 - x) * (1 - y) * g[i][j] + x * (1 - y) * g[i][j + 1]
                + (1 - x) * y * g[i + 1][j] + x * y * g[i + 1][j + 1])

    def advise(self, omega: float, wob: float) -> tuple[float, float, float]:
        """The advised target (omega, wob, growth rate) for a request (cached per request)."""
        if self._cache is not None and self._cache[0] == (omega, wob):
            return self._cache[1]
        g = self.growth_rate(omega, wob)
        s = self.settings
        if not self._nodes or (self._within(omega, wob) and g == g and g <= -s["margin"]):
            result = (omega, wob, g)
        else:
            span_o = s["omega_max"] - s["omega_min"]
            span_w = s["wob_max"] - s["wob_min"]

            def distance(node):
                return math.hypot((node[0] - omega) / span_o, (node[1] - wob) / span_w)

            below = [n for n in self._nodes if n[0] <= omega and n[1] <= wob]
            if below:
                best = max(n[2] for n in below)
                pick = min((n for n in below if n[2] >= best * (1.0 - 1e-12)), key=distance)
            else:
                pick = min(self._nodes, key=distance)
            result = (pick[0], pick[1], pick[3])
        self._cache = ((omega, wob), result)
        return result

    def _reset_state(self) -> None:
        s = self.settings
        x = self._x
        x["speed"], x["wob"] = s["initial_speed"], s["initial_wob"]
        x["target_speed"], x["target_wob"] = x["speed"], x["wob"]
        x["target_growth"] = self.growth_rate(x["speed"], x["wob"])
        if x["target_growth"] != x["target_growth"]:
            x["target_growth"] = 0.0

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        s, x = self.settings, self._x
        om, wb, g = self.advise(float(inputs["requested_speed"]), float(inputs["requested_wob"]))
        x["target_speed"], x["target_wob"] = om, wb
        x["target_growth"] = g if g == g else 0.0
        x["speed"] += _clip(om - x["speed"], s["omega_rate"] * dt)
        x["wob"] += _clip(wb - x["wob"], s["wob_rate"] * dt)

    def _outputs(self) -> dict[str, float]:
        x = self._x
        return {"speed_setpoint": x["speed"], "wob_setpoint": x["wob"], "advised_growth_rate": x["target_growth"],
                "advised_decay_time": decay_time(x["target_growth"])}


def _bracket(axis, value) -> int:
    lo, hi = 0, len(axis) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if axis[mid] <= value:
            lo = mid
        else:
            hi = mid
    return lo


def _clip(delta: float, limit: float) -> float:
    return max(-limit, min(limit, delta))
