"""The fast chart path (:mod:`drillstring_stability.fast`) against the reference.

The reference is :func:`drillstring_stability.analysis.analyze_points` (full eigenvalues
of the compressed, deflated semi-discretization map at every point).  The fast path must
give the same spectral radius to ~1e-9 relative (it finds *all* roots of the rank-one
characteristic function, so in practice it agrees to round-off), the same status and the
same stability classification; and the W0 boundary must converge in p with order ~2.
"""
import numpy as np
import pytest
from scipy.optimize import brentq

from drillstring import DrillStringParams
from drillstring_stability.analysis import GridStability, analyze_points
from drillstring_stability.fast import (analyze_points_fast, dominant_root_rank_one,
                                        growth_rate_at, path_order, rational_characteristic)
from drillstring_stability.semidiscretization import (compressed_map, dominant_root_batch,
                                                       step_matrices_batch)

RTOL = 1e-9


@pytest.fixture(scope="module")
def params():
    return DrillStringParams()


@pytest.fixture(scope="module")
def coarse(params):
    """12 x 10 grid over both boundaries, with a row of "no cutting" points (wob = 4 kN)."""
    om = np.linspace(5.0, 60.0, 12)
    wb = np.concatenate([[4e3], np.linspace(10e3, 80e3, 9)])
    O, W = np.meshgrid(om, wb, indexing="ij")
    fast, info = analyze_points_fast(params, O.ravel(), W.ravel(), return_info=True)
    ref = analyze_points(params, O.ravel(), W.ravel())
    return fast, info, ref


def assert_same(fast: GridStability, ref: GridStability, rtol=RTOL):
    assert isinstance(fast, GridStability)
    assert fast.p == ref.p
    np.testing.assert_array_equal(fast.omega, ref.omega)
    np.testing.assert_array_equal(fast.wob, ref.wob)
    np.testing.assert_array_equal(fast.status, ref.status)
    ok = ref.status == "ok"
    assert np.isnan(fast.spectral_radius[~ok]).all()
    assert np.isnan(fast.growth_rate[~ok]).all()
    np.testing.assert_allclose(fast.spectral_radius[ok], ref.spectral_radius[ok], rtol=rtol, atol=0)
    # growth rate = log(rho) / h with h = tau / (p + 1/2) >= 1e-4 s at these points
    np.testing.assert_allclose(fast.growth_rate[ok], ref.growth_rate[ok], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(fast.stable, ref.stable)


def test_fast_equals_reference_on_coarse_grid(coarse):
    fast, info, ref = coarse
    assert_same(fast, ref)
    ok = ref.status == "ok"
    assert (~ok).sum() == 12                       # the wob = 4 kN row does not cut
    # both stable and unstable points, and both branches (axial > 10 rad/s, torsional < 5)
    assert fast.stable.any() and (~fast.stable[ok]).any()
    unstable = ok & ~ref.stable
    assert (ref.frequency[unstable] > 10).any() and (ref.frequency[unstable] < 5).any()
    np.testing.assert_allclose(fast.frequency[ok], ref.frequency[ok], rtol=1e-8, atol=1e-8)
    # no point needed the dense fallback
    assert not info["fallback"].any()
    assert (info["iterations"][ok] > 0).all()


def test_point_order_does_not_matter(params, coarse):
    fast, _, _ = coarse
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(fast.omega))
    shuffled = analyze_points_fast(params, fast.omega[perm], fast.wob[perm])
    np.testing.assert_array_equal(shuffled.status, fast.status[perm])
    np.testing.assert_allclose(shuffled.spectral_radius, fast.spectral_radius[perm],
                               rtol=1e-12, equal_nan=True)


def test_fast_equals_full_compressed_eig_at_several_p(params):
    om = np.linspace(5.0, 60.0, 8)
    wb = np.linspace(10e3, 100e3, 7)
    O, W = np.meshgrid(om, wb, indexing="ij")
    for p in (1, 3, 10, 40):
        assert_same(analyze_points_fast(params, O.ravel(), W.ravel(), p),
                    analyze_points(params, O.ravel(), W.ravel(), p))


