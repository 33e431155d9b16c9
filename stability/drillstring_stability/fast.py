r"""Fast stability charts: the rank-one characteristic function and Aberth continuation.

:func:`analyze_points_fast` returns the same :class:`~.analysis.GridStability` as
:func:`~.analysis.analyze_points` (the spectral radius of the zeroth-order
semi-discretization map without the trivial multiplier 1, its growth rate and frequency)
but never forms or decomposes the ``(n + p) x (n + p)`` map.

Characteristic function
-----------------------
In the drill-string linearisation every delayed term goes through the depth of cut, so
``B = b c^T`` (rank one) and the delayed input is the scalar ``q = c^T y``.  With
``h = tau / (p + 1/2)``, ``P = e^{A h}`` and ``r = (\int_0^h e^{A s} ds) b`` the
zeroth-order map (``semidiscretization`` module) on ``(z_i, q_{i-1}, ..., q_{i-p})`` is

.. math::

    z_{i+1} = P z_i + r\, q_{i-p}, \qquad q_i = \tilde c^T z_i, \quad
    \tilde c = [c; 0] .

An eigenvector ``z_i = mu^i z``, ``q_i = mu^i q`` exists iff ``(mu I - P) z = r mu^{-p} q``
and ``q = \tilde c^T z``, i.e. the ``n + p`` multipliers are the roots of

.. math::

    \chi(\mu) = \det(\mu I - P)\,\big(\mu^p - F(\mu)\big), \qquad
    F(\mu) = \tilde c^T (\mu I - P)^{-1} r
           = \sum_{k=1}^{n} \frac{\alpha_k}{\mu - \pi_k},

with the eigen-decomposition ``A = V diag(lambda) V^{-1}``: ``pi_k = e^{lambda_k h}`` and
``alpha_k = (\tilde c^T v_k)(w_k^T b) (e^{lambda_k h} - 1) / lambda_k`` (``w_k^T`` the rows
of ``V^{-1}``).  ``chi`` is monic of degree ``n + p``; its logarithmic derivative costs
``O(n)``:

.. math::

    \frac{\chi'}{\chi}(\mu) = \sum_k \frac{1}{\mu - \pi_k}
      + \frac{p \mu^{p-1} + \sum_k \alpha_k / (\mu - \pi_k)^2}{\mu^p - F(\mu)} .

The rigid-body shift (``A[:, j] + B[:, j] = 0``) makes ``mu = 1`` an exact root; it is
removed by working with ``chi(mu) / (mu - 1)`` (subtract ``1/(mu - 1)`` above), which has
the same roots as the deflated map of :func:`~.semidiscretization.compressed_map`.

Root finding
------------
*All* ``d = n + p - 1`` roots are computed with the Ehrlich-Aberth simultaneous iteration
(cubically convergent; converged approximations are distinct roots, so the largest modulus
among them *is* the spectral radius -- no risk of following a sub-dominant branch when two
branches, e.g. the axial low-speed and the torsional W0 instability, exchange dominance).
The points are visited along a boustrophedon path through the (omega, wob) set and every
point starts from the roots of its predecessor, so 3-4 iterations suffice; the path is cut
into segments that run on all cores (numba ``prange``).  A point whose warm start does
not converge is restarted cold; a point that still fails, or whose eigen-decomposition of
``A`` fails the moment checks (``sum_k rho_k = c^T b``, ``sum_k rho_k lambda_k = c^T A b``,
``chi(1) = 0``), or whose ``B`` is not of rank one, is handed to the reference
:func:`~.semidiscretization.dominant_root_batch` (full eigenvalues of the compressed map).

Cost at the defaults (100 x 100 grid, p = 20, 2 cores): ``linear_models`` ~0.4 s, the
batched 12 x 12 eigen-decompositions ~0.2 s, the Aberth sweep ~0.05-0.1 s (see
``benchmarks/bench_chart.py``).
"""
from __future__ import annotations

