"""The paper's qualitative claims (section 6, Figs. 3-13) as the model gives them.

Every test states the numbers the model gives in its assertion message.  Boundaries come
from root finding on the growth rate at single Omega (or W0) values
(:func:`find_upper_boundary`, :func:`find_low_speed_boundary`), which is much cheaper than
full charts.  Where the model contradicts the paper the test asserts what the model gives
and says so (see docs/stability.md, "Where the model and the paper differ").

Settings as in the report (drillstring_stability.studies): Figs. 6-13 with N_x = N_t = 1;
the mud-free "ref" model with damping.torsional_ratio = 0.01 (at the calibrated 0.0015 no
point is stable without mud).
"""
import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring_stability.chart import evaluate_points, find_low_speed_boundary, find_upper_boundary
from drillstring_stability.studies import NO_MUD, ONE_PLUS_ONE, REF_CHANGES

DEFAULTS = DrillStringParams()
D11 = DEFAULTS.replace(**ONE_PLUS_ONE)
REF11 = D11.replace(**REF_CHANGES)

SCAN = np.linspace(8e3, 160e3, 39)        # W0 scan (N): 4 kN steps, then root finding


def upper(params, omega=20.0, scan=SCAN):
    return find_upper_boundary(params, omega, wob_grid=scan)


def low(params, wob=30e3):
    return find_low_speed_boundary(params, wob, omega_grid=np.linspace(8.0, 30.0, 12))


def rel(a, b):
    return (b - a) / a


def kn(x):
    return f"{x / 1e3:.3f} kN"


# ---- Figs. 3-5 -----------------------------------------------------------------------
def test_w0_boundary_at_20_between_points_b_and_a():
    w = upper(DEFAULTS, 20.0, np.linspace(40e3, 50e3, 6))
    g = evaluate_points(DEFAULTS, [20.0, 20.0], [44.5e3, 44.7e3])
    assert 44.5e3 < w < 44.7e3, f"model: W0 boundary at 20 rad/s = {kn(w)}"
    assert g.stable.tolist() == [True, False], f"growth rates at B, A: {g.growth_rate}"


@pytest.mark.slow
def test_upper_boundary_converges_with_4_axial_1_torsional_modes():
    """Tolerances: the measured changes are -0.11 % (4+1 -> 5+1) and +0.87 % (4+1 -> 4+2);
    the paper's Fig. 3 cannot resolve better than about 1 kN (~2 %), so 0.5 % for one more
    axial mode and 2 % for a second torsional mode is "converged" at the paper's precision
    while still catching a real lack of convergence."""
    scan = np.linspace(40e3, 50e3, 6)
    w = {m: upper(DEFAULTS.replace(**{"modes.n_axial": m[0], "modes.n_torsional": m[1]}), 20.0, scan)
         for m in [(3, 1), (4, 1), (5, 1), (4, 2)]}
    d51, d42, d34 = rel(w[4, 1], w[5, 1]), rel(w[4, 1], w[4, 2]), rel(w[3, 1], w[4, 1])
    msg = (f"model at 20 rad/s: 3+1 {kn(w[3, 1])}, 4+1 {kn(w[4, 1])}, 5+1 {kn(w[5, 1])}, "
           f"4+2 {kn(w[4, 2])}; 3->4 axial {d34:+.3%}, 4->5 axial {d51:+.3%}, 1->2 torsional {d42:+.3%}")
    assert abs(d51) < 0.005 and abs(d34) < 0.005, msg
    assert abs(d42) < 0.02, msg


@pytest.mark.slow
def test_low_speed_boundary_does_not_converge_in_axial_modes():
    """Contradiction: the paper's 15 rad/s vertical line is reproduced with 4 axial modes
    (by the calibration of damping.axial_ratio) but it is not converged: with 5 axial modes
    it moves by more than 1 rad/s (an axial instability fed by the highest retained mode)."""
    lo = {n: low(DEFAULTS.replace(**{"modes.n_axial": n})) for n in (3, 4, 5)}
    msg = f"model: low-speed boundary at 30 kN, 3/4/5 axial modes: {lo}"
    assert 15.0 < lo[4] < 16.0, msg
    assert abs(lo[5] - lo[4]) > 0.5 and abs(lo[3] - lo[4]) > 0.5, msg


# ---- Figs. 6-8 -----------------------------------------------------------------------
def test_mud_free_limit_kf_to_zero_approaches_the_no_mud_chart():
    ref = upper(REF11.replace(**NO_MUD))
    kfs = [1.99, 1.0, 0.5, 0.25, 0.1, 0.0]
    diff = [abs(upper(REF11.replace(**{"mud.k_f": k})) - ref) for k in kfs]
    msg = f"model: ref {kn(ref)}; |boundary - ref| for k_f {kfs}: {[kn(d) for d in diff]}"
    assert np.all(np.diff(diff) < 0), msg
    assert diff[-1] < 1e-4 * ref, msg                 # Fig. 7: k_f = 0 matches the ref model
    both0 = upper(REF11.replace(**{"mud.k_f": 0.0, "mud.n_f": 0.0}))
    assert abs(both0 - ref) < 1e-4 * ref, f"k_f = n_f = 0: {kn(both0)} vs ref {kn(ref)}"


def test_no_mud_at_calibrated_defaults_has_no_stable_point():
    """Why the ref model needs its own damping: the friction slope beats xi_t = 0.0015."""
    nomud = D11.replace(**NO_MUD)
    om, wb = np.meshgrid([16.0, 20.0, 30.0, 40.0], np.linspace(10e3, 100e3, 10))
    g = evaluate_points(nomud, om.ravel(), wb.ravel())
    assert not g.stable.any(), f"stable points without mud: {g.stable.sum()}"


