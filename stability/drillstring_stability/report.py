"""The stability report: the paper's studies (or one default chart) as report.md + report.html.

``build_report("paper", out)`` runs every study of :data:`.studies.PAPER_STUDIES`, writes
one PNG per study, each case's parameters as TOML, boundary data as CSV, and a report
(Markdown and HTML, images beside it) with: the parameters used (differences from the
defaults plus the defaults' TOML), a table of boundary numbers per study, the paper's
claims beside what the model gives (sentences computed from the numbers), the calibration
(from the schema's provenance strings) and the near-boundary decay times.
"""
from __future__ import annotations

import csv
import html
import math
import platform
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from drillstring import FIELDS, DrillStringParams

from .analysis import DEFAULT_P
from .studies import (REF_TORSIONAL_RATIO, STUDIES, TABLE_OMEGAS, TABLE_WOBS, Study, StudyResult,
                      decay_time_points, p_convergence, run_study)

__all__ = ["build_report", "build_severity_report", "ReportResult", "calibration_rows", "format_changes"]


@dataclass
class ReportResult:
    out: Path
    markdown: Path
    html: Path
    results: list[StudyResult]
    elapsed: float


# --------------------------------------------------------------------------------------
# a tiny document model rendered to Markdown and HTML
# --------------------------------------------------------------------------------------
class Doc:
    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level: int, text: str, anchor: str | None = None):
        self.blocks.append(("h", level, text, anchor))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def ul(self, items):
        self.blocks.append(("ul", list(items)))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def img(self, src: str, alt: str):
        self.blocks.append(("img", src, alt))

    def code(self, text: str):
        self.blocks.append(("code", text))

    # --- renderers ---------------------------------------------------------------------
    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out.append("#" * b[1] + " " + b[2])
            elif kind == "p":
                out.append(b[1])
            elif kind == "ul":
                out.append("\n".join(f"- {x}" for x in b[1]))
            elif kind == "table":
                def cell(x):
                    return str(x).replace("|", "\\|").replace("\n", " ")
                lines = ["| " + " | ".join(cell(x) for x in b[1]) + " |",
                         "|" + "|".join("---" for _ in b[1]) + "|"]
                lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in b[2]]
                out.append("\n".join(lines))
            elif kind == "img":
                out.append(f"![{b[2]}]({b[1]})")
            elif kind == "code":
                out.append("```toml\n" + b[1].rstrip() + "\n```")
        return "\n\n".join(out) + "\n"

    def write(self, out: Path, title: str) -> tuple[Path, Path]:
        """``out/report.md`` and ``out/report.html``; returns their paths."""
        md, ht = out / "report.md", out / "report.html"
        md.write_text(self.markdown())
        ht.write_text(self.html(title))
        return md, ht

    def html(self, title: str) -> str:
        e = html.escape
        body = []
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                anchor = f' id="{e(b[3])}"' if b[3] else ""
                body.append(f"<h{b[1]}{anchor}>{e(b[2])}</h{b[1]}>")
            elif kind == "p":
                body.append(f"<p>{_inline_html(b[1])}</p>")
            elif kind == "ul":
                body.append("<ul>" + "".join(f"<li>{_inline_html(x)}</li>" for x in b[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{_inline_html(str(x))}</th>" for x in b[1])
                rows = "".join("<tr>" + "".join(f"<td>{_inline_html(str(x))}</td>" for x in r) + "</tr>"
                               for r in b[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "img":
                body.append(f'<figure><img src="{e(b[1])}" alt="{e(b[2])}">'
                            f"<figcaption>{e(b[2])}</figcaption></figure>")
            elif kind == "code":
                body.append(f"<pre><code>{e(b[1])}</code></pre>")
        style = ("body{font-family:sans-serif;max-width:1000px;margin:2em auto;line-height:1.45}"
                 "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
                 "td,th{border:1px solid #bbb;padding:3px 7px;vertical-align:top}"
                 "th{background:#eee}img{max-width:100%}pre{background:#f6f6f6;padding:8px;"
                 "overflow-x:auto;font-size:80%}code{background:#f3f3f3}"
                 "figure{margin:1em 0}figcaption{font-size:85%;color:#555}")
        return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{e(title)}</title>"
                f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def _inline_html(text: str) -> str:
    """Escape, then render `code` spans and [text](link) links."""
    import re
    s = html.escape(text)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    s = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', s)
    s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
    return s


# --------------------------------------------------------------------------------------
# content helpers
# --------------------------------------------------------------------------------------
def _fmt_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def format_changes(changes: dict) -> str:
    """``a.b = 1, c.d = false`` with units, or "defaults"."""
    if not changes:
        return "defaults"
    parts = []
    for k, v in changes.items():
        unit = FIELDS[k].unit if k in FIELDS else ""
        unit = "" if unit in ("", "1") else f" {unit}"
        parts.append(f"`{k} = {_fmt_value(v)}`{unit}")
    return ", ".join(parts)


def calibration_rows() -> list[list[str]]:
    """Schema fields whose provenance says calibrated or assumed: path, default, unit, provenance."""
    rows = []
    for path, f in FIELDS.items():
        prov = f.provenance.lower()
        if prov.startswith("calibrated") or prov.startswith("assumed"):
            rows.append([f"`{path}`", _fmt_value(f.default), f.unit or "-", f.provenance])
    rows.sort(key=lambda r: (not r[3].lower().startswith("calibrated"), r[0]))
    return rows


def _kn(x):
    return "none" if not math.isfinite(x) else f"{x / 1e3:.3f}"


def _rs(x):
    return "none" if not math.isfinite(x) else f"{x:.3f}"


def _table_header():
    return (["case"] + [f"W0 boundary at {o:g} rad/s (kN)" for o in TABLE_OMEGAS]
            + [f"low-speed boundary at {w / 1e3:g} kN (rad/s)" for w in TABLE_WOBS]
            + ["stable share of chart"])


def _table_rows(r: StudyResult):
    rows = []
    for case in r.study.cases:
        v = r.values[case.label]
        ch = r.charts.get(case.label)
        share = f"{100 * ch.stable.mean():.1f} %" if ch is not None else "(no chart)"
        rows.append([case.label] + [_kn(v[f"upper@{o:g}"]) for o in TABLE_OMEGAS]
                    + [_rs(v[f"low@{w / 1e3:g}kN"]) for w in TABLE_WOBS] + [share])
    return rows


def _plot_study(r: StudyResult, out: Path) -> list[tuple[str, str]]:
    """PNG(s) of a study; returns [(file name, caption)]."""
    from .plotting import plot_chart, plot_charts, plot_growth_rate, save_figure
    s = r.study
    charts = list(r.charts.values())
    images = []
    name = f"{s.key}.png"
    if len(charts) == 1:
        ax = plot_chart(charts[0], title=f"{s.figure}: {s.title}")
    else:
        # a mud-free reference the other curves approach: wide line underneath
        widths = (([4.0] + [1.8] * (len(charts) - 1)) if s.cases[0].label.startswith("ref (")
                  else None)
        ax = plot_charts(charts, title=f"{s.figure}: {s.title}", widths=widths)
    save_figure(ax, out / name)
    images.append((name, f"{s.figure}: {s.title} (solid: upper W0 boundary; dashed: low-speed "
                         "boundary; both refined by root finding on the growth rate)"))
    if len(charts) == 1:
        gname = f"{s.key}_growth_rate.png"
        save_figure(plot_growth_rate(charts[0]), out / gname)
        images.append((gname, f"{s.figure}: growth rate of the dominant root (1/s)"))
    return images


def _write_study_data(r: StudyResult, out: Path) -> tuple[list[str], str]:
    """Each case's TOML and the study's boundary curves; returns (toml names, csv name)."""
    pdir = out / "params"
    pdir.mkdir(parents=True, exist_ok=True)
    names = []
    for i, case in enumerate(r.study.cases):
        fname = f"params/{r.study.key}_case{i + 1}.toml"
        r.study.params(case).to_toml(out / fname)
        names.append(fname)
    ddir = out / "data"
    ddir.mkdir(parents=True, exist_ok=True)
    bname = f"data/{r.study.key}_boundaries.csv"
    with open(out / bname, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "kind", "omega", "wob"])
        for label, ch in r.charts.items():
            for kind, om, wb in ch.boundary_rows():
                w.writerow([label, kind, repr(om), repr(wb)])
    tname = f"data/{r.study.key}_table.csv"
    with open(out / tname, "w", newline="") as fh:
        w = csv.writer(fh)
        keys = [f"upper@{o:g}" for o in TABLE_OMEGAS] + [f"low@{x / 1e3:g}kN" for x in TABLE_WOBS]
        w.writerow(["case"] + [k.replace("upper@", "wob_boundary_N_at_omega_").replace(
            "low@", "omega_boundary_rad_s_at_") for k in keys])
        for case in r.study.cases:
            w.writerow([case.label] + [repr(r.values[case.label][k]) for k in keys])
    return names, bname


# --------------------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------------------
def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc="stability report", unit="case", file=sys.stderr)


def _changes_from_defaults(params: DrillStringParams) -> dict:
    return {k: v for k, v in params.to_dict().items() if v != FIELDS[k].default}


def _on_params(studies: tuple[Study, ...], changes: dict) -> tuple[Study, ...]:
    """The studies with ``changes`` (from the defaults) under each study's own base."""
    import dataclasses
    return tuple(dataclasses.replace(s, base={**changes, **s.base}) for s in studies)


def build_report(study: str = "paper", out: str | Path = "report_out", p: int = DEFAULT_P,
                 progress: bool = True, grid: int | None = None, write_chart_files: bool | None = None,
                 log=print, params: DrillStringParams | None = None) -> ReportResult:
    """Run the studies of ``study`` ("paper" or "default") and write the report into ``out``.

    ``grid`` overrides the number of points per axis of every chart (default: the
    studies' 40 x 40 or so).  With ``write_chart_files`` (default: for "default") the
    single chart's chart.csv, boundary.csv and chart.json are written too.  ``params``
    (default: the calibrated defaults) are the parameters every case starts from (a
    study's own settings, e.g. the paper's 1 + 1 modes, on top).
    """
    if study not in STUDIES:
        raise ValueError(f"study: unknown study {study!r}; choose one of {', '.join(STUDIES)}")
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    params = params if params is not None else DrillStringParams()
    changes = _changes_from_defaults(params)
    studies: tuple[Study, ...] = _on_params(STUDIES[study], changes)
    write_chart_files = (study == "default") if write_chart_files is None else write_chart_files
    bar = _progress(sum(len(s.cases) for s in studies), progress)
    results = []
    try:
        for s in studies:
            kw = {}
            if grid:
                kw["omega"] = np.linspace(s.omega[0], s.omega[-1], grid)
                kw["wob"] = (np.geomspace(s.wob[0], s.wob[-1], grid) if s.key == "fig12"
                             else np.linspace(s.wob[0], s.wob[-1], grid))
            results.append(run_study(s, p=p, progress=bar, **kw))
    finally:
        if bar is not None:
            bar.close()
    decay = decay_time_points(params, p=p)
    pconv = p_convergence(params)
    elapsed_compute = time.perf_counter() - t0

    doc = Doc()
    title = ("Stability of steady drilling with Herschel-Bulkley mud: the paper's studies"
             if study == "paper" else "Stability chart at the calibrated defaults" if not changes
             else "Stability chart at the given parameters")
    doc.h(1, title)
    given = " --params case.toml" if changes else ""
    doc.p(f"Generated {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} by "
          f"`python -m drillstring_stability report --study {study}{given}` (Python "
          f"{platform.python_version()}, numpy {np.__version__}). Semi-discretization with "
          f"p = {p} steps per delay; boundaries are refined by root finding on the growth rate "
          f"(real part of the dominant root), not by thresholds on the spectral radius.")

    # summary of claims
    doc.h(2, "Summary: the paper's claims and what the model gives", "summary")
    rows = []
    for r in results:
        for c in r.claims:
            rows.append([r.study.figure, c.paper, c.model, f"**{c.verdict}**"])
    doc.table(["figure", "paper", "model", "verdict"], rows)

    where = "the given parameters" if changes else "the defaults"
    _method_section(doc, pconv, p, where)
    _calibration_section(doc)
    _decay_section(doc, decay, where)

    images_all = []
    for r in results:
        s = r.study
        images = _plot_study(r, out)
        images_all += [out / n for n, _ in images]
        tomls, bcsv = _write_study_data(r, out)
        doc.h(2, f"{s.figure}: {s.title}", s.key)
        doc.p(f"**Paper:** {s.paper}")
        if s.notes:
            doc.p(f"**Setting:** {s.notes}")
        doc.p("**Parameters** (differences from the defaults; full TOML per case linked):")
        doc.ul([f"{c.label}: {format_changes(s.changes(c))} ([TOML]({t}))"
                + ("" if c.chart else " (table only)") for c, t in zip(s.cases, tomls)])
        doc.p(f"Chart grid: Omega {s.omega[0]:g}..{s.omega[-1]:g} rad/s x W0 "
              f"{s.wob[0] / 1e3:g}..{s.wob[-1] / 1e3:g} kN, "
              f"{len(s.omega)} x {len(s.wob)} points per chart; computed "
              f"in {r.elapsed:.1f} s. Boundary curves: [{bcsv}]({bcsv}).")
        for name, cap in images:
            doc.img(name, cap)
        doc.p("**Boundary numbers** (refined by root finding at these exact values; "
              "\"none\": no stable -> unstable change along that line of the study's grid):")
        doc.table(_table_header(), _table_rows(r))
        doc.p("**Claims:**")
        doc.table(["paper", "model", "verdict"], [[c.paper, c.model, f"**{c.verdict}**"]
                                                  for c in r.claims])
        if write_chart_files and len(r.charts) == 1:
            ch = next(iter(r.charts.values()))
            ch.to_csv(out)
            ch.to_json(out / "chart.json")
            doc.p("Chart data: [chart.csv](chart.csv), [boundary.csv](boundary.csv), "
                  "[chart.json](chart.json).")
            doc.code(ch.summary())

    if study == "paper":
        _contradictions_section(doc, results)
    doc.h(2, "Appendix: the defaults (TOML)", "defaults")
    doc.p("Every case above is these values plus the listed differences "
          "(`python -m drillstring_stability params --out my.toml` writes this file).")
    (out / "params").mkdir(exist_ok=True)
    DrillStringParams().to_toml(out / "params" / "defaults.toml")
    if changes:
        params.to_toml(out / "params" / "case.toml")
        doc.p(f"The parameters given ([params/case.toml](params/case.toml)) differ from the defaults in: "
              f"{format_changes(changes)}.")
    doc.code(DrillStringParams().to_toml())
    elapsed = time.perf_counter() - t0
    doc.p(f"Run time: {elapsed:.1f} s ({elapsed_compute:.1f} s computing).")

    md, ht = doc.write(out, title)
    if log:
        log(f"report: {ht.resolve()}")
        log(f"        {md.resolve()} ({len(images_all)} images in {out.resolve()}, "
            f"{elapsed:.1f} s)")
    return ReportResult(out, md, ht, results, elapsed)


def _method_section(doc: Doc, pconv, p, where: str = "the defaults"):
    doc.h(2, "Method", "method")
    doc.p("The model is linearised about steady drilling (delay frozen at tau0 = 2 pi/(n Omega), "
          "its first-order effect on the depth of cut kept), giving z' = A z + B y(t - tau0). "
          "Zeroth-order semi-discretization (step h = tau0/(p + 1/2)) gives a map whose "
          "multipliers approximate exp(lambda h); the exact multiplier 1 of the rigid-body "
          "shift is removed. A point is stable when every remaining multiplier lies inside the "
          "unit circle. The chart's growth rate is log|mu_max|/h, the real part of the dominant "
          "root. Near the upper boundary |rho - 1| is of order 1e-7, so boundaries are located "
          "where the growth rate changes sign: on every Omega column the lowest stable -> "
          "unstable change going up in W0 (upper boundary), on every W0 row the lowest "
          "unstable -> stable change going up in Omega (low-speed boundary), each refined by a "
          "bracketing root finder (Illinois regula falsi with bisection fall-back, relative "
          "tolerance 1e-6). Points without cutting (W0 <= sigma a l) are marked 'no cutting'.")
    doc.p(f"Convergence in p ({where}, W0 boundary at 20 rad/s): "
          + ", ".join(f"p = {q}: {w / 1e3:.4f} kN" for q, w in pconv)
          + f". The difference p = {p} -> 80 is "
          + f"{abs(dict(pconv).get(p, pconv[1][1]) - pconv[-1][1]):.2f} N (second-order convergence).")


def _calibration_section(doc: Doc):
    doc.h(2, "Calibration and assumed values", "calibration")
    doc.p("The paper leaves several values out (number of blades, friction constants, axial "
          "damping, borehole diameter, the mud of Fig. 3). From the parameter schema's provenance "
          "strings (`drillstring.params.FIELDS[path].provenance`):")
    doc.table(["parameter", "default", "unit", "provenance"], calibration_rows())
    doc.p("How: with n = 4 blades, c1 = 1000 s/rad, c2 = 0.06 s/rad, n_f = 0.5 and tau_y = 5 Pa "
          "(assumed), the consistency index k_f was found by root finding on the growth rate so "
          "that the W0 boundary at Omega = 20 rad/s lies between the paper's points B (44.5 kN, "
          "stable) and A (44.7 kN, unstable) with 4 axial + 1 torsional modes; only n_f of about 0.5 or below makes the upper boundary fall with "
          "Omega as in the paper's figures. The low-speed (vertical) boundary is an axial "
          "instability; the axial damping ratio (Rayleigh-fitted at the first two axial modes) "
          "was set to 0.08 to put it near the paper's 15-16 rad/s with 4 axial modes.")
    doc.p(f"The mud-free 'ref' model of Figs. 6-8 and the ref rows of Fig. 13 use "
          f"`damping.torsional_ratio = {REF_TORSIONAL_RATIO}` instead of the calibrated 0.0015: "
          "with 0.0015 and no mud the friction slope outweighs the structural damping and no "
          "point is stable. All other values stay calibrated; this puts the mud-free W0 "
          "boundary at 20 rad/s at about 44.6 kN (1 + 1 modes).")


def _decay_section(doc: Doc, decay, where: str = "the defaults"):
    doc.h(2, "Near-boundary decay times (Figs. 4-5)", "decay")
    doc.p(f"Dominant root at {where}: real part (growth "
          "rate), decay time -1/growth and frequency. Near the upper boundary the dominant root "
          "is the first torsional mode (about 2.55 rad/s, 0.41 Hz) and is barely damped: at the "
          "paper's points B and A a disturbance decays or grows with a time constant of hours, "
          "so a time simulation of tens of seconds shows an almost constant amplitude, unlike "
          "the clear decay/growth of Figs. 4-5.")
    rows = []
    for d in decay:
        dt = d["decay_time"]
        rows.append([f"{d['omega']:g}", f"{d['wob'] / 1e3:g}", d["status"],
                     f"{d['growth_rate']:.3e}", f"{d['spectral_radius']:.9f}",
                     (f"{dt:.4g} s ({dt / 3600:.2f} h)" if dt > 0 else f"grows, e-folding {-dt:.4g} s")
                     if math.isfinite(dt) else "n/a",
                     f"{d['frequency']:.3f}", "yes" if d["stable"] else "no"])
    doc.table(["Omega (rad/s)", "W0 (kN)", "status", "growth rate (1/s)", "spectral radius",
               "decay time", "frequency (rad/s)", "stable"], rows)


def _contradictions_section(doc: Doc, results: list[StudyResult]):
    doc.h(2, "Where the model and the paper differ", "contradictions")
    items = [f"{r.study.figure}: {c.paper} -> model: {c.model} (**{c.verdict}**)"
             for r in results for c in r.claims if not c.verdict.startswith("agrees")]
    weak = [f"{r.study.figure}: {c.paper} -> model: {c.model}"
            for r in results for c in r.claims if c.verdict == "agrees (weakly)"]
    by = {r.study.key: r for r in results}
    extra = []
    if "fig8" in by and "fig11" in by:
        r8, r11 = by["fig8"], by["fig11"]
        extra.append(
            "The paper contradicts itself on the low-speed (vertical) boundary: Fig. 8's text keeps "
            "it at 16 rad/s with or without mud, the conclusions say higher k_f and n_f move it "
            f"left. The model: with and without mud (ref setting) {r8.low('ref, mud'):.2f} vs "
            f"{r8.low('ref, no mud'):.2f} rad/s at 30 kN, and k_f 2 -> 5 moves it only "
            f"{r11.low('k_f = 5') - r11.low('k_f = 2'):+.3f} rad/s: the vertical boundary is an "
            "axial instability that the (torsional) mud damping hardly touches, so Fig. 8's "
            "statement holds and the conclusion's 'moves left' is true only by a few hundredths "
            "of a rad/s.")
    doc.ul(items + [f"(weak agreement) {w}" for w in weak] + extra)


# --------------------------------------------------------------------------------------
# the severity study: nonlinear runs beside the linear chart
# --------------------------------------------------------------------------------------
SEVERITY_GRID = 12
SEVERITY_OMEGA = (5.0, 60.0)
SEVERITY_WOB = (10e3, 80e3)


def _median_mse(mse: np.ndarray) -> str:
    """Median MSE (MPa) of the finite values; runs whose bit did not advance (ROP <= 0,
    MSE infinite) counted beside it."""
    fin = mse[np.isfinite(mse)]
    n_inf = int(np.sum(np.isinf(mse)))
    text = f"{np.median(fin) / 1e6:.0f}" if fin.size else "n/a"
    return text + (f" ({n_inf} with ROP <= 0)" if n_inf else "")


def build_severity_report(out: str | Path = "severity_report", grid: int | None = None,
                          t_end: float = 60.0, disturbance: str = "rest", executor=None,
                          params: DrillStringParams | None = None, progress: bool = True,
                          log=print) -> ReportResult:
    """Severity map at ``params`` (default: the defaults) as report.md/report.html in ``out``.

    ``grid`` points per axis (default :data:`SEVERITY_GRID`) over Omega 5-60 rad/s and W0
    10-80 kN; runs of ``t_end`` seconds from ``disturbance`` on ``executor`` (serial,
    processes or Dask).  Also writes severity.csv/json/png and results.jsonl (a rerun
    resumes from it).
    """
    from .outputs import write_severity
    from .severity import RunSettings, severity_map

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = grid or SEVERITY_GRID
    params = params or DrillStringParams()
    settings = RunSettings(t_end=t_end, disturbance=disturbance)
    smap = severity_map(params, np.linspace(*SEVERITY_OMEGA, n), np.linspace(*SEVERITY_WOB, n), settings,
                        executor=executor, out=out, progress=progress)
    write_severity(smap, out, plot=True)
    c = smap.counts()
    title = "Stick-slip severity: nonlinear runs beside the linear stability chart"
    doc = Doc()
    doc.h(1, title)
    doc.p(f"Generated {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} by "
          f"`python -m drillstring_stability report --study severity` (Python "
          f"{platform.python_version()}, numpy {np.__version__}); {smap.meta['backend']}, "
          f"{smap.meta['executed']} runs made, {smap.meta['resumed']} taken from results.jsonl.")
    doc.h(2, "Setting", "setting")
    doc.p(f"Parameters: {format_changes({k: v for k, v in params.to_dict().items() if v != FIELDS[k].default})}. "
          f"Grid: Omega {smap.omega[0]:g}..{smap.omega[-1]:g} rad/s x W0 {smap.wob[0] / 1e3:g}.."
          f"{smap.wob[-1] / 1e3:g} kN, {len(smap.omega)} x {len(smap.wob)} points. Each point is one "
          f"nonlinear run of {t_end:g} s (`drillstring.simulator.simulate`, "
          f"`simulation.bit_speed_perturbation` = {'-1: the bit at rest at t = 0' if disturbance == 'rest' else '+0.01: 1 % of Omega'}); "
          f"the first {settings.t_start:g} s are discarded. Severity = (max - min)/(2 mean) of the "
          "bit speed; stick-slip = the bit comes to rest in the kept window (stuck at least once, or "
          "its speed below 5 % of its mean); MSE in Teale's "
          "form at the bit (mean WOB/A + mean bit speed x mean TOB/(A x mean ROP), A = pi a^2). "
          "The linear W0 and low-speed boundaries come from the semi-discretization chart on the "
          "same grid; bistable points are linearly stable, yet end in stick-slip from rest.")
    doc.img("severity.png", "severity map with the linear boundaries; hatched: bistable")
    doc.p("Data: [severity.csv](severity.csv), [severity.json](severity.json).")
    doc.h(2, "Counts", "counts")
    doc.table(["points", "runs ok", "failed", "invalid (no cutting)", "linearly stable", "stick-slip",
               "bistable"], [[c["points"], c["ok"], c["failed"], c["invalid"], c["linearly stable"],
                              c["stick-slip"], c["bistable"]]])
    doc.h(2, "Per rotary speed", "columns")
    rows = []
    ok = smap.status == "ok"
    for j, om in enumerate(smap.omega):
        col = ok[:, j]
        sev = smap.severity[:, j][col]
        bi = smap.wob[smap.bistable[:, j]]
        st = smap.wob[smap.linear_stable[:, j]]
        rows.append([f"{om:.3g}", _kn(smap.chart.upper_boundary[j]),
                     f"{st.min() / 1e3:.1f}..{st.max() / 1e3:.1f}" if st.size else "none",
                     f"{bi.min() / 1e3:.1f}..{bi.max() / 1e3:.1f} ({bi.size})" if bi.size else "none",
                     f"{np.min(sev):.3f}..{np.max(sev):.3f}" if sev.size else "n/a",
                     f"{np.nanmax(smap.values['peak_bit_speed'][:, j][col]):.1f}" if sev.size else "n/a",
                     f"{np.nanmax(smap.values['peak_surface_torque'][:, j][col]) / 1e3:.2f}" if sev.size else "n/a",
                     _median_mse(smap.values["mse"][:, j][col])])
    doc.table(["Omega (rad/s)", "linear W0 boundary (kN)", "linearly stable W0 (kN)",
               "bistable W0 (kN) (points)", "severity range", "peak bit speed (rad/s)",
               "peak surface torque (kN.m)", "median MSE (MPa)"], rows)
    bad = [(smap.omega[j], smap.wob[i], smap.reason[i, j]) for i, j in zip(*np.nonzero(~ok))]
    if bad:
        doc.h(2, "Points without a run result", "failed")
        doc.ul([f"Omega {o:g} rad/s, W0 {w / 1e3:g} kN: {r}" for o, w, r in bad[:40]]
               + ([f"... {len(bad) - 40} more in severity.csv"] if len(bad) > 40 else []))
    doc.code(smap.summary())
    elapsed = time.perf_counter() - t0
    doc.p(f"Run time: {elapsed:.1f} s.")
    md, ht = doc.write(out, title)
    if log:
        log(smap.summary())
        log(f"report: {ht.resolve()} ({elapsed:.1f} s)")
    return ReportResult(out, md, ht, [], elapsed)
