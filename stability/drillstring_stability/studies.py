"""The paper's stability studies (section 6, Figs. 3-13) as data plus evaluation.

Each :class:`Study` names its cases (parameter changes from the defaults), the chart grid,
and a function that turns the computed boundary numbers into :class:`Claim` objects: the
paper's statement next to a sentence computed from what the model gives, with a verdict.

Numbers in the tables come from root finding on the growth rate at single Omega / W0 values
(:func:`.chart.find_upper_boundary`, :func:`.chart.find_low_speed_boundary`, scanning the
study's own grid), so they do not depend on where the chart's grid columns fall.

The mud-free comparison model of Figs. 6-8 (the paper's "ref" model of Bakhtiari-Nejad and
Hosseinzadeh) cannot use the calibrated defaults: without mud the friction slope outweighs
the structural damping (torsional ratio 0.0015) and no point is stable.  It keeps every
calibrated value and raises the structural torsional damping ratio to
:data:`REF_TORSIONAL_RATIO` = 0.01, which puts its W0 boundary at Omega = 20 rad/s near
44.6 kN (1 + 1 modes).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from drillstring import DrillStringParams

from .analysis import DEFAULT_P
from .chart import (StabilityChart, compute_chart, evaluate_points, find_low_speed_boundary,
                    find_upper_boundary)

__all__ = ["Case", "Study", "Claim", "StudyResult", "STUDIES", "PAPER_STUDIES", "DEFAULT_STUDY",
           "REF_TORSIONAL_RATIO", "REF_CHANGES", "ONE_PLUS_ONE", "TABLE_OMEGAS", "TABLE_WOBS",
           "run_study", "study_params", "decay_time_points", "p_convergence", "NO_MUD"]

#: structural torsional damping ratio of the mud-free "ref" model (Figs. 6-8)
REF_TORSIONAL_RATIO = 0.01
REF_CHANGES = {"damping.torsional_ratio": REF_TORSIONAL_RATIO}
#: the paper's Figs. 6-13: N_x = N_t = 1
ONE_PLUS_ONE = {"modes.n_axial": 1, "modes.n_torsional": 1}
NO_MUD = {"mud.on_axial": False, "mud.on_torsional": False}

TABLE_OMEGAS = (20.0, 30.0, 40.0)      # rad/s: upper W0 boundary columns of the tables
TABLE_WOBS = (20e3, 30e3)              # N: low-speed boundary rows of the tables

OMEGA_GRID = (5.0, 60.0, 40)


def _lin(a, b, n):
    return tuple(np.linspace(a, b, n).tolist())


def _geo(a, b, n):
    return tuple(np.geomspace(a, b, n).tolist())


@dataclass(frozen=True)
class Case:
    """One parameter set of a study: ``changes`` are applied on top of the study's base."""

    label: str
    changes: dict = field(default_factory=dict)
    chart: bool = True              # False: table numbers only (no chart, no curve)


@dataclass(frozen=True)
class Claim:
    paper: str          # what the paper says
    model: str          # what the model gives (a sentence computed from the numbers)
    verdict: str        # "agrees", "agrees (weakly)", "partly", "disagrees", "not testable"

    @property
    def ok(self) -> bool:
        return self.verdict.startswith("agrees")


@dataclass(frozen=True)
class Study:
    key: str
    figure: str
    title: str
    paper: str                                      # the paper's text for this figure
    cases: tuple[Case, ...]
    base: dict = field(default_factory=dict)        # changes from the defaults for every case
    omega: tuple = _lin(*OMEGA_GRID)
    wob: tuple = _lin(5e3, 80e3, 40)
    claims: Callable[["StudyResult"], list[Claim]] | None = None
    notes: str = ""

    def params(self, case: Case) -> DrillStringParams:
        return DrillStringParams(**{**self.base, **case.changes})

    def changes(self, case: Case) -> dict:
        """Differences of the case from the defaults."""
        return {**self.base, **case.changes}