import numbers
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Optional

import numpy as np

from drillstring import DrillStringParams
from drillstring._jit import JIT_ENABLED, njit

from .analysis import DEFAULT_P, GridStability, grid_stability
from .semidiscretization import _check_shift, dominant_root_batch

if JIT_ENABLED:  # pragma: no cover - depends on the environment
    from numba import prange
else:  # pragma: no cover
    prange = range

__all__ = ["analyze_points_fast", "growth_rate_at", "dominant_root_rank_one",
           "rational_characteristic", "path_order", "RANK_ONE_RTOL", "MOMENT_RTOL"]

#: ``max|B - b c^T| <= RANK_ONE_RTOL * max|B|`` for the rank-one path.
RANK_ONE_RTOL = 1e-12
#: Relative tolerance of the eigen-decomposition checks (else: reference fallback).
MOMENT_RTOL = 1e-9
#: Aberth stops a root when its correction is below ``ABERTH_TOL * max_i |z_i|``.
ABERTH_TOL = 1e-12
_MAXIT_WARM = 30
_MAXIT_COLD = 400
#: Points per path segment (segments run in parallel, each starts cold).
_SEGMENT = 400
#: Points per batched eigen-decomposition call (chunks run on up to 4 threads:
#: numpy's LAPACK loop releases the GIL).
_EIG_CHUNK = 1024


def _eig_threads() -> int:
    return max(1, min(4, os.cpu_count() or 1))


# ---------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------
@njit(error_model="numpy")
def _inv(x):
    a = x.real
    b = x.imag
    s = 1.0 / (a * a + b * b)
    return complex(a * s, -b * s)


@njit(error_model="numpy")
def _cpow(z, p):
    r = complex(1.0, 0.0)
    base = z
    e = p
    while e > 0:
        if e & 1:
            r = r * base
        base = base * base
        e >>= 1
    return r


@njit(error_model="numpy")
def _aberth(z, pi, alpha, p, deflate, tol, maxit, conv):
    """Ehrlich-Aberth iteration (Gauss-Seidel) on chi(mu) [/(mu - 1)]; in place.

    Returns the number of sweeps, or -1 (no convergence / non-finite correction).
    """
    d = z.shape[0]
    n = pi.shape[0]
    scale = 0.0
    for i in range(d):
        conv[i] = False
        a = abs(z[i])
        if a > scale:
            scale = a
    for it in range(maxit):
        nconv = 0
        eps = tol * max(scale, 1e-300)
        scale = 0.0
        for i in range(d):
            zi = z[i]
            if conv[i]:
                nconv += 1
            else:
                s1 = 0j
                f = 0j
                fd = 0j
                for k in range(n):
                    t = _inv(zi - pi[k])
                    s1 += t
                    at = alpha[k] * t
                    f += at
                    fd += at * t
                zp = _cpow(zi, p)
                g = zp - f
                if g == 0:
                    w = 0j
                else:
                    gd = p * zp * _inv(zi) + fd
                    lg = s1 + gd * _inv(g)
                    if deflate:
                        lg -= _inv(zi - 1.0)
                    rep = 0j
                    for j in range(d):
                        if j != i:
                            rep += _inv(zi - z[j])
                    w = _inv(lg - rep)
                if not (np.isfinite(w.real) and np.isfinite(w.imag)):
                    return -1
                zi = zi - w
                z[i] = zi
                if abs(w) <= eps:
                    conv[i] = True
                    nconv += 1
            a = abs(zi)
            if a > scale:
                scale = a
        if nconv == d:
            return it + 1
    return -1


@njit(error_model="numpy")
def _cold_start(z, pi, p, d):
    """Initial approximations: near the poles pi_k and on a circle for the delay roots."""
    n = pi.shape[0]
    nn = min(n, d)
    for k in range(nn):
        z[k] = pi[k] * 0.999 + 1e-4j * (k + 1)
    m = d - nn
    for j in range(m):
        ang = 2.0 * np.pi * (j + 0.5) / m + 0.4
        z[nn + j] = 0.9 * complex(np.cos(ang), np.sin(ang))


