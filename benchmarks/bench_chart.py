"""Benchmark of the stability chart: fast path vs. reference vs. dense baseline.

Runs in one process:

1. convergence in p of the W0 boundary at omega = 20 rad/s and of the low-speed boundary
   at wob = 20 kN (p = 5, 10, 20, 40, 80; Richardson extrapolation from p = 40, 80);
2. the fast chart (:func:`drillstring_stability.fast.analyze_points_fast`) on the
   N x N grid omega in [5, 60] rad/s, wob in [10, 80] kN at the defaults (4 axial +
   1 torsional modes, p = 20), best of a few runs;
3. the reference :func:`drillstring_stability.analysis.analyze_points` (eigenvalues of
   the compressed, deflated map) on the same grid;
4. the dense baseline -- per point the linear model, the full semi-discretization matrix
   (``semidiscretization_matrix``, 132 x 132 at p = 20) and ``np.linalg.eigvals`` -- on a
   random subset of points, scaled to the grid;
5. the ratios, the largest spectral-radius difference fast vs. dense on the subset and the
   two boundaries from the fast path and from the dense baseline.

BLAS threads: unless set by the caller, ``OPENBLAS_NUM_THREADS`` (and the OpenMP/MKL
equivalents) are set to 1 before numpy is imported, because that is the fastest setting
for the dense baseline (multi-threaded OpenBLAS makes a 132 x 132 ``eigvals`` ~3 x slower
on 2 cores, and the numpy/scipy OpenBLAS pools then fight, up to 50 x) -- the ratio is
measured against the *best* dense baseline.  The fast chart is additionally timed in a
subprocess with the default BLAS threading (``--no-default-threads`` skips that).

No timing is asserted; the exit status is 1 only if a boundary from the fast path differs
from the dense one by more than 0.5 % or the radii differ by more than 1e-9 relative.

Usage: ``python benchmarks/bench_chart.py [--n 100] [--subset 200] [--p 20]``
"""
from __future__ import annotations

import os

_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_SET_BY_US = [v for v in _BLAS_VARS if v not in os.environ]
for _v in _SET_BY_US:
    os.environ[_v] = "1"

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from drillstring import DrillStringParams  # noqa: E402
from drillstring.linear import linear_models  # noqa: E402
from drillstring_stability.analysis import analyze_points  # noqa: E402
from drillstring_stability.fast import analyze_points_fast, growth_rate_at  # noqa: E402
from drillstring_stability.semidiscretization import semidiscretization_matrix  # noqa: E402

OMEGA_RANGE = (5.0, 60.0)
WOB_RANGE = (10e3, 80e3)
W0_OMEGA = 20.0          # rad/s: the upper W0 boundary is traced along wob here
LOW_SPEED_WOB = 20e3     # N: the low-speed (axial) boundary is traced along omega here
W0_BRACKET = (30e3, 60e3)
LOW_BRACKET = (5.0, 40.0)


# ---------------------------------------------------------------------------
# dense baseline
# ---------------------------------------------------------------------------
def dense_point(params, omega, wob, p):
    """Linear model + full semi-discretization matrix + all eigenvalues at one point.

    Returns (spectral radius, growth rate) without the trivial multiplier 1 (the
    eigenvalue nearest to 1 is removed: the rigid-body shift makes it exact).
    """
    lin = linear_models(params, [omega], [wob])
    if lin.status[0] != "ok":
        return np.nan, np.nan
    G = semidiscretization_matrix(lin.A[0], lin.B[0], lin.tau[0], p)
    mu = np.linalg.eigvals(G)
    mu = np.delete(mu, np.argmin(np.abs(mu - 1.0)))
    rho = np.abs(mu).max()
    return rho, np.log(rho) / (lin.tau[0] / (p + 0.5))


def dense_subset(params, omega, wob, p):
    rho = np.empty(len(omega))
    t0 = time.perf_counter()
    for i, (o, w) in enumerate(zip(omega, wob)):
        rho[i] = dense_point(params, o, w, p)[0]
    return rho, time.perf_counter() - t0