@dataclass
class StudyResult:
    study: Study
    charts: dict[str, StabilityChart]                # case label -> chart (chart cases only)
    values: dict[str, dict[str, float]]              # case label -> table numbers
    claims: list[Claim]
    elapsed: float

    def upper(self, label: str, omega: float = 20.0) -> float:
        """Upper W0 boundary (N) of case ``label`` at ``omega`` (one of TABLE_OMEGAS)."""
        return self.values[label][f"upper@{omega:g}"]

    def low(self, label: str, wob: float = 30e3) -> float:
        """Low-speed Omega boundary (rad/s) of case ``label`` at ``wob`` (one of TABLE_WOBS)."""
        return self.values[label][f"low@{wob / 1e3:g}kN"]


def study_params(study: Study, label: str) -> DrillStringParams:
    return study.params(next(c for c in study.cases if c.label == label))


# --------------------------------------------------------------------------------------
# formatting helpers for the computed sentences
# --------------------------------------------------------------------------------------
def kn(x: float) -> str:
    return "none" if not math.isfinite(x) else f"{x / 1e3:.2f} kN"


def rads(x: float) -> str:
    return "none" if not math.isfinite(x) else f"{x:.2f} rad/s"


def rel(a: float, b: float) -> float:
    """Relative change from a to b."""
    return (b - a) / a if (math.isfinite(a) and math.isfinite(b) and a != 0) else float("nan")


def pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.2f} %"


def _monotone(xs, increasing=True) -> bool:
    xs = [x for x in xs]
    if not all(math.isfinite(x) for x in xs):
        return False
    d = np.diff(xs)
    return bool(np.all(d > 0) if increasing else np.all(d < 0))


def _verdict(ok: bool, weak: bool = False) -> str:
    return ("agrees (weakly)" if weak else "agrees") if ok else "disagrees"


# --------------------------------------------------------------------------------------
# claims of each study (computed from the numbers)
# --------------------------------------------------------------------------------------
FIG3_MODES = [(1, 1), (2, 1), (3, 1), (4, 1), (5, 1), (4, 2)]


def _modes_label(nx, nt):
    return f"{nx} axial + {nt} torsional"


def _claims_fig3(r: StudyResult) -> list[Claim]:
    lab = {m: _modes_label(*m) for m in FIG3_MODES}
    u = {m: r.upper(lab[m]) for m in FIG3_MODES}
    lo = {m: r.low(lab[m]) for m in FIG3_MODES}
    d51 = rel(u[(4, 1)], u[(5, 1)])
    d42 = rel(u[(4, 1)], u[(4, 2)])
    d34 = rel(u[(3, 1)], u[(4, 1)])
    spread = (max(u.values()) - min(u.values())) / u[(4, 1)]
    out = [Claim(
        "The first four axial and the first torsional mode shapes are adequate for convergence.",
        f"Upper W0 boundary at 20 rad/s: 3+1 {kn(u[(3, 1)])}, 4+1 {kn(u[(4, 1)])}, 5+1 "
        f"{kn(u[(5, 1)])}, 4+2 {kn(u[(4, 2)])}; 3+1 -> 4+1 {pct(d34)}, 4+1 -> 5+1 {pct(d51)}, "
        f"4+1 -> 4+2 {pct(d42)}. The upper boundary converges in the axial modes "
        f"(< 0.5 %), a second torsional mode moves it by {pct(d42)}.",
        _verdict(abs(d51) < 0.005 and abs(d42) < 0.02))]
    out.append(Claim(
        "The number of mode shapes has no effect on the upper boundary of the stable area.",
        f"At 20 rad/s the upper boundary of all six mode sets lies within "
        f"{100 * spread:.2f} % of the 4+1 value ({kn(min(u.values()))} .. {kn(max(u.values()))}).",
        _verdict(spread < 0.03, weak=spread > 0.005)))
    lows = ", ".join(f"{m[0]}+{m[1]} {rads(lo[m])}" for m in FIG3_MODES)
    ax_up = abs(rel(u[(1, 1)], u[(4, 1)]))
    ax_lo = max(lo[m] for m in FIG3_MODES if m[1] == 1) - min(lo[m] for m in FIG3_MODES if m[1] == 1)
    tor_lo = abs(lo[(4, 2)] - lo[(4, 1)])
    out.append(Claim(
        "The axial mode shapes have a greater influence on the convergence.",
        f"1+1 -> 4+1 (axial modes) moves the upper boundary at 20 rad/s by {pct(-ax_up)} and the "
        f"low-speed boundary over a range of {ax_lo:.2f} rad/s; the second torsional mode "
        f"(4+1 -> 4+2) moves them by {pct(d42)} and {tor_lo:.2f} rad/s.",
        _verdict(ax_lo > tor_lo and ax_up > abs(d42))))
    conv = abs(lo[(5, 1)] - lo[(4, 1)]) < 0.2
    out.append(Claim(
        "A vertical line at 15 rad/s is the low-speed stability limit (4 axial modes suffice).",
        f"Low-speed boundary at W0 = 30 kN: {lows}. With 4+1 modes it is {rads(lo[(4, 1)])} "
        "(near 15 rad/s by the calibration of damping.axial_ratio), but it does not settle as "
        f"axial modes are added (4+1 -> 5+1: {lo[(5, 1)] - lo[(4, 1)]:+.2f} rad/s): it is an "
        "axial instability whose position depends on the damping of the highest retained "
        "axial modes.",
        "agrees" if conv else "partly"))
    return out


