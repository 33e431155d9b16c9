"""Tests of the zeroth-order semi-discretization against closed-form results.

* Hayes equation ``x' = a x + b x(t - tau)``: exact stability boundary
  (``b = -a`` and ``a = w cot(w tau)``, ``b = -w / sin(w tau)``) and the exact
  rightmost root from the Lambert W function.
* Regenerative turning (delayed oscillator): exact stability lobes and the
  absolute lobe minimum ``K_min = 2 zeta (1 + zeta) wn^2``.
* Dense reference map vs. compressed map, batch vs. loop, deflation of the
  exact multiplier 1, and input validation.
"""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq, linear_sum_assignment, minimize_scalar
from scipy.special import lambertw

from drillstring_stability.semidiscretization import (
    compressed_map,
    dominant_root,
    dominant_root_batch,
    multipliers,
    semidiscretization_matrix,
    spectral_radius,
    spectral_radius_batch,
    step_matrices,
    step_matrices_batch,
    validate_system,
)


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def hayes(a, b):
    return np.array([[a]], float), np.array([[b]], float)


def hayes_boundary(w, tau):
    """Point of the oscillatory Hayes boundary at crossing frequency w in (0, pi/tau)."""
    return w / np.tan(w * tau), -w / np.sin(w * tau)


def hayes_b_crit(a, tau):
    """Exact critical (most negative stable) b for given a < 1/tau."""
    w = brentq(lambda w: w / np.tan(w * tau) - a, 1e-12, np.pi / tau - 1e-12, xtol=1e-15)
    return -w / np.sin(w * tau)


def hayes_rightmost(a, b, tau):
    """Exact rightmost root of lambda = a + b exp(-lambda tau) (principal Lambert W)."""
    return a + lambertw(b * tau * np.exp(-a * tau), 0) / tau


def order(errors, ps):
    """Observed convergence orders in h ~ 1/(p + 1/2) between consecutive p."""
    e = np.asarray(errors, float)
    h = 1.0 / (np.asarray(ps, float) + 0.5)
    return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])


def match_max_distance(x, y):
    """Max distance of the optimal one-to-one matching of two eigenvalue lists."""
    x, y = np.asarray(x), np.asarray(y)
    assert x.shape == y.shape
    cost = np.abs(x[:, None] - y[None, :])
    r, c = linear_sum_assignment(cost)
    return cost[r, c].max()


def leading_distance(x, y, count):
    """Two-sided distance of the ``count`` largest-modulus entries of x and y to the other list.

    (Truncating a sorted list may split a conjugate pair, so each leading value is
    compared with the whole other list.)
    """
    x = np.asarray(x)[np.argsort(-np.abs(x))]
    y = np.asarray(y)[np.argsort(-np.abs(y))]
    d1 = np.abs(x[:count, None] - y[None, :]).min(axis=1).max()
    d2 = np.abs(y[:count, None] - x[None, :]).min(axis=1).max()
    return max(d1, d2)


def random_system(rng, n, m, rank=None, scale=1.0):
    A = rng.standard_normal((n, n)) * scale
    A -= 1.5 * scale * np.eye(n)
    if rank is None:
        B = rng.standard_normal((n, m)) * scale
    else:
        B = (rng.standard_normal((n, rank)) @ rng.standard_normal((rank, m))) * scale / rank
    return A, B


def dense_multipliers(A, B, tau, p):
    mu = np.linalg.eigvals(semidiscretization_matrix(A, B, tau, p))
    return mu[np.argsort(-np.abs(mu))]


# turning model: x'' + 2 zeta wn x' + wn^2 x = -K (x(t) - x(t - tau))
WN, ZETA = 1.0, 0.05


def turning(K, wn=WN, zeta=ZETA):
    A = np.array([[0.0, 1.0], [-wn**2 - K, -2 * zeta * wn]])
    B = np.array([[0.0], [K]])
    return A, B


def lobe_K(w, wn=WN, zeta=ZETA):
    """Exact limit K at chatter frequency w > wn."""
    return -((wn**2 - w**2) ** 2 + (2 * zeta * wn * w) ** 2) / (2 * (wn**2 - w**2))