# ---------------------------------------------------------------------------
# boundaries
# ---------------------------------------------------------------------------
def w0_boundary(growth, p):
    """wob (N) where the growth rate at omega = W0_OMEGA changes sign (stable below)."""
    return brentq(lambda w: growth(W0_OMEGA, w, p), *W0_BRACKET, xtol=1e-7, rtol=1e-14)


def low_speed_boundary(growth, p, wob=LOW_SPEED_WOB):
    """omega (rad/s) where the growth rate at ``wob`` changes sign (unstable below)."""
    return brentq(lambda o: growth(o, wob, p), *LOW_BRACKET, xtol=1e-12, rtol=1e-14)


def grid_crossing(x, g):
    """First sign change of g along x, by linear interpolation (NaN if none)."""
    s = np.flatnonzero(np.isfinite(g[:-1]) & np.isfinite(g[1:]) & (np.sign(g[:-1]) != np.sign(g[1:])))
    if not len(s):
        return np.nan
    i = s[0]
    return x[i] - g[i] * (x[i + 1] - x[i]) / (g[i + 1] - g[i])


def convergence_table(params, ps):
    fast = lambda o, w, p: growth_rate_at(params, o, w, p)  # noqa: E731
    ref = lambda o, w, p: analyze_points(params, [o], [w], p).growth_rate[0]  # noqa: E731
    w0 = np.array([w0_boundary(fast, p) for p in ps])
    lo = np.array([low_speed_boundary(fast, p) for p in ps])
    w0_r = np.array([w0_boundary(ref, p) for p in ps])
    lo_r = np.array([low_speed_boundary(ref, p) for p in ps])
    # second order in h = tau / (p + 1/2): extrapolate from the two finest p
    h = 1.0 / (np.asarray(ps, float) + 0.5)
    r = (h[-2] / h[-1]) ** 2
    w0_inf = w0[-1] + (w0[-1] - w0[-2]) / (r - 1)
    lo_inf = lo[-1] + (lo[-1] - lo[-2]) / (r - 1)
    print("\n1. Convergence in p (fast path; boundary = root of the growth rate log(rho)/h;"
          " 'ref' = |fast / reference - 1| for the reference analyze_points)")
    print(f"   {'p':>4} {'W0 @ 20 rad/s (N)':>18} {'rel. err':>9} {'order':>6} {'ref':>8}"
          f" {'low-speed @ 20 kN':>18} {'rel. err':>9} {'order':>6} {'ref':>8}")
    dw, dl = np.abs(np.diff(w0)), np.abs(np.diff(lo))
    for i, p in enumerate(ps):
        ow = ol = ""
        if 1 <= i < len(ps) - 1:
            ow = f"{np.log(dw[i - 1] / dw[i]) / np.log(h[i - 1] / h[i]):6.2f}"
            ol = f"{np.log(dl[i - 1] / dl[i]) / np.log(h[i - 1] / h[i]):6.2f}"
        print(f"   {p:>4} {w0[i]:18.3f} {abs(w0[i] / w0_inf - 1):9.1e} {ow:>6}"
              f" {abs(w0[i] / w0_r[i] - 1):8.0e} {lo[i]:18.6f} {abs(lo[i] / lo_inf - 1):9.1e}"
              f" {ol:>6} {abs(lo[i] / lo_r[i] - 1):8.0e}")
    print(f"   {'inf':>4} {w0_inf:18.3f} {'':>9} {'':>6} {'':>8} {lo_inf:18.6f}"
          f"   (Richardson extrapolation from p = {ps[-2]}, {ps[-1]})")
    first = lambda err: next((p for p, e in zip(ps, err) if e < 1e-3), None)  # noqa: E731
    pw, pl = first(np.abs(w0 / w0_inf - 1)), first(np.abs(lo / lo_inf - 1))
    print(f"   0.1 % reached from p = {pw} (W0 boundary) and p = {pl} (low-speed boundary);"
          f" the chart uses p = {max(pw, pl)}")
    return max(pw, pl)