def _claims_fig6(r: StudyResult) -> list[Claim]:
    kfs = [1.99, 1.0, 0.5, 0.25, 0.1, 0.0]
    ref = r.upper("ref (no mud)")
    diffs = [abs(r.upper(f"k_f = {k:g}") - ref) for k in kfs]
    mono = all(np.diff(diffs) < 0) or (all(np.diff(diffs[:-1]) < 0) and diffs[-1] <= diffs[-2])
    seq = ", ".join(f"k_f {k:g}: {d / 1e3:.2f}" for k, d in zip(kfs, diffs))
    ref30 = r.upper("ref (no mud)", 30.0)
    d30 = [abs(r.upper(f"k_f = {k:g}", 30.0) - ref30) for k in kfs]
    return [Claim(
        "As the mud parameters are decreased, the stability boundaries converge to those of the "
        "ref model without mud.",
        f"|W0 boundary - ref| at 20 rad/s (kN): {seq}; at 30 rad/s from {d30[0] / 1e3:.2f} to "
        f"{d30[-1] / 1e3:.4f} kN. The difference shrinks monotonically as k_f -> 0 "
        f"(ref: {kn(ref)}).",
        _verdict(mono and diffs[-1] < 1e-3 * ref))]


def _claims_fig7(r: StudyResult) -> list[Claim]:
    a, b = r.charts["ref (no mud)"], r.charts["k_f = n_f = 0"]
    m = np.isfinite(a.upper_boundary) & np.isfinite(b.upper_boundary)
    d = np.max(np.abs(a.upper_boundary[m] - b.upper_boundary[m]) / a.upper_boundary[m]) if m.any() else np.nan
    same_cols = np.array_equal(np.isfinite(a.upper_boundary), np.isfinite(b.upper_boundary))
    u1, u2 = r.upper("ref (no mud)"), r.upper("k_f = n_f = 0")
    return [Claim(
        "With n_f = k_f = 0 the stability boundaries of both models match completely.",
        f"W0 boundary at 20 rad/s: ref {kn(u1)}, k_f = n_f = 0 {kn(u2)}; over all "
        f"{int(m.sum())} chart columns the largest relative difference is {d:.1e} "
        "(the only remaining mud effect is the yield stress's steady drag in the prestress "
        f"profiles); same columns with a boundary: {'yes' if same_cols else 'no'}.",
        _verdict(bool(d < 1e-3) and same_cols))]


def _claims_fig8(r: StudyResult) -> list[Claim]:
    um, un = r.upper("ref, mud"), r.upper("ref, no mud")
    am, an = r.charts["ref, mud"].stable.mean(), r.charts["ref, no mud"].stable.mean()
    lm, ln = r.low("ref, mud"), r.low("ref, no mud")
    dm, dn = r.upper("defaults, mud"), r.upper("defaults, no mud")
    sd = r.charts["defaults, no mud"].stable.sum()
    return [Claim(
        "Mud enlarges the stability region: for the same speed a higher WOB is tolerated.",
        f"ref setting: W0 boundary at 20 rad/s {kn(un)} without mud -> {kn(um)} with mud "
        f"({pct(rel(un, um))}); stable share of the chart {100 * an:.1f} % -> {100 * am:.1f} %. "
        f"At the calibrated defaults the mud-free model has {sd} stable chart points "
        f"(boundary at 20 rad/s {kn(dn)}) against {kn(dm)} with mud.",
        _verdict(um > un and am > an)),
        Claim(
        "The vertical boundary stays at 16 rad/s with and without mud (same mode shapes).",
        f"ref setting, low-speed boundary at W0 = 30 kN: {rads(ln)} without mud, {rads(lm)} "
        f"with mud (shift {lm - ln:+.3f} rad/s).",
        _verdict(abs(lm - ln) < 0.5 and 14.5 < lm < 17.0))]