def test_mud_enlarges_the_stable_region_and_keeps_the_vertical_boundary():
    """Fig. 8 (ref setting, 1+1 modes)."""
    with_mud, without = upper(REF11), upper(REF11.replace(**NO_MUD))
    assert with_mud > 1.5 * without, f"model at 20 rad/s: mud {kn(with_mud)}, no mud {kn(without)}"
    lm, ln = low(REF11), low(REF11.replace(**NO_MUD))
    assert abs(lm - ln) < 0.2 and 15.0 < lm < 16.5, \
        f"model: low-speed boundary at 30 kN with mud {lm:.3f}, without {ln:.3f} rad/s"


# ---- Fig. 9 --------------------------------------------------------------------------
def test_diameters_table3():
    def case(dc, dp):
        return D11.replace(**{"geometry.collar_outer_diameter": dc, "geometry.pipe_outer_diameter": dp})
    u = {c: upper(case(*d)) for c, d in {1: (0.1524, 0.127), 2: (0.1524, 0.147),
                                         3: (0.1724, 0.127), 4: (0.1724, 0.147)}.items()}
    msg = f"model: W0 boundary at 20 rad/s per Table 3 case: { {c: kn(v) for c, v in u.items()} }"
    assert u[2] < u[1] and u[4] < u[3], msg          # thicker pipe: less stable
    assert u[3] > u[1] and u[4] > u[2], msg          # thicker collar: more stable


# ---- Fig. 10 -------------------------------------------------------------------------
def test_yield_stress_matters_little():
    for om in (20.0, 40.0):
        a = upper(D11.replace(**{"mud.tau_y": 3.0}), om)
        b = upper(D11.replace(**{"mud.tau_y": 7.0}), om)
        assert abs(rel(a, b)) < 0.01, f"model at {om} rad/s: tau_y 3 Pa {kn(a)}, 7 Pa {kn(b)}"


# ---- Figs. 11-12 ---------------------------------------------------------------------
def test_larger_kf_enlarges_the_stable_region():
    for om in (20.0, 40.0):
        u = [upper(D11.replace(**{"mud.k_f": k}), om) for k in (1.0, 2.0, 3.0, 4.0, 5.0)]
        assert np.all(np.diff(u) > 0), f"model at {om} rad/s, k_f 1..5: {[kn(x) for x in u]}"


def test_kf_barely_moves_the_vertical_boundary():
    """The conclusions say higher k_f moves the vertical boundary left: the model moves it
    left, but only by hundredths of a rad/s (it is an axial instability)."""
    lo = [low(D11.replace(**{"mud.k_f": k})) for k in (2.0, 3.0, 4.0, 5.0)]
    msg = f"model: low-speed boundary at 30 kN for k_f 2..5: {np.round(lo, 4)} rad/s"
    assert np.all(np.diff(lo) < 0), msg
    assert lo[0] - lo[-1] < 0.2, msg


def test_larger_nf_enlarges_the_stable_region():
    scan = np.geomspace(8e3, 400e3, 40)
    u = [upper(D11.replace(**{"mud.n_f": n}), 40.0, scan) for n in (0.25, 0.5, 0.75, 1.0)]
    msg = f"model at 40 rad/s, n_f 0.25/0.5/0.75/1: {[kn(x) for x in u]}"
    assert np.all(np.diff(u) > 0), msg
    assert u[3] - u[1] > u[1] - u[0], msg            # more pronounced from 0.5 to 1


def test_nf_half_makes_the_upper_boundary_fall_with_omega():
    u = [upper(D11, om) for om in (20.0, 30.0, 40.0)]
    assert np.all(np.diff(u) < 0), f"model, n_f = 0.5: {[kn(x) for x in u]} at 20/30/40 rad/s"


# ---- Fig. 13 -------------------------------------------------------------------------
def test_axial_mud_barely_moves_the_w0_boundary():
    """5 %: measured -2.3 % (defaults) and -2.4 % (ref) -- small next to the > +100 % of the
    torsional mud, and of the wrong sign for 'damping': axial mud slightly destabilises."""
    both, tor_only = upper(D11), upper(D11.replace(**{"mud.on_axial": False}))
    ax_only, none = upper(REF11.replace(**{"mud.on_torsional": False})), upper(REF11.replace(**NO_MUD))
    msg = (f"model at 20 rad/s: defaults both {kn(both)} vs torsional only {kn(tor_only)} "
           f"({rel(tor_only, both):+.2%}); ref axial only {kn(ax_only)} vs no mud {kn(none)} "
           f"({rel(none, ax_only):+.2%})")
    assert abs(rel(tor_only, both)) < 0.05, msg
    assert abs(rel(none, ax_only)) < 0.05, msg


def test_torsional_mud_enlarges_the_stable_region():
    tor, none = upper(REF11.replace(**{"mud.on_axial": False})), upper(REF11.replace(**NO_MUD))
    assert tor > 1.5 * none, f"model (ref) at 20 rad/s: torsional mud {kn(tor)}, none {kn(none)}"
    tor_d = upper(D11.replace(**{"mud.on_axial": False}))
    ax_d = upper(D11.replace(**{"mud.on_torsional": False}))
    assert np.isfinite(tor_d) and np.isnan(ax_d), \
        f"model (defaults): torsional only {kn(tor_d)}, axial only {ax_d} (no stable point)"