@pytest.mark.slow
def test_fast_equals_reference_on_full_chart_grid(params):
    """The 100 x 100 default chart: every point against the full compressed eig."""
    om = np.linspace(5.0, 60.0, 100)
    wb = np.linspace(10e3, 80e3, 100)
    O, W = np.meshgrid(om, wb, indexing="ij")
    fast, info = analyze_points_fast(params, O.ravel(), W.ravel(), return_info=True)
    ref = analyze_points(params, O.ravel(), W.ravel())
    assert_same(fast, ref)
    assert info["fallback"].sum() == 0
    # warm starts: almost every point converges in a handful of Aberth sweeps
    its = info["iterations"]
    assert np.median(its) <= 5


def test_multipliers_are_the_roots_of_the_rational_function(params):
    """chi(mu) = det(mu I - P) (mu^p - F(mu)) vanishes at every eigenvalue of the map."""
    from drillstring.linear import linear_models
    lin = linear_models(params, [20.0, 40.0], [40e3, 70e3])
    p = 7
    pi, alpha, h, ok = rational_characteristic(lin.A, lin.B, lin.tau, p, shift_invariant=0)
    assert ok.all()
    for k in range(2):
        G = compressed_map(lin.A[k], lin.B[k], lin.tau[k], p)          # not deflated
        mu = np.linalg.eigvals(G)
        assert len(mu) == 12 + p
        g = mu ** p - (alpha[k][None, :] / (mu[:, None] - pi[k][None, :])).sum(axis=1)
        scale = np.abs(mu) ** p + (np.abs(alpha[k])[None, :]
                                   / np.abs(mu[:, None] - pi[k][None, :])).sum(axis=1)
        assert np.all(np.abs(g) <= 1e-8 * scale)
        # the trivial root mu = 1 is exact
        assert abs(1.0 - (alpha[k] / (1.0 - pi[k])).sum()) < 1e-9


def test_generic_rank_one_systems_and_fallback():
    """Random rank-one DDEs (no deflation, with deflation) and a rank-two B (fallback)."""
    rng = np.random.default_rng(11)
    K, n, m = 40, 6, 3
    A = rng.standard_normal((K, n, n)) - 1.5 * np.eye(n)
    b = rng.standard_normal((K, n))
    c = rng.standard_normal((K, m))
    B = b[:, :, None] * c[:, None, :]
    tau = rng.uniform(0.5, 2.0, K)
    for p in (2, 9):
        lam, mu, inv = dominant_root_rank_one(A, B, tau, p)
        lam_r, mu_r = dominant_root_batch(A, B, tau, p)
        assert not inv.any()
        np.testing.assert_allclose(np.abs(mu), np.abs(mu_r), rtol=RTOL)
        np.testing.assert_allclose(lam.real, lam_r.real, rtol=1e-8, atol=1e-9)
    # with a shift-invariant coordinate 0: A[:, 0] = -B[:, 0]
    A2 = A.copy()
    A2[:, :, 0] = -B[:, :, 0]
    lam, mu, inv = dominant_root_rank_one(A2, B, tau, 5, shift_invariant=0)
    lam_r, mu_r = dominant_root_batch(A2, B, tau, 5, shift_invariant=0)
    np.testing.assert_allclose(np.abs(mu), np.abs(mu_r), rtol=RTOL)
    # rank two at two points -> those use the reference (same numbers), the rest do not
    B3 = B.copy()
    B3[[3, 17], :, 1] += rng.standard_normal((2, n))
    lam, mu, inv, info = dominant_root_rank_one(A, B3, tau, 4, return_info=True)
    lam_r, mu_r = dominant_root_batch(A, B3, tau, 4)
    np.testing.assert_allclose(np.abs(mu), np.abs(mu_r), rtol=RTOL)
    assert np.flatnonzero(info["fallback"]).tolist() == [3, 17]
    # a non-finite point is invalid, not an exception
    A4 = A.copy()
    A4[5, 0, 0] = np.nan
    lam, mu, inv = dominant_root_rank_one(A4, B, tau, 3)
    assert inv.tolist() == [i == 5 for i in range(K)]
    assert np.isnan(mu[5]) and np.isfinite(mu[np.arange(K) != 5]).all()


def test_shift_invariant_is_checked():
    A = -np.eye(2)[None]
    B = np.array([[[0.0], [1.0]]])
    with pytest.raises(ValueError, match="shift_invariant"):
        dominant_root_rank_one(A, B, [1.0], 3, shift_invariant=0)