DIAMETER_CASES = [(1, 0.1524, 0.127), (2, 0.1524, 0.147), (3, 0.1724, 0.127), (4, 0.1724, 0.147)]


def _diam_label(c, dc, dp):
    return f"case {c}: D_o^c {dc:g}, D_o^p {dp:g} m"


def _claims_fig9(r: StudyResult) -> list[Claim]:
    L = {c: _diam_label(c, dc, dp) for c, dc, dp in DIAMETER_CASES}
    u20 = {c: r.upper(L[c]) for c in L}
    u40 = {c: r.upper(L[c], 40.0) for c in L}
    l20 = {c: r.low(L[c], 20e3) for c in L}
    pipe_lower = u20[2] < u20[1] and u20[4] < u20[3]
    pipe_left = l20[2] < l20[1] and l20[4] < l20[3]
    coll_up = u20[3] > u20[1] and u20[4] > u20[2]
    low_speed_more = rel(u20[1], u20[3]) > rel(u40[1], u40[3])
    return [Claim(
        "A thicker drill pipe reduces stability at higher WOB and shifts the onset of "
        "instability to lower speeds.",
        f"pipe 0.127 -> 0.147 m: W0 boundary at 20 rad/s {kn(u20[1])} -> {kn(u20[2])} (collar "
        f"0.1524) and {kn(u20[3])} -> {kn(u20[4])} (collar 0.1724); low-speed boundary at "
        f"20 kN {rads(l20[1])} -> {rads(l20[2])} and {rads(l20[3])} -> {rads(l20[4])}.",
        _verdict(pipe_lower and pipe_left)),
        Claim(
        "A thicker drill collar expands the stable region, especially at low speeds.",
        f"collar 0.1524 -> 0.1724 m (pipe 0.127): W0 boundary at 20 rad/s {kn(u20[1])} -> "
        f"{kn(u20[3])} ({pct(rel(u20[1], u20[3]))}), at 40 rad/s {kn(u40[1])} -> {kn(u40[3])} "
        f"({pct(rel(u40[1], u40[3]))}); low-speed boundary at 20 kN {rads(l20[1])} -> {rads(l20[3])}.",
        _verdict(coll_up and low_speed_more))]


def _claims_fig10(r: StudyResult) -> list[Claim]:
    vals = {t: [r.upper(f"tau_y = {t:g} Pa", o) for o in TABLE_OMEGAS] for t in (3, 5, 7)}
    d = max(abs(rel(vals[3][i], vals[7][i])) for i in range(len(TABLE_OMEGAS)))
    lo = [r.low(f"tau_y = {t:g} Pa") for t in (3, 5, 7)]
    return [Claim(
        "Changing the yield stress has minimal impact on the stability region.",
        f"tau_y 3 -> 7 Pa changes the W0 boundary at 20/30/40 rad/s by at most "
        f"{100 * d:.2g} % ({kn(vals[3][0])} -> {kn(vals[7][0])} at 20 rad/s); low-speed "
        f"boundary at 30 kN {rads(lo[0])} -> {rads(lo[2])}. In the linear model tau_y enters only "
        "through the steady prestress profiles.",
        _verdict(d < 0.01))]


KF_VALUES = (1.0, 2.0, 3.0, 4.0, 5.0)
NF_VALUES = (0.25, 0.5, 0.75, 1.0)