# ---------------------------------------------------------------------------
def default_threads_run(n, p):
    """Time the fast chart in a subprocess with the caller's default BLAS threading."""
    env = dict(os.environ)
    for v in _SET_BY_US:
        env.pop(v, None)
    code = (
        "import time, numpy as np\n"
        "from drillstring import DrillStringParams\n"
        "from drillstring_stability.fast import analyze_points_fast\n"
        f"o, w = np.meshgrid(np.linspace({OMEGA_RANGE[0]}, {OMEGA_RANGE[1]}, {n}),"
        f" np.linspace({WOB_RANGE[0]}, {WOB_RANGE[1]}, {n}), indexing='ij')\n"
        "P = DrillStringParams(); analyze_points_fast(P, o.ravel()[:10], w.ravel()[:10])\n"
        "t = []\n"
        "for _ in range(3):\n"
        "    t0 = time.perf_counter()\n"
        f"    analyze_points_fast(P, o.ravel(), w.ravel(), {p})\n"
        "    t.append(time.perf_counter() - t0)\n"
        "print(min(t), max(t))\n")
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if run.returncode:
        return None
    return [float(x) for x in run.stdout.split()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="grid points per axis (default 100)")
    ap.add_argument("--subset", type=int, default=200, help="dense-baseline points (default 200)")
    ap.add_argument("--p", type=int, default=None, help="chart p (default: from the convergence study)")
    ap.add_argument("--repeat", type=int, default=3, help="fast-chart runs, best is reported")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-default-threads", action="store_true",
                    help="skip the subprocess timing with default BLAS threading")
    args = ap.parse_args(argv)
    params = DrillStringParams()
    import numba
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, "
          f"{os.cpu_count()} CPUs, numba threads {numba.get_num_threads()}; BLAS threads "
          + ", ".join(f"{v}={os.environ[v]}" for v in _BLAS_VARS)
          + (" (set by this benchmark)" if _SET_BY_US else ""))
    t0 = time.perf_counter()
    analyze_points_fast(params, [20.0, 30.0], [40e3, 50e3])
    print(f"JIT load/compile of the fast kernels: {time.perf_counter() - t0:.2f} s (cached on disk)")

    p_conv = convergence_table(params, [5, 10, 20, 40, 80])
    p = args.p or p_conv

    n = args.n
    om = np.linspace(*OMEGA_RANGE, n)
    wb = np.linspace(*WOB_RANGE, n)
    O, W = np.meshgrid(om, wb, indexing="ij")
    o, w = O.ravel(), W.ravel()
    K = o.size

    times = []
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        fast, info = analyze_points_fast(params, o, w, p, return_info=True)
        times.append(time.perf_counter() - t0)
    t_fast = min(times)
    t0 = time.perf_counter()
    linear_models(params, o, w)
    t_lin = time.perf_counter() - t0
    its = info["iterations"]
    print(f"\n2. Fast chart {n} x {n}, p = {p}: {t_fast:.3f} s (best of {len(times)}; runs "
          + ", ".join(f"{t:.2f}" for t in times) + f"); of which linear_models ~{t_lin:.3f} s,"
          f" eigen-decompositions + Aberth ~{max(t_fast - t_lin, 0):.3f} s")
    print(f"   Aberth sweeps per point: median {np.median(its[its >= 0] % 1000):.0f}, "
          f"cold starts {(its >= 1000).sum()}, reference fallbacks {info['fallback'].sum()}; "
          f"unstable points {(~fast.stable).sum()} of {K}")

    t0 = time.perf_counter()
    ref = analyze_points(params, o, w, p)
    t_ref = time.perf_counter() - t0
    ok = ref.status == "ok"
    d_ref = np.max(np.abs(fast.spectral_radius[ok] / ref.spectral_radius[ok] - 1))
    print(f"\n3. Reference analyze_points (compressed deflated map, eigvals): {t_ref:.3f} s;"
          f" max |rho_fast / rho_ref - 1| = {d_ref:.1e}, same classification: "
          f"{bool(np.all(fast.stable == ref.stable))}")

    rng = np.random.default_rng(args.seed)
    sub = rng.choice(K, size=min(args.subset, K), replace=False)
    dense_point(params, o[sub[0]], w[sub[0]], p)                      # warm-up
    rho_d, t_sub = dense_subset(params, o[sub], w[sub], p)
    t_dense = t_sub * K / len(sub)
    lin1 = linear_models(params, [20.0], [40e3])
    dim = semidiscretization_matrix(lin1.A[0], lin1.B[0], lin1.tau[0], p).shape[0]
    okd = np.isfinite(rho_d)
    d_dense = np.max(np.abs(fast.spectral_radius[sub][okd] / rho_d[okd] - 1))
    print(f"\n4. Dense baseline ({dim} x {dim} map + eigvals per point): {len(sub)} points in "
          f"{t_sub:.2f} s = {1e3 * t_sub / len(sub):.2f} ms/point -> {t_dense:.1f} s for {K} points")
    print(f"   max |rho_fast / rho_dense - 1| on the subset = {d_dense:.1e}")

    print(f"\n5. Ratios: dense / fast = {t_dense / t_fast:.1f} x,  reference / fast = "
          f"{t_ref / t_fast:.1f} x,  dense / reference = {t_dense / t_ref:.1f} x")

    fast_g = lambda om_, wb_, p_: growth_rate_at(params, om_, wb_, p_)  # noqa: E731
    dense_g = lambda om_, wb_, p_: dense_point(params, om_, wb_, p_)[1]  # noqa: E731
    t0 = time.perf_counter()
    w0_f, lo_f = w0_boundary(fast_g, p), low_speed_boundary(fast_g, p)
    t_bf = time.perf_counter() - t0
    t0 = time.perf_counter()
    w0_d, lo_d = w0_boundary(dense_g, p), low_speed_boundary(dense_g, p)
    t_bd = time.perf_counter() - t0
    # the same boundaries read off the fast chart grid (linear interpolation)
    j = int(np.argmin(np.abs(om - W0_OMEGA)))
    k = int(np.argmin(np.abs(wb - LOW_SPEED_WOB)))
    g2 = fast.growth_rate.reshape(n, n)
    w0_grid = grid_crossing(wb, g2[j, :])
    lo_grid = grid_crossing(om, g2[:, k])
    lo_f_k = low_speed_boundary(fast_g, p, wob=wb[k])
    rel_w0, rel_lo = abs(w0_f / w0_d - 1), abs(lo_f / lo_d - 1)
    print(f"\n6. Boundaries at p = {p} (brentq on the growth rate; fast {t_bf:.2f} s, dense {t_bd:.2f} s)")
    print(f"   W0 boundary at omega = {W0_OMEGA:g} rad/s: fast {w0_f:.3f} N, dense {w0_d:.3f} N, "
          f"rel. diff {rel_w0:.1e}")
    print(f"   low-speed boundary at wob = {LOW_SPEED_WOB:g} N: fast {lo_f:.6f} rad/s, dense "
          f"{lo_d:.6f} rad/s, rel. diff {rel_lo:.1e}")
    print(f"   from the {n} x {n} chart grid (interpolated): W0 at omega = {om[j]:.4g}: {w0_grid:.1f} N"
          f" ({abs(w0_grid / w0_f - 1):.1e} from traced); low-speed at wob = {wb[k]:.0f} N: "
          f"{lo_grid:.4f} rad/s ({abs(lo_grid / lo_f_k - 1):.1e} from traced)")

    if not args.no_default_threads and _SET_BY_US:
        res = default_threads_run(n, p)
        if res:
            print(f"\n7. Fast chart with the default BLAS threading (subprocess): best {res[0]:.3f} s,"
                  f" worst {res[1]:.3f} s of 3")

    good = rel_w0 < 5e-3 and rel_lo < 5e-3 and d_dense < 1e-9 and d_ref < 1e-9
    print(f"\nAccuracy checks (boundaries within 0.5 %, radii within 1e-9): "
          f"{'OK' if good else 'FAILED'}")
    return 0 if good else 1


if __name__ == "__main__":
    sys.exit(main())