@njit(error_model="numpy")
def _segment(pi, alpha, p, deflate, order, start, stop, tol, maxit_warm, maxit_cold,
             mu_out, it_out):
    """Dominant root at the points ``order[start:stop]``, each warm-started from the last.

    ``it_out``: sweeps used (>= 1000: after a cold restart), or -1 (failed).
    """
    n = pi.shape[1]
    d = n + p - (1 if deflate else 0)
    z = np.empty(d, np.complex128)
    zsave = np.empty(d, np.complex128)
    conv = np.empty(d, np.bool_)
    have = False
    for q in range(start, stop):
        idx = order[q]
        its = -1
        if have:
            for i in range(d):
                zsave[i] = z[i]
            its = _aberth(z, pi[idx], alpha[idx], p, deflate, tol, maxit_warm, conv)
            if its < 0:
                for i in range(d):
                    z[i] = zsave[i]
        if its < 0:
            _cold_start(z, pi[idx], p, d)
            its = _aberth(z, pi[idx], alpha[idx], p, deflate, tol, maxit_cold, conv)
            if its >= 0:
                its += 1000
        if its >= 0:
            # sum of the roots = trace(P) (- 1 if deflated): a cheap completeness check
            tr = 0j
            for k in range(n):
                tr += pi[idx, k]
            if deflate:
                tr -= 1.0
            sz = 0j
            az = 0.0
            for i in range(d):
                sz += z[i]
                az += abs(z[i])
            if abs(sz - tr) > 1e-9 * (az + abs(tr)):
                its = -1
        if its < 0:
            have = False
            it_out[idx] = -1
            mu_out[idx] = complex(np.nan, np.nan)
            continue
        have = True
        it_out[idx] = its
        best = 0
        ba = -1.0
        for i in range(d):
            a = abs(z[i])
            if a > ba:
                ba = a
                best = i
        m = z[best]
        mu_out[idx] = complex(m.real, abs(m.imag))


@njit(error_model="numpy", parallel=True)
def _sweep_parallel(pi, alpha, p, deflate, order, seg_starts, tol, maxit_warm, maxit_cold,
                    mu_out, it_out):
    """:func:`_segment` on every segment ``seg_starts[s]:seg_starts[s+1]``, in parallel."""
    for s in prange(seg_starts.shape[0] - 1):
        _segment(pi, alpha, p, deflate, order, seg_starts[s], seg_starts[s + 1], tol,
                 maxit_warm, maxit_cold, mu_out, it_out)


def _sweep(pi, alpha, p, deflate, order, seg_starts, tol, maxit_warm, maxit_cold,
           mu_out, it_out):
    if seg_starts.shape[0] > 2:
        _sweep_parallel(pi, alpha, p, deflate, order, seg_starts, tol, maxit_warm,
                        maxit_cold, mu_out, it_out)
    else:  # one segment: no thread start-up (matters for scalar calls of root finders)
        _segment(pi, alpha, p, deflate, order, seg_starts[0], seg_starts[-1], tol,
                 maxit_warm, maxit_cold, mu_out, it_out)


# ---------------------------------------------------------------------------
# numpy parts
# ---------------------------------------------------------------------------
def _cexpm1(x: np.ndarray) -> np.ndarray:
    """``exp(x) - 1`` for complex ``x`` without cancellation for small ``|x|``."""
    a, b = x.real, x.imag
    re = np.expm1(a) * np.cos(b) - 2.0 * np.sin(0.5 * b) ** 2
    im = np.exp(a) * np.sin(b)
    return re + 1j * im