def lobe_tau(w, j, wn=WN, zeta=ZETA):
    """Delay of lobe j (j = 0, 1, ...) at chatter frequency w > wn."""
    psi = np.angle(1.0 / (wn**2 - w**2 + 2j * zeta * wn * w))  # in (-pi, -pi/2)
    return (2 * np.pi * j + 3 * np.pi + 2 * psi) / w


def turning_K_crit(tau, jmax=60):
    """Exact stability limit at delay tau: lowest lobe over all j."""
    best = np.inf
    for j in range(jmax):
        f = lambda w: lobe_tau(w, j) - tau  # noqa: E731 - decreasing in w
        lo = WN * (1 + 1e-10)
        if f(lo) < 0:
            continue
        hi = 2 * lo
        while f(hi) > 0:
            hi *= 2
        best = min(best, lobe_K(brentq(f, lo, hi, xtol=1e-15)))
    return best


# ---------------------------------------------------------------------------
# step matrices
# ---------------------------------------------------------------------------
def test_step_matrices_match_quadrature_and_singular_A():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((4, 4))
    B = rng.standard_normal((4, 2))
    h = 0.3
    P, R = step_matrices(A, B, h)
    np.testing.assert_allclose(P, expm(A * h), rtol=1e-12, atol=1e-14)
    # R = A^{-1} (P - I) B for invertible A
    np.testing.assert_allclose(R, np.linalg.solve(A, (P - np.eye(4)) @ B), rtol=1e-10, atol=1e-12)
    # singular A (rigid-body mode): x'' = u -> R = [h^2/2, h]
    P, R = step_matrices([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], h)
    np.testing.assert_allclose(P, [[1.0, h], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(R, [[h**2 / 2], [h]], rtol=1e-14)


def test_step_matrices_batch_equals_loop():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((7, 3, 3))
    B = rng.standard_normal((7, 3, 2))
    h = rng.uniform(0.01, 0.5, 7)
    P, R = step_matrices_batch(A, B, h)
    for i in range(7):
        Pi, Ri = step_matrices(A[i], B[i], h[i])
        np.testing.assert_allclose(P[i], Pi, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(R[i], Ri, rtol=1e-13, atol=1e-15)


def test_dense_matrix_structure():
    rng = np.random.default_rng(2)
    n, m, p, tau = 5, 2, 3, 0.7
    A, B = random_system(rng, n, m)
    G = semidiscretization_matrix(A, B, tau, p)
    P, R = step_matrices(A, B, tau / (p + 0.5))
    assert G.shape == (n + p * m, n + p * m)
    np.testing.assert_array_equal(G[:n, :n], P)
    np.testing.assert_array_equal(G[:n, n + (p - 1) * m:], R)
    np.testing.assert_array_equal(G[:n, n:n + (p - 1) * m], 0.0)
    np.testing.assert_array_equal(G[n:n + m, :m], np.eye(m))
    np.testing.assert_array_equal(G[n:n + m, m:], 0.0)
    np.testing.assert_array_equal(G[n + m:, n:n + (p - 1) * m], np.eye((p - 1) * m))
    np.testing.assert_array_equal(G[n + m:, :n], 0.0)
    # one step of the map == the recursion z_{i+1} = P z_i + R y_{i-p}
    w = rng.standard_normal(n + p * m)
    w1 = G @ w
    np.testing.assert_allclose(w1[:n], P @ w[:n] + R @ w[n + (p - 1) * m:], rtol=1e-14)
    np.testing.assert_array_equal(w1[n:n + m], w[:m])
    np.testing.assert_array_equal(w1[n + m:], w[n:n + (p - 1) * m])


# ---------------------------------------------------------------------------
# Hayes equation
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "a, b, stable",
    [
        (-1.0, 0.5, True),     # |b| < -a: stable for every delay
        (-1.0, -0.5, True),
        (0.0, -1.0, True),     # boundary at b = -pi/2
        (0.0, -2.0, False),
        (0.5, -1.0, True),     # boundary at b ~ -1.27
        (0.5, -1.6, False),
        (0.5, 0.2, False),     # a + b > 0: real root > 0
        (1.2, -1.5, False),    # a tau > 1: never stable
        (-3.0, 2.5, True),
    ],
)
def test_hayes_inside_outside(a, b, stable):
    rho = spectral_radius(*hayes(a, b), 1.0, 20)
    assert (rho < 1) == stable, rho


@pytest.mark.parametrize("tau", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("a_tau", [-2.0, 0.0, 0.6])
def test_hayes_near_exact_boundary(tau, a_tau):
    a = a_tau / tau
    bc = hayes_b_crit(a, tau)
    assert spectral_radius(*hayes(a, 0.97 * bc), tau, 20) < 1
    assert spectral_radius(*hayes(a, 1.03 * bc), tau, 20) > 1
    # the real boundary b = -a (a real root crosses at lambda = 0)
    assert spectral_radius(*hayes(a, -a - 0.03), tau, 20) < 1
    assert spectral_radius(*hayes(a, -a + 0.03), tau, 20) > 1


@pytest.mark.parametrize("w_tau", [0.5, 1.5, 2.5])
def test_hayes_boundary_convergence_order(w_tau):
    """On the exact boundary rho -> 1; the rate log(rho)/h converges like h^2.

    (|rho - 1| ~ h |Re lambda_p| itself then decays like h^3.)
    """
    tau = 1.0
    a, b = hayes_boundary(w_tau / tau, tau)
    ps = [10, 20, 40]
    rho = np.array([spectral_radius(*hayes(a, b), tau, p) for p in ps])
    h = tau / (np.array(ps) + 0.5)
    rate_err = np.abs(np.log(rho)) / h
    assert np.all(np.abs(rho - 1) < 1e-3)
    assert np.all(np.diff(rate_err) < 0)
    ords = order(rate_err, ps)
    assert np.all((ords > 1.5) & (ords < 2.5)), ords
    ords_rho = order(np.abs(rho - 1), ps)
    assert np.all((ords_rho > 2.5) & (ords_rho < 3.5)), ords_rho


def test_hayes_boundary_location_convergence_order():
    """The computed critical b converges to the exact one like h^2."""
    a, tau = 0.5, 1.0
    bc = hayes_b_crit(a, tau)
    ps = [10, 20, 40]
    errs = []
    for p in ps:
        bp = brentq(lambda b: spectral_radius(*hayes(a, b), tau, p) - 1, 0.8 * bc, 1.2 * bc,
                    xtol=1e-14)
        errs.append(abs(bp - bc))
    ords = order(errs, ps)
    assert np.all((ords > 1.5) & (ords < 2.5)), (errs, ords)
    assert errs[-1] < 1e-3 * abs(bc)


@pytest.mark.parametrize(
    "a, b, tau",
    [(0.0, -1.0, 1.0), (0.5, -1.0, 1.0), (-1.0, 0.5, 1.0), (0.0, -2.0, 1.0), (-1.0, -3.0, 0.4)],
)
def test_hayes_dominant_root_vs_lambert_w(a, b, tau):
    lam_exact = hayes_rightmost(a, b, tau)
    errs = []
    for p in (10, 20, 40):
        lam, mu = dominant_root(*hayes(a, b), tau, p)
        h = tau / (p + 0.5)
        assert np.isclose(mu, np.exp(lam * h), rtol=1e-12)
        assert lam.imag >= 0
        err = abs(complex(lam.real, abs(lam.imag)) - complex(lam_exact.real, abs(lam_exact.imag)))
        assert err < 0.5 * (abs(lam_exact) + 1) ** 3 * h**2, (p, err)
        errs.append(err)
    ords = order(errs, (10, 20, 40))
    assert np.all((ords > 1.5) & (ords < 2.5)), ords


# ---------------------------------------------------------------------------
# regenerative turning (delayed oscillator)
# ---------------------------------------------------------------------------
def test_turning_lobe_formula_solves_characteristic_equation():
    for w in (1.01, 1.05, 1.3, 2.0):
        for j in (0, 1, 3):
            K, tau = lobe_K(w), lobe_tau(w, j)
            assert K > 0 and tau > 0
            D = WN**2 - w**2 + 2j * ZETA * WN * w + K * (1 - np.exp(-1j * w * tau))
            assert abs(D) < 1e-12


def test_turning_absolute_lobe_minimum():
    kmin = 2 * ZETA * (1 + ZETA) * WN**2
    res = minimize_scalar(lobe_K, bounds=(WN * (1 + 1e-9), 3 * WN), method="bounded",
                          options={"xatol": 1e-12})
    assert res.fun == pytest.approx(kmin, rel=1e-9)
    assert res.x == pytest.approx(WN * np.sqrt(1 + 2 * ZETA), rel=1e-5)
    # at a delay where a lobe touches K_min, 0.98 K_min is stable and 1.02 K_min is not
    for j in (0, 1, 2):
        tau = lobe_tau(res.x, j)
        assert spectral_radius(*turning(0.98 * kmin), tau, 40) < 1
        assert spectral_radius(*turning(1.02 * kmin), tau, 40) > 1


def test_turning_below_absolute_minimum_stable_for_all_speeds():
    kmin = 2 * ZETA * (1 + ZETA) * WN**2
    taus = np.linspace(0.5, 15.0, 60)
    A, B = turning(0.97 * kmin)
    rho = spectral_radius_batch(np.broadcast_to(A, (taus.size, 2, 2)), B, taus, 40)
    assert np.all(rho < 1), taus[rho >= 1]


@pytest.mark.parametrize("tau", [2.0, 5.0, 7.5, 10.0])
def test_turning_lobes(tau):
    kc = turning_K_crit(tau)
    assert spectral_radius(*turning(0.98 * kc), tau, 40) < 1
    assert spectral_radius(*turning(1.02 * kc), tau, 40) > 1


def test_turning_lobes_batch():
    taus = np.array([2.0, 3.3, 5.0, 6.1, 10.0])
    kc = np.array([turning_K_crit(t) for t in taus])
    ks = np.concatenate([0.98 * kc, 1.02 * kc])
    A = np.stack([turning(k)[0] for k in ks])
    B = np.stack([turning(k)[1] for k in ks])
    rho = spectral_radius_batch(A, B, np.concatenate([taus, taus]), 40)
    assert np.all(rho[: taus.size] < 1) and np.all(rho[taus.size:] > 1), rho


# ---------------------------------------------------------------------------
# dense vs compressed, batch vs loop
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n, m, rank", [(4, 2, None), (5, 2, None), (6, 3, 1), (6, 6, 1),
                                        (6, 3, 2), (3, 3, None), (1, 1, None)])
def test_dense_vs_compressed(n, m, rank):
    rng = np.random.default_rng(10 * n + m)
    for trial in range(5):
        A, B = random_system(rng, n, m, rank)
        tau = rng.uniform(0.2, 2.0)
        p = int(rng.integers(1, 12))
        mu_d = dense_multipliers(A, B, tau, p)
        mu_c = multipliers(A, B, tau, p)
        k = m if rank is None else rank
        assert mu_c.shape == (n + p * k,)
        rho_d = np.abs(mu_d[0])
        assert spectral_radius(A, B, tau, p) == pytest.approx(rho_d, rel=1e-9)
        # the leading multipliers coincide (the dense map only adds zeros)
        top = min(4, n)
        assert leading_distance(mu_c, mu_d, top) < 1e-9 * max(1.0, rho_d)
        if rank is None:
            np.testing.assert_allclose(compressed_map(A, B, tau, p),
                                       semidiscretization_matrix(A, B, tau, p))


def test_characteristic_polynomial_only_loses_zeros():
    """det(mu I - G) = mu^(p (m - k)) det(mu I - G_c) for a rank-1 B."""
    rng = np.random.default_rng(5)
    n, m, p = 4, 2, 3
    A, B = random_system(rng, n, m, rank=1)
    G = semidiscretization_matrix(A, B, 0.9, p)
    Gc = compressed_map(A, B, 0.9, p)
    for mu in (0.7 + 0.2j, -1.1, 2.0j, 0.3):
        lhs = np.linalg.det(mu * np.eye(G.shape[0]) - G)
        rhs = mu ** (p * (m - 1)) * np.linalg.det(mu * np.eye(Gc.shape[0]) - Gc)
        assert lhs == pytest.approx(rhs, rel=1e-9)


def test_zero_B_gives_eigenvalues_of_P():
    rng = np.random.default_rng(6)
    A = rng.standard_normal((3, 3))
    B = np.zeros((3, 2))
    tau, p = 1.3, 7
    h = tau / (p + 0.5)
    ev = np.linalg.eigvals(expm(A * h))
    mu = multipliers(A, B, tau, p)
    assert mu.shape == (3,)
    assert match_max_distance(mu, ev) < 1e-12
    assert spectral_radius(A, B, tau, p) == pytest.approx(np.abs(ev).max(), rel=1e-12)


def test_multipliers_sorted_and_truncated():
    rng = np.random.default_rng(7)
    A, B = random_system(rng, 4, 2)
    mu = multipliers(A, B, 1.0, 5)
    assert np.all(np.diff(np.abs(mu)) <= 1e-15)
    np.testing.assert_array_equal(multipliers(A, B, 1.0, 5, k=3), mu[:3])
    lam, mu0 = dominant_root(A, B, 1.0, 5)
    assert abs(mu0) == pytest.approx(abs(mu[0]), rel=1e-12)
    assert lam.real == pytest.approx(np.log(abs(mu[0])) * 5.5, rel=1e-12)


@pytest.mark.parametrize("rank", [None, 1])
def test_batch_equals_loop(rank):
    rng = np.random.default_rng(8)
    K, n, m, p = 13, 4, 2, 6
    systems = [random_system(rng, n, m, rank) for _ in range(K)]
    A = np.stack([s[0] for s in systems])
    B = np.stack([s[1] for s in systems])
    tau = rng.uniform(0.3, 2.0, K)
    rho = spectral_radius_batch(A, B, tau, p, chunk_size=4)
    lam, mu = dominant_root_batch(A, B, tau, p, chunk_size=5)
    for i in range(K):
        assert rho[i] == pytest.approx(spectral_radius(A[i], B[i], tau[i], p), rel=1e-11)
        lam_i, mu_i = dominant_root(A[i], B[i], tau[i], p)
        assert mu[i] == pytest.approx(mu_i, rel=1e-9, abs=1e-12)
        assert lam[i] == pytest.approx(lam_i, rel=1e-9, abs=1e-9)


def test_batch_mixed_ranks_and_shared_B():
    rng = np.random.default_rng(9)
    A = np.stack([random_system(rng, 4, 2)[0] for _ in range(4)])
    B = np.stack([np.zeros((4, 2)), random_system(rng, 4, 2, rank=1)[1],
                  random_system(rng, 4, 2)[1], np.zeros((4, 2))])
    tau = np.array([0.5, 1.0, 1.5, 2.0])
    rho = spectral_radius_batch(A, B, tau, 4)
    for i in range(4):
        assert rho[i] == pytest.approx(spectral_radius(A[i], B[i], tau[i], 4), rel=1e-9)
    rho_shared = spectral_radius_batch(A, B[1], 0.8, 4)
    for i in range(4):
        assert rho_shared[i] == pytest.approx(spectral_radius(A[i], B[1], 0.8, 4), rel=1e-9)


def test_batch_bad_points_are_nan_and_masked():
    rng = np.random.default_rng(11)
    K = 6
    A = np.stack([random_system(rng, 3, 1)[0] for _ in range(K)])
    B = rng.standard_normal((K, 3, 1))
    tau = np.full(K, 1.0)
    A[1, 0, 0] = np.nan
    B[3, 2, 0] = np.inf
    tau[4] = -1.0
    rho, bad = spectral_radius_batch(A, B, tau, 5, return_invalid=True)
    np.testing.assert_array_equal(bad, [False, True, False, True, True, False])
    assert np.all(np.isnan(rho[bad])) and np.all(np.isfinite(rho[~bad]))
    for i in np.flatnonzero(~bad):
        assert rho[i] == pytest.approx(spectral_radius(A[i], B[i], tau[i], 5), rel=1e-11)
    lam, mu, bad2 = dominant_root_batch(A, B, tau, 5, return_invalid=True)
    np.testing.assert_array_equal(bad2, bad)
    assert np.all(np.isnan(lam[bad])) and np.all(np.isnan(mu[bad]))
    # all points bad: no exception
    rho_all, bad_all = spectral_radius_batch(np.full((2, 3, 3), np.nan), B[:2], 1.0, 3,
                                             return_invalid=True)
    assert np.all(np.isnan(rho_all)) and np.all(bad_all)
    # expm overflow at one point -> NaN, not an exception
    A2 = A[[0, 2]].copy()
    A2[1] = 2000.0 * np.eye(3)  # exp(2000 h) overflows
    rho2, bad3 = spectral_radius_batch(A2, B[[0, 2]], 1.0, 1, return_invalid=True)
    np.testing.assert_array_equal(bad3, [False, True])
    assert np.isfinite(rho2[0]) and np.isnan(rho2[1])


def test_12_state_rank1_compressed_dimension():
    """12-state system, rank-1 B, p = 20: compressed (d = 32) vs dense (d = 132)."""
    rng = np.random.default_rng(12)
    A, _ = random_system(rng, 12, 6)
    B = np.outer(rng.standard_normal(12), rng.standard_normal(6))
    rho_d = np.abs(np.linalg.eigvals(semidiscretization_matrix(A, B, 1.0, 20))).max()
    assert spectral_radius(A, B, 1.0, 20) == pytest.approx(rho_d, rel=1e-9)
    assert compressed_map(A, B, 1.0, 20).shape == (32, 32)


# ---------------------------------------------------------------------------
# deflation of the exact multiplier 1
# ---------------------------------------------------------------------------
def shift_invariant_system(rng, n, m, j, rank=None):
    A, B = random_system(rng, n, m, rank)
    A[:, j] = -B[:, j]
    return A, B


@pytest.mark.parametrize("n, m, j, rank", [(4, 2, 0, None), (4, 2, 1, None), (6, 3, 1, 1),
                                           (5, 2, 0, 1), (2, 1, 0, None)])
def test_deflation_removes_exactly_one_multiplier_one(n, m, j, rank):
    rng = np.random.default_rng(100 + n + m + j)
    A, B = shift_invariant_system(rng, n, m, j, rank)
    tau, p = 0.8, 6
    full = multipliers(A, B, tau, p)
    red = multipliers(A, B, tau, p, shift_invariant=j)
    assert red.size == full.size - 1
    i1 = np.argmin(np.abs(full - 1))
    assert abs(full[i1] - 1) < 1e-10
    rest = np.delete(full, i1)
    assert match_max_distance(rest, red) < 1e-8
    assert np.min(np.abs(red - 1)) > 1e-6  # generic system: no second multiplier 1
    # also against the dense reference (leading multipliers)
    dense = dense_multipliers(A, B, tau, p)
    dense = np.delete(dense, np.argmin(np.abs(dense - 1)))
    assert leading_distance(red, dense, 3) < 1e-8
    # radius / dominant root / batch agree
    assert spectral_radius(A, B, tau, p, shift_invariant=j) == pytest.approx(abs(red[0]), rel=1e-12)
    lam, mu = dominant_root(A, B, tau, p, shift_invariant=j)
    assert abs(mu) == pytest.approx(abs(red[0]), rel=1e-12)
    rho_b = spectral_radius_batch(A[None], B[None], [tau], p, shift_invariant=j)
    assert rho_b[0] == pytest.approx(abs(red[0]), rel=1e-11)
    lam_b, mu_b = dominant_root_batch(np.stack([A, A]), np.stack([B, B]), [tau, tau], p,
                                      shift_invariant=j)
    assert lam_b[0] == pytest.approx(lam, rel=1e-9) and mu_b[1] == pytest.approx(mu, rel=1e-9)


def test_deflation_reveals_stability_hidden_by_multiplier_one():
    # x'' + c x' + k (x - x(t - tau)) = 0: constant x is a solution (multiplier 1)
    k, c, tau, p = 1.0, 0.8, 1.0, 20
    A = np.array([[0.0, 1.0], [-k, -c]])
    B = np.array([[0.0], [k]])
    assert spectral_radius(A, B, tau, p) == pytest.approx(1.0, abs=1e-10)
    assert spectral_radius(A, B, tau, p, shift_invariant=0) < 1 - 1e-3
    lam, _ = dominant_root(A, B, tau, p, shift_invariant=0)
    assert lam.real < 0


def test_deflation_rejects_non_invariant_index():
    rng = np.random.default_rng(13)
    A, B = shift_invariant_system(rng, 4, 2, 0)
    with pytest.raises(ValueError, match="shift_invariant"):
        spectral_radius(A, B, 1.0, 3, shift_invariant=1)
    with pytest.raises(ValueError, match="shift_invariant"):
        multipliers(A, B, 1.0, 3, shift_invariant=1)
    with pytest.raises(ValueError, match="shift_invariant"):
        spectral_radius(A, B, 1.0, 3, shift_invariant=2)  # out of range (m = 2)
    with pytest.raises(ValueError, match="shift_invariant"):
        spectral_radius(A, B, 1.0, 3, shift_invariant=True)
    A2 = np.stack([A, A + 0.1])
    with pytest.raises(ValueError, match=r"indices \[1\]"):
        spectral_radius_batch(A2, np.stack([B, B]), [1.0, 1.0], 3, shift_invariant=0)


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------
def test_validation_single_problems_named():
    A, B = turning(0.1)
    cases = [
        (dict(tau=0.0), "tau"),
        (dict(tau=-1.0), "tau"),
        (dict(tau=np.nan), "tau"),
        (dict(tau=True), "tau"),
        (dict(A=np.array([[np.nan, 1.0], [0.0, 0.0]])), "A"),
        (dict(A=np.ones((2, 3))), "A"),
        (dict(B=np.ones((3, 1))), "B"),
        (dict(B=np.ones((2, 3))), "B"),
        (dict(B=np.array([[np.inf], [0.0]])), "B"),
        (dict(p=0), "p"),
        (dict(p=1.5), "p"),
        (dict(p=2.0), "p"),
        (dict(p=True), "p"),
        (dict(A=np.eye(2) * 1j), "A"),
    ]
    for kw, name in cases:
        args = dict(A=A, B=B, tau=1.0, p=5)
        args.update(kw)
        with pytest.raises(ValueError, match=rf"\b{name}:") as exc:
            spectral_radius(**args)
        assert "1 problem" in str(exc.value), str(exc.value)
    # valid input passes and is normalised
    A_v, B_v, tau_v, p_v = validate_system(A.tolist(), B, 2, np.int64(3))
    assert A_v.dtype == float and tau_v == 2.0 and p_v == 3 and type(p_v) is int


def test_validation_collects_all_problems():
    A = np.array([[np.nan, 1.0], [0.0, 0.0]])
    B = np.ones((3, 1))
    with pytest.raises(ValueError) as exc:
        spectral_radius(A, B, -2.0, 1.5)
    msg = str(exc.value)
    assert "4 problems" in msg
    for part in ("A:", "B:", "tau:", "p:", "-2.0", "1.5", "(3, 1)"):
        assert part in msg, (part, msg)
    for fn in (semidiscretization_matrix, multipliers, dominant_root):
        with pytest.raises(ValueError, match="tau:"):
            fn(np.eye(2), np.ones((2, 1)), 0.0, 3)


def test_validation_batch_structural():
    with pytest.raises(ValueError) as exc:
        spectral_radius_batch(np.zeros((3, 2, 2)), np.zeros((4, 2, 1)), np.ones(2), 0)
    msg = str(exc.value)
    for part in ("B:", "tau:", "p:"):
        assert part in msg, msg
    with pytest.raises(ValueError, match="A:"):
        spectral_radius_batch(np.zeros((2, 2)), np.zeros((2, 1)), 1.0, 3)