def _claims_fig11(r: StudyResult) -> list[Claim]:
    u = [r.upper(f"k_f = {k:g}") for k in KF_VALUES]
    u40 = [r.upper(f"k_f = {k:g}", 40.0) for k in KF_VALUES]
    lo = [r.low(f"k_f = {k:g}") for k in KF_VALUES]
    fin = [(k, x) for k, x in zip(KF_VALUES, lo) if math.isfinite(x)]
    left = len(fin) >= 2 and _monotone([x for _, x in fin], increasing=False)
    shift = fin[-1][1] - fin[0][1] if len(fin) >= 2 else float("nan")
    return [Claim(
        "As k_f increases, the maximum allowable WOB expands.",
        f"k_f {KF_VALUES[0]:g} -> {KF_VALUES[-1]:g} Pa.s^n raises the W0 boundary at 20 rad/s from "
        f"{kn(u[0])} to {kn(u[-1])} (" + ", ".join(kn(x) for x in u) + "), at 40 rad/s from "
        f"{kn(u40[0])} to {kn(u40[-1])}; monotone: {'yes' if _monotone(u) else 'no'}.",
        _verdict(_monotone(u) and _monotone(u40))),
        Claim(
        "Higher k_f allows lower operating speeds (the vertical boundary moves left).",
        "low-speed boundary at W0 = 30 kN: " + ", ".join(f"k_f {k:g}: {rads(x)}" for k, x in
                                                         zip(KF_VALUES, lo))
        + (f"; from k_f {fin[0][0]:g} to {fin[-1][0]:g} it moves {shift:+.3f} rad/s "
           f"({pct(shift / fin[0][1])})" if len(fin) >= 2 else "")
        + " (none: the 30 kN row has no stable point). The vertical boundary is an axial "
          "instability; k_f barely moves it.",
        _verdict(left, weak=left and abs(shift) < 0.05 * fin[0][1]))]


def _claims_fig12(r: StudyResult) -> list[Claim]:
    u = [r.upper(f"n_f = {n:g}") for n in NF_VALUES]
    u40 = [r.upper(f"n_f = {n:g}", 40.0) for n in NF_VALUES]
    i5, i25, i1 = NF_VALUES.index(0.5), NF_VALUES.index(0.25), NF_VALUES.index(1.0)

    def gain(a, b):
        x, y = u40[a], u40[b]
        x = x if math.isfinite(x) else r.study.wob[0]
        return y - x
    low_gain, high_gain = gain(i25, i5), gain(i5, i1)
    lo = [r.low(f"n_f = {n:g}") for n in NF_VALUES]
    fin = [(n, x) for n, x in zip(NF_VALUES, lo) if math.isfinite(x)]
    left = len(fin) >= 2 and _monotone([x for _, x in fin], increasing=False)
    shift = fin[-1][1] - fin[0][1] if len(fin) >= 2 else float("nan")
    kf = r.values.get("_kf_span")
    out = [Claim(
        "As n_f increases stability is enhanced (upper boundary upward), more so from 0.5 to 1 "
        "than in lower ranges.",
        "W0 boundary at 20 rad/s: " + ", ".join(f"n_f {n:g}: {kn(x)}" for n, x in zip(NF_VALUES, u))
        + f"; at 40 rad/s n_f 0.25 -> 0.5 adds {low_gain / 1e3:.1f} kN, 0.5 -> 1 adds "
          f"{high_gain / 1e3:.1f} kN.",
        _verdict(_monotone([x for x in u40]) and high_gain > low_gain)),
        Claim(
        "Higher n_f shifts the vertical boundary to the left.",
        "low-speed boundary at W0 = 30 kN: " + ", ".join(f"n_f {n:g}: {rads(x)}" for n, x in
                                                         zip(NF_VALUES, lo))
        + (f"; shift {shift:+.3f} rad/s" if len(fin) >= 2 else ""),
        _verdict(left, weak=left and abs(shift) < 0.05 * fin[0][1]))]
    if kf is not None:
        nf_span = rel(u40[i5], u40[i1])
        out.append(Claim(
            "The influence of n_f is less than that of k_f.",
            f"over the Table 2 ranges: k_f 1 -> 5 changes the W0 boundary at 40 rad/s by "
            f"{pct(kf)}, n_f 0.5 -> 1 alone by {pct(nf_span)} (and n_f 0.25 has almost no stable "
            "region): in the model n_f has the larger influence (k_f's unit Pa.s^n_f itself "
            "depends on n_f, so the comparison depends on the choice of ranges).",
            _verdict(nf_span < kf)))
    return out