def _phi1(x: np.ndarray) -> np.ndarray:
    """``(exp(x) - 1) / x`` (1 at x = 0)."""
    small = np.abs(x) < 1e-8
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 + 0.5 * x, _cexpm1(xs) / xs)


def _rank_one(B: np.ndarray):
    """``B ~= b c^T`` per point -> (b (K, n), c (K, m), ok (K,))."""
    norms = np.einsum("kij,kij->kj", B, B)
    j = np.argmax(norms, axis=1)
    rows = np.arange(B.shape[0])
    b = B[rows, :, j]
    bb = norms[rows, j]
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.einsum("kij,ki->kj", B, b) / bb[:, None]
        resid = np.abs(B - b[:, :, None] * c[:, None, :]).max(axis=(1, 2))
        ok = (bb > 0) & (resid <= RANK_ONE_RTOL * np.abs(B).max(axis=(1, 2)))
    return b, c, ok


class _Decomposition:
    """Eigen-data of ``A`` and the residues ``rho_k`` of ``c~^T (sI - A)^{-1} b`` (p-free)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, shift_invariant: Optional[int]):
        K, n, _ = A.shape
        m = B.shape[2]
        b, c, ok = _rank_one(B)
        A0 = np.where(ok[:, None, None], A, 0.0)
        lam = np.zeros((K, n), complex)
        rho = np.zeros((K, n), complex)
        if ok.any():
            # batched eig of the n x n matrices in chunks on a few threads; a chunk that
            # fails (LinAlgError) is handed to the reference
            def work(sl):
                try:
                    lam_s, V = np.linalg.eig(A0[sl])
                    wv = np.linalg.solve(V, b[sl].astype(complex)[:, :, None])[:, :, 0]
                except np.linalg.LinAlgError:
                    ok[sl] = False
                    return
                u = np.einsum("ki,kij->kj", c[sl], V[:, :m, :])
                lam[sl], rho[sl] = lam_s, u * wv

            chunks = [slice(s, min(K, s + _EIG_CHUNK)) for s in range(0, K, _EIG_CHUNK)]
            threads = min(len(chunks), _eig_threads())
            if threads > 1:
                with ThreadPoolExecutor(threads) as pool:
                    list(pool.map(work, chunks))
            else:
                for sl in chunks:
                    work(sl)
        with np.errstate(all="ignore"):
            # moment checks: sum rho = c~^T b, sum rho lambda = c~^T A b
            m0 = np.einsum("ki,ki->k", c, b[:, :m])
            Ab = np.einsum("kij,kj->ki", A0, b)
            m1 = np.einsum("ki,ki->k", c, Ab[:, :m])
            s0 = np.abs(rho).sum(axis=1)
            s1 = np.abs(rho * lam).sum(axis=1)
            good = (np.abs(rho.sum(axis=1) - m0) <= MOMENT_RTOL * (s0 + np.abs(m0))) \
                & (np.abs((rho * lam).sum(axis=1) - m1) <= MOMENT_RTOL * (s1 + np.abs(m1))) \
                & np.isfinite(lam).all(axis=1) & np.isfinite(rho).all(axis=1)
        self.ok = ok & good
        self.lam = np.where(self.ok[:, None], lam, 0.0)
        self.rho = np.where(self.ok[:, None], rho, 0.0)
        self.deflate = shift_invariant is not None

    def rational(self, h: np.ndarray):
        """Poles ``pi`` and residues ``alpha`` of ``F`` for the steps ``h`` (K,)."""
        x = self.lam * h[:, None]
        pi = np.exp(x)
        alpha = self.rho * h[:, None] * _phi1(x)
        ok = self.ok.copy()
        if self.deflate:
            # chi(1) = 0 must hold to round-off (else the eigen-data are not accurate)
            with np.errstate(all="ignore"):
                t = alpha / (1.0 - pi)
                ok &= np.abs(1.0 - t.sum(axis=1)) <= 1e3 * MOMENT_RTOL * (1.0 + np.abs(t).sum(axis=1))
        return pi, alpha, ok


def rational_characteristic(A, B, tau, p, shift_invariant: Optional[int] = None):
    """Poles and residues of ``F(mu)`` (see the module docstring) for a batch.

    Parameters
    ----------
    A : (K, n, n), B : (K, n, m) of rank one, tau : (K,), p : int

    Returns
    -------
    pi, alpha : (K, n) complex
    h : (K,) steps ``tau / (p + 1/2)``
    ok : (K,) bool, False where B is not of rank one or the eigen-data fail the checks.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    h = np.asarray(tau, float) / (_check_p(p) + 0.5)
    dec = _Decomposition(A, B, shift_invariant)
    pi, alpha, ok = dec.rational(np.where(dec.ok, h, 1.0))
    return pi, alpha, h, ok