def test_growth_rate_at_scalar_and_broadcast(params):
    g = growth_rate_at(params, 20.0, 40e3)
    assert isinstance(g, float)
    ref = analyze_points(params, [20.0], [40e3]).growth_rate[0]
    assert abs(g - ref) < 1e-9
    arr = growth_rate_at(params, [[20.0], [30.0]], [40e3, 50e3, 60e3])
    assert arr.shape == (2, 3)
    ref = analyze_points(params, np.repeat([20.0, 30.0], 3), np.tile([40e3, 50e3, 60e3], 2))
    np.testing.assert_allclose(arr.ravel(), ref.growth_rate, rtol=0, atol=1e-9)
    assert np.isnan(growth_rate_at(params, 20.0, 4e3))            # no cutting


def test_path_order_is_a_boustrophedon():
    x = np.repeat([1.0, 2.0, 3.0], 3)
    y = np.tile([10.0, 20.0, 30.0], 3)
    order = path_order(x, y)
    assert y[order].tolist() == [10, 20, 30, 30, 20, 10, 10, 20, 30]
    assert x[order].tolist() == [1, 1, 1, 2, 2, 2, 3, 3, 3]


def w0_boundary(params, p, omega=20.0):
    """Upper W0 boundary (N) at ``omega``: root of the growth rate along wob."""
    return brentq(lambda w: growth_rate_at(params, omega, w, p), 30e3, 60e3,
                  xtol=1e-7, rtol=1e-14)


def test_w0_boundary_converges_in_p_with_order_two(params):
    ps = [10, 20, 40, 80]
    w = np.array([w0_boundary(params, p) for p in ps])
    # the boundary is within the chart and stable below / unstable above
    assert 40e3 < w[-1] < 50e3
    assert growth_rate_at(params, 20.0, 0.99 * w[1]) < 0 < growth_rate_at(params, 20.0, 1.01 * w[1])
    diffs = np.abs(np.diff(w))
    h = 1.0 / (np.asarray(ps, float) + 0.5)
    # differences of consecutive estimates ~ C (h_i^q - h_{i+1}^q): observed order q
    orders = np.log(diffs[:-1] / diffs[1:]) / np.log(h[:-2] / h[1:-1])
    assert np.all((orders > 1.7) & (orders < 2.3)), orders
    assert abs(w[2] - w[1]) / w[2] < 1e-3                         # p = 20 -> 40
    # the reference gives the same boundary at the chart default p = 20
    ref = brentq(lambda x: analyze_points(params, [20.0], [x]).growth_rate[0], 30e3, 60e3,
                 xtol=1e-7, rtol=1e-14)
    assert abs(ref - w[1]) / ref < 1e-9


def test_numpy_expm_of_the_step_matrices_matches_scipy(params):
    """The stacked numpy matrix exponential used by the reference (no scipy BLAS)."""
    from scipy.linalg import expm
    from drillstring.linear import linear_models
    lin = linear_models(params, np.linspace(5, 60, 6), np.linspace(10e3, 80e3, 6))
    for p in (1, 20, 160):
        h = lin.tau / (p + 0.5)
        P, R = step_matrices_batch(lin.A, lin.B, h)
        n, m = lin.B.shape[1:]
        for k in range(len(h)):
            M = np.zeros((n + m, n + m))
            M[:n, :n], M[:n, n:] = lin.A[k] * h[k], lin.B[k] * h[k]
            E = expm(M)
            np.testing.assert_allclose(P[k], E[:n, :n], rtol=0, atol=1e-13 * np.abs(E).max())
            np.testing.assert_allclose(R[k], E[:n, n:], rtol=0, atol=1e-13 * np.abs(E[:n, n:]).max())
    rng = np.random.default_rng(5)
    for scale in (1e-3, 1.0, 30.0):
        A = rng.standard_normal((10, 5, 5)) * scale
        B = rng.standard_normal((10, 5, 2))
        P, _ = step_matrices_batch(A, B, np.full(10, 0.7))
        for k in range(10):
            E = expm(0.7 * A[k])
            np.testing.assert_allclose(P[k], E, rtol=0, atol=1e-12 * np.abs(E).max())
    # non-finite input / overflow: NaN or inf, no exception
    A = np.stack([np.eye(3), np.full((3, 3), np.nan), 2000 * np.eye(3)])
    P, _ = step_matrices_batch(A, np.ones((3, 3, 1)), np.ones(3))
    assert np.isfinite(P[0]).all() and np.isnan(P[1]).all() and not np.isfinite(P[2]).all()
    np.testing.assert_allclose(P[0], np.e * np.eye(3), rtol=1e-15)