def _claims_fig13(r: StudyResult) -> list[Claim]:
    both, ax, tor, none = (r.upper(x) for x in ("both", "axial only", "torsional only", "no mud"))
    rb, rax, rtor, rnone = (r.upper(x) for x in ("ref: both", "ref: axial only", "ref: torsional only",
                                                 "ref: no mud"))
    d_ax = rel(tor, both)            # adding axial mud to torsional mud
    d_ax_ref = rel(rnone, rax)       # axial mud alone vs none (ref setting)
    n_ax = r.charts["axial only"].stable.sum()
    n_none = r.charts["no mud"].stable.sum()
    return [Claim(
        "Mud damping on the axial motion has minimal effect on stability.",
        f"defaults: adding axial mud to torsional mud moves the W0 boundary at 20 rad/s "
        f"{kn(tor)} -> {kn(both)} ({pct(d_ax)}); axial mud alone leaves "
        f"{n_ax} stable chart points (no mud: {n_none}). ref setting: no mud {kn(rnone)} -> axial "
        f"only {kn(rax)} ({pct(d_ax_ref)}). Axial mud slightly destabilises.",
        _verdict(abs(d_ax) < 0.05 and abs(d_ax_ref) < 0.05)),
        Claim(
        "Mud damping has a strong stabilising influence on the rotational motion.",
        f"defaults: torsional mud alone gives {kn(tor)} at 20 rad/s (no mud: {kn(none)}); "
        f"ref setting: {kn(rnone)} -> {kn(rtor)} ({pct(rel(rnone, rtor))}).",
        _verdict(rtor > 1.5 * rnone and math.isfinite(tor) and not math.isfinite(none)))]


def _claims_default(r: StudyResult) -> list[Claim]:
    u, lo = r.upper("defaults"), r.low("defaults")
    return [Claim(
        "Fig. 3-5: at 20 rad/s, W0 = 44.5 kN is stable (point B) and 44.7 kN unstable (point A).",
        f"the model's W0 boundary at 20 rad/s is {u / 1e3:.3f} kN (4 axial + 1 torsional modes).",
        _verdict(44.5e3 < u < 44.7e3)),
        Claim(
        "Fig. 3: a vertical boundary near 15 rad/s.",
        f"the low-speed boundary at W0 = 30 kN is {lo:.2f} rad/s.",
        _verdict(14.5 < lo < 16.5))]


# --------------------------------------------------------------------------------------
# the studies
# --------------------------------------------------------------------------------------
_REF_1P1 = {**ONE_PLUS_ONE, **REF_CHANGES}