def _check_p(p) -> int:
    if isinstance(p, (bool, np.bool_)) or not isinstance(p, numbers.Integral) or p < 1:
        raise ValueError(f"p: got {p!r}; an integer >= 1 is required")
    return int(p)


def path_order(x, y) -> np.ndarray:
    """Boustrophedon order of the points (x[i], y[i]): by x, then y up/down alternately.

    Consecutive points of a grid are then neighbours, so each one is a good warm start
    for the next.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size == 0:
        return np.zeros(0, np.int64)
    _, col = np.unique(x, return_inverse=True)
    key = np.where(col % 2 == 0, y, -y)
    return np.lexsort((key, x)).astype(np.int64)


def _segments(K: int) -> np.ndarray:
    try:
        import numba
        threads = numba.get_num_threads() if JIT_ENABLED else 1
    except Exception:  # pragma: no cover
        threads = 1
    nseg = max(1, min(-(-K // _SEGMENT), 64))
    nseg = max(nseg, min(threads, -(-K // 50)))  # use all cores for mid-size batches
    return np.linspace(0, K, nseg + 1).round().astype(np.int64)


def dominant_root_rank_one(A, B, tau, p, shift_invariant: Optional[int] = None, *,
                           order=None, return_info: bool = False):
    """Dominant multiplier for a batch of rank-one delay systems (cf. ``dominant_root_batch``).

    Parameters
    ----------
    A : (K, n, n), B : (K, n, m), tau : (K,), p : int, shift_invariant : int or None
        As in :func:`~.semidiscretization.dominant_root_batch` (non-finite points are
        invalid, never an exception; ``B`` of rank > 1 is handled by the reference).
    order : (K,) int array, optional
        Visiting order for the continuation (default: as given); neighbouring points in
        this order should be close in parameter space.

    Returns
    -------
    lam : (K,) complex, ``log(mu) / h``
    mu : (K,) complex, dominant multiplier (``Im >= 0``)
    invalid : (K,) bool
    info : dict, only if ``return_info``: ``iterations`` (K,) int (Aberth sweeps, +1000
        after a cold restart, -1 where the reference was used) and ``fallback`` (K,) bool.
    """
    p = _check_p(p)
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    tau = np.broadcast_to(np.asarray(tau, float), A.shape[:1])
    K, n = A.shape[0], A.shape[1]
    with np.errstate(invalid="ignore"):
        valid = (np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))
                 & np.isfinite(tau) & (tau > 0))
    if shift_invariant is not None:
        _check_shift(A, B, int(shift_invariant), valid)
    h = np.where(valid, tau, np.nan) / (p + 0.5)
    mu = np.full(K, np.nan + 0j)
    its = np.full(K, -1, np.int64)
    fallback = np.zeros(K, bool)
    if K and valid.any():
        vidx = np.flatnonzero(valid)
        dec = _Decomposition(A[vidx], B[vidx], shift_invariant)
        pi, alpha, ok = dec.rational(h[vidx])
        if order is None:
            order = np.arange(K)
        order = np.asarray(order, np.int64)
        pos = np.full(K, -1, np.int64)
        pos[vidx[ok]] = np.arange(ok.sum())
        sub = pos[order]
        sub = sub[sub >= 0]
        pi_ok = np.ascontiguousarray(pi[ok])
        al_ok = np.ascontiguousarray(alpha[ok])
        mu_ok = np.full(len(pi_ok), np.nan + 0j)
        it_ok = np.full(len(pi_ok), -1, np.int64)
        if len(sub):
            _sweep(pi_ok, al_ok, p, shift_invariant is not None, sub, _segments(len(sub)),
                   ABERTH_TOL, _MAXIT_WARM, _MAXIT_COLD, mu_ok, it_ok)
        gidx = vidx[ok]
        mu[gidx], its[gidx] = mu_ok, it_ok
        fallback[vidx[~ok]] = True
        fallback[gidx[it_ok < 0]] = True
        if fallback.any():
            fi = np.flatnonzero(fallback)
            _, mu_f, inv_f = dominant_root_batch(A[fi], B[fi], tau[fi], p,
                                                 shift_invariant=shift_invariant,
                                                 return_invalid=True)
            mu[fi] = np.where(inv_f, np.nan, mu_f)
            its[fi] = -1
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(mu) / h
    invalid = ~np.isfinite(mu)
    lam[invalid] = np.nan
    if return_info:
        return lam, mu, invalid, {"iterations": its, "fallback": fallback}
    return lam, mu, invalid


def analyze_points_fast(params: DrillStringParams, omega, wob, p: int = DEFAULT_P,
                        chunk_size: Optional[int] = None, *, return_info: bool = False):
    """Same as :func:`~.analysis.analyze_points` (a drop-in), without forming the map.

    Parameters
    ----------
    params : DrillStringParams
    omega, wob : array_like
        Operating points (rad/s, N); flattened (any order; the continuation path is
        :func:`path_order`).
    p : int
        Semi-discretization steps per delay (``DEFAULT_P`` = 20 converges the W0 and the
        low-speed boundaries to 0.1 %, ``benchmarks/bench_chart.py``).
    chunk_size : ignored
        Accepted for signature compatibility with ``analyze_points``.
    return_info : bool
        Also return the dict of :func:`dominant_root_rank_one`.

    Returns
    -------
    GridStability
        ``spectral_radius`` equal to the reference to ~1e-13 relative.
    """
    p = _check_p(p)
    n_points = np.size(omega)
    info = {"iterations": np.full(n_points, -1, np.int64), "fallback": np.zeros(n_points, bool)}

    def dominant_roots(lin, ok):
        order = path_order(lin.omega[ok], lin.wob[ok])
        lam, mu, invalid, inf = dominant_root_rank_one(
            lin.A[ok], lin.B[ok], lin.tau[ok], p, shift_invariant=lin.shift_index,
            order=order, return_info=True)
        info["iterations"][ok] = inf["iterations"]
        info["fallback"][ok] = inf["fallback"]
        return lam, mu, invalid

    g = grid_stability(params, omega, wob, p, dominant_roots)
    return (g, info) if return_info else g


def growth_rate_at(params: DrillStringParams, omega, wob, p: int = DEFAULT_P):
    """Growth rate ``Re log(mu) / h`` (1/s) of the dominant multiplier, for root finders.

    ``omega`` and ``wob`` broadcast against each other; a scalar pair returns a float.
    The stability boundary is ``growth_rate_at(...) == 0`` (better conditioned than
    ``spectral_radius == 1``: near the boundary the radius is within 1e-6 of 1).
    NaN where there is no cutting or the linearisation is not finite.
    """
    o, w = np.broadcast_arrays(np.asarray(omega, float), np.asarray(wob, float))
    g = analyze_points_fast(params, o.ravel(), w.ravel(), p)
    out = g.growth_rate.reshape(o.shape)
    return float(out) if out.ndim == 0 else out