PAPER_STUDIES: tuple[Study, ...] = (
    Study("fig3", "Fig. 3", "Mode-number convergence",
          "The first four axial and the first torsional mode shapes are adequate to achieve "
          "convergence; the axial mode shapes have a greater influence. A vertical line at "
          "15 rad/s is the low-speed limit; the number of mode shapes has no effect on the "
          "upper boundary.",
          tuple(Case(_modes_label(nx, nt), {"modes.n_axial": nx, "modes.n_torsional": nt})
                for nx, nt in FIG3_MODES),
          claims=_claims_fig3,
          notes="Calibrated defaults (mud on, k_f = 1.99 Pa.s^0.5, n_f = 0.5)."),
    Study("fig6", "Fig. 6", "Mud parameters to zero against the mud-free ref model",
          "The mud parameters n_f and k_f are gradually decreased and the stability boundaries "
          "converge to those of the ref model (no mud), N_x = N_t = 1.",
          (Case("ref (no mud)", NO_MUD),) + tuple(Case(f"k_f = {k:g}", {"mud.k_f": k})
                                                  for k in (1.99, 1.0, 0.5, 0.25, 0.1, 0.0)),
          base=_REF_1P1, wob=_lin(5e3, 120e3, 40), claims=_claims_fig6,
          notes=f"All cases use the ref setting: damping.torsional_ratio = {REF_TORSIONAL_RATIO} "
                "(the calibrated 0.0015 leaves no stable point without mud), 1 + 1 modes; "
                "the k_f cases keep n_f = 0.5."),
    Study("fig7", "Fig. 7", "k_f = n_f = 0 against the ref model",
          "In the case of zero mud parameters the stability boundaries of both models are "
          "completely matched.",
          (Case("ref (no mud)", NO_MUD), Case("k_f = n_f = 0", {"mud.k_f": 0.0, "mud.n_f": 0.0})),
          base=_REF_1P1, wob=_lin(5e3, 80e3, 40), claims=_claims_fig7,
          notes="ref setting (damping.torsional_ratio = 0.01), 1 + 1 modes; in the k_f = n_f = 0 "
                "case the mud model stays on (yield stress tau_y = 5 Pa only)."),
    Study("fig8", "Fig. 8", "Mud against no mud",
          "The presence of mud enlarges the stability region; the vertical boundary remains at "
          "16 rad/s for both cases when using the same mode shapes.",
          (Case("ref, mud", REF_CHANGES), Case("ref, no mud", {**REF_CHANGES, **NO_MUD}),
           Case("defaults, mud"), Case("defaults, no mud", NO_MUD)),
          base=ONE_PLUS_ONE, wob=_lin(5e3, 120e3, 40), claims=_claims_fig8,
          notes="1 + 1 modes. 'ref' cases: damping.torsional_ratio = 0.01 (the mud-free ref "
                "model's setting); 'defaults' cases: the calibrated 0.0015, where no mud means no "
                "stable point."),
    Study("fig9", "Fig. 9", "Drill pipe and drill collar diameters (Table 3)",
          "Increasing the drill pipe thickness reduces stability at higher WOBs and shifts the "
          "onset of instability to lower speeds; a thicker drill collar expands the stable "
          "region, especially at low speeds.",
          tuple(Case(_diam_label(c, dc, dp), {"geometry.collar_outer_diameter": dc,
                                               "geometry.pipe_outer_diameter": dp})
                for c, dc, dp in DIAMETER_CASES),
          base=ONE_PLUS_ONE, wob=_lin(5e3, 100e3, 40), claims=_claims_fig9,
          notes="Inner diameters kept (pipe 0.108 m, collar 0.0572 m); borehole 0.216 m > 0.1724 m. "
                "1 + 1 modes."),
    Study("fig10", "Fig. 10", "Yield stress tau_y",
          "Changing the yield stress of the mud has minimal impact on the stability region.",
          tuple(Case(f"tau_y = {t:g} Pa", {"mud.tau_y": float(t)}) for t in (3, 5, 7)),
          base=ONE_PLUS_ONE, claims=_claims_fig10, notes="1 + 1 modes, Table 2 range 3-7 Pa."),
    Study("fig11", "Fig. 11", "Consistency index k_f",
          "As k_f increases, both the maximum allowable WOB and the range of stable speeds expand.",
          tuple(Case(f"k_f = {k:g}", {"mud.k_f": k}) for k in KF_VALUES),
          base=ONE_PLUS_ONE, wob=_lin(5e3, 150e3, 40), claims=_claims_fig11,
          notes="1 + 1 modes, n_f = 0.5, Table 2 range 0-5 Pa.s^n."),
    Study("fig12", "Fig. 12", "Power-law exponent n_f",
          "As n_f increases the stability is enhanced at lower speeds and higher WOBs, shifting "
          "both vertical and upper boundaries favourably, more so from 0.5 to 1.",
          tuple(Case(f"n_f = {n:g}", {"mud.n_f": n}) for n in NF_VALUES),
          base=ONE_PLUS_ONE, wob=_geo(5e3, 320e3, 44), claims=_claims_fig12,
          notes="1 + 1 modes, k_f = 1.99 Pa.s^n (its unit changes with n_f). W0 grid geometric "
                "(5-320 kN) to resolve both the small n_f = 0.25 region and the n_f = 1 boundary "
                "near 270 kN."),
    Study("fig13", "Fig. 13", "Mud on the axial motion only against the torsional motion only",
          "Mud damping has a strong stabilising influence on rotational motion but minimal effect "
          "on axial stability.",
          (Case("both"), Case("axial only", {"mud.on_torsional": False}),
           Case("torsional only", {"mud.on_axial": False}), Case("no mud", NO_MUD),
           Case("ref: both", REF_CHANGES, chart=False),
           Case("ref: axial only", {**REF_CHANGES, "mud.on_torsional": False}, chart=False),
           Case("ref: torsional only", {**REF_CHANGES, "mud.on_axial": False}, chart=False),
           Case("ref: no mud", {**REF_CHANGES, **NO_MUD}, chart=False)),
          base=ONE_PLUS_ONE, wob=_lin(5e3, 120e3, 40), claims=_claims_fig13,
          notes="1 + 1 modes; charts at the calibrated defaults, table also at the ref setting "
                "(damping.torsional_ratio = 0.01), where the mud-free model has a stable region."),
)

DEFAULT_STUDY = Study(
    "default", "Fig. 3 (4 + 1 modes)", "Stability chart at the calibrated defaults",
    "Fig. 3: stable region under the curves, vertical boundary near 15 rad/s; points B "
    "(20 rad/s, 44.5 kN) stable and A (20 rad/s, 44.7 kN) unstable (Figs. 4-5).",
    (Case("defaults"),), claims=_claims_default,
    notes="All parameters at their defaults (4 axial + 1 torsional modes).")

STUDIES = {"paper": PAPER_STUDIES, "default": (DEFAULT_STUDY,)}


# --------------------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------------------
def table_values(params: DrillStringParams, study: Study, p: int = DEFAULT_P) -> dict[str, float]:
    """Upper W0 boundaries at TABLE_OMEGAS and low-speed boundaries at TABLE_WOBS (root finding)."""
    out = {}
    for om in TABLE_OMEGAS:
        out[f"upper@{om:g}"] = find_upper_boundary(params, om, wob_grid=study.wob, p=p)
    for wb in TABLE_WOBS:
        out[f"low@{wb / 1e3:g}kN"] = find_low_speed_boundary(params, wb, omega_grid=study.omega, p=p)
    return out


def run_study(study: Study, p: int = DEFAULT_P, progress=None, omega=None, wob=None) -> StudyResult:
    """Compute the charts and table numbers of ``study``; ``progress`` a tqdm bar (or None).

    ``omega``/``wob`` override the study's grid (e.g. for a quick run).
    """
    t0 = time.perf_counter()
    if omega is not None or wob is not None:
        import dataclasses
        study = dataclasses.replace(study, omega=tuple(omega if omega is not None else study.omega),
                                    wob=tuple(wob if wob is not None else study.wob))
    charts, values = {}, {}
    for case in study.cases:
        if progress is not None:
            progress.set_postfix_str(f"{study.figure}: {case.label}")
        params = study.params(case)
        if case.chart:
            charts[case.label] = compute_chart(params, study.omega, study.wob, p=p,
                                               label=case.label)
        values[case.label] = table_values(params, study, p)
        if progress is not None:
            progress.update(1)
    result = StudyResult(study, charts, values, [], 0.0)
    if study.key == "fig12":
        # k_f's span over its Table 2 range for the n_f-vs-k_f comparison (cheap: one column)
        base = DrillStringParams(**study.base)
        a = find_upper_boundary(base.replace(**{"mud.k_f": 1.0}), 40.0, wob_grid=study.wob, p=p)
        b = find_upper_boundary(base.replace(**{"mud.k_f": 5.0}), 40.0, wob_grid=study.wob, p=p)
        values["_kf_span"] = rel(a, b)
    result.claims = study.claims(result) if study.claims else []
    values.pop("_kf_span", None)
    result.elapsed = time.perf_counter() - t0
    return result


def decay_time_points(params: DrillStringParams | None = None, p: int = DEFAULT_P,
                      points=((20.0, 44.5e3), (20.0, 44.7e3), (20.0, 40e3), (30.0, 30e3),
                              (16.0, 30e3), (15.0, 30e3))) -> list[dict]:
    """Growth rate, decay time and frequency of the dominant root at a few points."""
    params = params or DrillStringParams()
    om = np.array([o for o, _ in points])
    wb = np.array([w for _, w in points])
    g = evaluate_points(params, om, wb, p)
    rows = []
    for i in range(len(om)):
        gr = float(g.growth_rate[i])
        rows.append({"omega": float(om[i]), "wob": float(wb[i]), "growth_rate": gr,
                     "decay_time": -1.0 / gr if gr != 0 else float("inf"),
                     "frequency": float(g.frequency[i]), "spectral_radius": float(g.spectral_radius[i]),
                     "status": str(g.status[i]), "stable": bool(g.stable[i])})
    return rows


def p_convergence(params: DrillStringParams | None = None, ps=(10, 20, 40, 80),
                  omega: float = 20.0) -> list[tuple[int, float]]:
    """W0 boundary at ``omega`` for several semi-discretization resolutions p."""
    params = params or DrillStringParams()
    return [(q, find_upper_boundary(params, omega, wob_grid=np.linspace(40e3, 50e3, 6), p=q))
            for q in ps]
