"""Tests of the bit-history ring buffer and the state-dependent delay search."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from drillstring.delay_buffer import (
    CAPACITY_EXTRA_SAMPLES,
    MAX_GROWTH_FACTOR,
    DelayBuffer,
    DelayHistoryError,
    buffer_allocate,
    buffer_capacity,
    buffer_find_delay,
    buffer_grow,
    buffer_interpolate,
    buffer_next_capacity,
    buffer_push,
    buffer_push_would_drop,
    longest_delay,
)

GAP3 = 2.0 * math.pi / 3.0
HYPO = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------
# naive references (plain numpy on plain lists of samples)
# ---------------------------------------------------------------------------------------
def ref_hermite(p0, m0, p1, m1, h, x):
    x2 = x * x
    x3 = x2 * x
    return ((2 * x3 - 3 * x2 + 1) * p0 + (x3 - 2 * x2 + x) * h * m0
            + (-2 * x3 + 3 * x2) * p1 + (x3 - x2) * h * m1)


def ref_eval(ts, ps, ms, t):
    """Hermite interpolant of the nodes (ts, ps, ms) at a time t inside [ts[0], ts[-1]]."""
    ts, ps, ms = map(np.asarray, (ts, ps, ms))
    k = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2))
    h = ts[k + 1] - ts[k]
    return ref_hermite(ps[k], ms[k], ps[k + 1], ms[k + 1], h, (t - ts[k]) / h)


def ref_dense(ts, ps, ms, per_segment=64):
    """Dense sampling (times, values) of the Hermite interpolant, segment interiors + nodes."""
    ts, ps, ms = map(np.asarray, (ts, ps, ms))
    x = np.linspace(0.0, 1.0, per_segment + 1)[None, :]
    h = np.diff(ts)[:, None]
    vals = ref_hermite(ps[:-1, None], ms[:-1, None], ps[1:, None], ms[1:, None], h, x)
    times = ts[:-1, None] + x * h
    return times.ravel(), vals.ravel()


def ref_latest_crossing(ts, ps, ms, target):
    """Exact latest time where the interpolant equals ``target`` (roots of each cubic)."""
    ts, ps, ms = map(np.asarray, (ts, ps, ms))
    for k in range(len(ts) - 2, -1, -1):
        h = ts[k + 1] - ts[k]
        p0, p1, m0, m1 = ps[k], ps[k + 1], ms[k] * h, ms[k + 1] * h
        coeffs = [2 * p0 - 2 * p1 + m0 + m1, -3 * p0 + 3 * p1 - 2 * m0 - m1, m0, p0 - target]
        roots = np.roots(coeffs)
        real = roots[np.abs(roots.imag) < 1e-6].real
        real = real[(real >= -1e-9) & (real <= 1 + 1e-9)]
        if real.size:
            return ts[k] + h * min(max(real.max(), 0.0), 1.0)
    return None


def fill(buf, ts, vals):
    for t, v in zip(ts, vals):
        buf.push(t, *v)


def linear_history(n, h=1e-3, w=20.0, vel=0.01, t0=0.0):
    ts = t0 + h * np.arange(n)
    vals = np.column_stack([w * ts, np.full(n, w), vel * ts, np.full(n, vel)])
    return ts, vals


def raw_find(buf, t_now, state_now, gap):
    out = np.empty(4)
    status = buffer_find_delay(buf.times, buf.values, buf.meta, t_now, *state_now, gap, out)
    return status, out


# ---------------------------------------------------------------------------------------
# exact cases
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_blades", [1, 3, 5])
@pytest.mark.parametrize("w", [5.0, 20.0])
def test_constant_rotation_exact_delay(n_blades, w):
    h, vel = 1e-3, 0.013
    gap = 2 * math.pi / n_blades
    tau_exact = gap / w
    ts, vals = linear_history(int(tau_exact / h) + 400, h, w, vel)
    buf = DelayBuffer(buffer_capacity(tau_exact, h) + 400)
    fill(buf, ts, vals)
    for t_now in (ts[-1], ts[-1] + 0.25 * h, ts[-1] + h, ts[-30]):
        if t_now < ts[-1]:  # a shorter history: rebuild up to t_now
            sub = DelayBuffer(buf.capacity)
            fill(sub, ts[ts <= t_now], vals[ts <= t_now])
            tau, pos = sub.find_delay(t_now, w * t_now, w, vel * t_now, vel, gap)
        else:
            tau, pos = buf.find_delay(t_now, w * t_now, w, vel * t_now, vel, gap)
        assert tau == pytest.approx(tau_exact, abs=1e-12)
        assert pos == pytest.approx(vel * (t_now - tau_exact), abs=1e-14)


def test_cubic_motion_reproduced_exactly():
    rng = np.random.default_rng(1)
    ts = np.cumsum(rng.uniform(0.5e-3, 2e-3, 600))

    def phi(t):
        return 20 * t + 3 * t**2 + 0.5 * t**3

    def dphi(t):
        return 20 + 6 * t + 1.5 * t**2

    def u(t):
        return 0.01 * t + 0.002 * t**2 - 0.0003 * t**3

    def du(t):
        return 0.01 + 0.004 * t - 0.0009 * t**2

    buf = DelayBuffer(700)
    for t in ts[:-1]:
        buf.push(t, phi(t), dphi(t), u(t), du(t))
    # interpolation reproduces the cubic between samples and samples exactly at samples
    for tq in np.linspace(ts[0], ts[-2], 57):
        a, _, p, _ = buf.interpolate(tq)
        assert a == pytest.approx(phi(tq), abs=1e-12)
        assert p == pytest.approx(u(tq), abs=1e-15)
    got = buf.interpolate(ts[100])
    assert got == (phi(ts[100]), dphi(ts[100]), u(ts[100]), du(ts[100]))
    # the delay, with the current state a virtual sample ahead of the newest one
    t_now = ts[-1]
    for gap in (GAP3, 2 * math.pi / 5, 0.3):
        target = phi(t_now) - gap
        s_exact = brentq(lambda s: phi(s) - target, ts[0], t_now, xtol=1e-15, rtol=1e-15)
        tau, pos = buf.find_delay(t_now, phi(t_now), dphi(t_now), u(t_now), du(t_now), gap)
        assert tau == pytest.approx(t_now - s_exact, abs=1e-11)
        assert pos == pytest.approx(u(s_exact), abs=1e-13)


def test_interpolate_rates_linear_and_limits():
    buf = DelayBuffer(8)
    buf.push(0.0, 0.0, 1.0, 5.0, -1.0)
    buf.push(1.0, 1.0, 3.0, 4.0, 1.0)
    a, w, p, v = buf.interpolate(0.25)
    assert w == pytest.approx(1.5) and v == pytest.approx(-0.5)
    assert buf.interpolate(1.0) == (1.0, 3.0, 4.0, 1.0)
    assert buf.interpolate(0.0) == (0.0, 1.0, 5.0, -1.0)
    out = np.empty(4)
    assert buffer_interpolate(buf.times, buf.values, buf.meta, -1e-9, out) == 1
    assert buffer_interpolate(buf.times, buf.values, buf.meta, 1.0 + 1e-9, out) == 2
    with pytest.raises(DelayHistoryError):
        buf.interpolate(-0.1)
    with pytest.raises(ValueError):
        buf.interpolate(1.5)
    with pytest.raises(DelayHistoryError):
        DelayBuffer(4).interpolate(0.0)


def test_stick_phase_tau_grows_with_slope_one():
    h, w, gap = 1e-3, 20.0, GAP3
    t_stick, t_slip = 1.0, 4.0
    ts = h * np.arange(-200, int(5.0 / h) + 1)  # with a pre-history of steady rotation

    def phi(t):
        if t < t_stick:
            return w * t
        if t <= t_slip:
            return w * t_stick
        return w * t_stick + w * (t - t_slip)

    def rate(t):
        return w if (t < t_stick or t > t_slip) else 0.0

    buf = DelayBuffer(buffer_capacity(t_slip - t_stick + 0.2, h))
    s_fixed = t_stick - gap / w
    stick_t, stick_tau = [], []
    for t in ts:
        buf.push(t, phi(t), rate(t), 0.001 * phi(t), 0.001 * rate(t))
        if t < 0.0:
            continue
        for t_now in (t, t + 0.5 * h):  # stage at the sample and half a step ahead
            a_now = phi(t_now)
            tau, pos = buf.find_delay(t_now, a_now, rate(t_now), 0.001 * a_now,
                                      0.001 * rate(t_now), gap)
            if t_stick + 0.01 < t_now < t_slip:
                assert tau == pytest.approx(t_now - s_fixed, abs=1e-11)
                assert pos == pytest.approx(0.001 * w * s_fixed, abs=1e-14)
                stick_t.append(t_now)
                stick_tau.append(tau)
            elif t_slip < t_now < t_slip + gap / w - 2 * h:
                # moving again but the target is still below the stick angle: the crossing
                # is before the stick, tau = (t_slip - t_stick) + gap/w stays constant
                assert tau == pytest.approx(t_slip - t_stick + gap / w, abs=1e-11)
            elif t_now > t_slip + gap / w + 2 * h:
                assert tau == pytest.approx(gap / w, abs=1e-11)
    slope = np.diff(stick_tau) / np.diff(stick_t)
    assert len(stick_t) > 5000
    np.testing.assert_allclose(slope, 1.0, atol=1e-7)


@pytest.mark.parametrize("back_speed, back_time", [(-5.0, 0.2), (-10.0, 0.3)])
def test_back_rotation_latest_crossing(back_speed, back_time):
    h, w, gap = 1e-3, 20.0, GAP3
    t1, t2 = 1.0, 1.0 + back_time
    a2 = w * t1 + back_speed * back_time

    def phi(t):
        if t <= t1:
            return w * t
        if t <= t2:
            return w * t1 + back_speed * (t - t1)
        return a2 + w * (t - t2)

    def rate(t):
        if t < t1:
            return w
        if t < t2:
            return back_speed
        return w

    ts = h * np.arange(int(1.8 / h) + 1)
    vals = np.array([[phi(t), rate(t), 0.01 * phi(t), 0.01 * rate(t)] for t in ts])
    buf = DelayBuffer(2000)
    for i, t in enumerate(ts):
        buf.push(t, *vals[i])
        if t < 0.2 or i % 7:
            continue
        tau, pos = buf.find_delay(t, *vals[i], gap)
        s_ref = ref_latest_crossing(ts[: i + 1], vals[: i + 1, 0], vals[: i + 1, 1],
                                    vals[i, 0] - gap)
        assert t - tau == pytest.approx(s_ref, abs=1e-9)
        assert pos == pytest.approx(ref_eval(ts[: i + 1], vals[: i + 1, 2], vals[: i + 1, 3],
                                             t - tau), abs=1e-12)
    # analytic points, away from the kinks (linear motion there: exact)
    check = DelayBuffer(2000)
    for t_now in (t2 + 0.11, t2 + 0.13, t1 + 0.05, t2 + 0.05):
        check.set_state({"times": ts[ts < t_now], "values": vals[ts < t_now]})
        target = phi(t_now) - gap
        if t_now > t2 and target > a2:  # latest crossing: rising after the minimum
            s_exact = t2 + (target - a2) / w
        else:  # the back-rotation stayed above the target: crossing before it
            s_exact = target / w
        tau, _ = check.find_delay(t_now, phi(t_now), rate(t_now), 0.01 * phi(t_now),
                                  0.01 * rate(t_now), gap)
        assert t_now - tau == pytest.approx(s_exact, abs=1e-11)
        # there is an earlier crossing too whenever the later one is after the minimum
        if t_now > t2 and target > a2:
            assert target / w < t_now - tau


def test_non_monotone_segment_interior_dip():
    # both ends of the newest segment are above the target but the cubic dips below it
    buf = DelayBuffer(4)
    buf.push(0.0, 0.0, 0.0, 0.0, 0.0)
    buf.push(0.1, 1.0, 0.0, 0.5, 0.0)
    # segment [0.1, 0.2]: p(x) = 1 + 4 (x^3 - x^2), minimum 1 - 16/27 at x = 2/3
    status, out = raw_find(buf, 0.2, (1.0, 40.0, 0.5, 0.0), 0.4)
    assert status == 0
    x = brentq(lambda x: 1 + 4 * (x**3 - x**2) - 0.6, 2 / 3, 1.0, xtol=1e-15)
    assert 0.2 - out[0] == pytest.approx(0.1 + 0.1 * x, abs=1e-14)
    assert out[2] == pytest.approx(0.6, abs=1e-12)
    assert out[3] == 1.0  # left node: logical sample 1, the segment to the virtual sample
    # an S-shaped cubic with three roots in one segment: the latest one
    buf = DelayBuffer(4)
    buf.push(0.0, 0.0, 8.0, 0.0, 0.0)
    status, out = raw_find(buf, 1.0, (1.0, 8.0, 0.0, 0.0), 0.5)
    poly = np.array([14.0, -21.0, 8.0, -0.5])  # p(x) - 0.5 with h = 1, m0 = m1 = 8
    assert np.sum(np.isreal(np.roots(poly))) == 3
    x = brentq(lambda x: np.polyval(poly, x), 0.75, 1.0, xtol=1e-15)
    assert status == 0
    assert 1.0 - out[0] == pytest.approx(x, abs=1e-14)


def test_virtual_sample_matches_pushed_sample():
    ts, vals = linear_history(300)
    vals[:, 0] += 0.3 * np.sin(7 * ts)
    vals[:, 1] += 2.1 * np.cos(7 * ts)
    ahead = DelayBuffer(400)
    fill(ahead, ts[:-1], vals[:-1])
    pushed = DelayBuffer(400)
    fill(pushed, ts, vals)
    s1, o1 = raw_find(ahead, ts[-1], vals[-1], GAP3)
    s2, o2 = raw_find(pushed, ts[-1], vals[-1], GAP3)
    assert s1 == s2 == 0
    assert np.array_equal(o1[:3], o2[:3])


# ---------------------------------------------------------------------------------------
# ring, growth, status codes, sizing
# ---------------------------------------------------------------------------------------
def test_ring_wraparound_and_grow():
    h, w, vel = 1e-3, 20.0, 0.01
    ts, vals = linear_history(200, h, w, vel)
    buf = DelayBuffer(50)
    fill(buf, ts, vals)
    assert len(buf) == 50 and buf.capacity == 50
    assert buf.span == pytest.approx(49 * h, abs=1e-15)
    state = buf.get_state()
    np.testing.assert_array_equal(state["times"], ts[-50:])
    np.testing.assert_array_equal(state["values"], vals[-50:])
    tq = ts[160] + 0.3 * h
    a, wq, p, v = buf.interpolate(tq)
    assert (a, wq, p, v) == pytest.approx((w * tq, w, vel * tq, vel), abs=1e-12)
    assert buf.interpolate(ts[150]) == tuple(vals[150])
    with pytest.raises(DelayHistoryError):
        buf.interpolate(ts[149])
    out = np.empty(4)
    assert buffer_interpolate(buf.times, buf.values, buf.meta, ts[100], out) == 1
    # a delay longer than the span: history too short
    t_now = ts[-1]
    now = (w * t_now, w, vel * t_now, vel)
    with pytest.raises(DelayHistoryError, match="outlasts the buffer"):
        buf.find_delay(t_now, *now, w * 0.1)
    assert raw_find(buf, t_now, now, w * 0.1)[0] == 1
    tau, pos = buf.find_delay(t_now, *now, w * 0.03)
    assert tau == pytest.approx(0.03, abs=1e-12)
    before = raw_find(buf, t_now, now, w * 0.03)[1]
    # growth keeps every sample, in order, and the same answers bit for bit
    buf.grow(120)
    assert buf.capacity == 120 and len(buf) == 50
    st2 = buf.get_state()
    np.testing.assert_array_equal(st2["times"], state["times"])
    np.testing.assert_array_equal(st2["values"], state["values"])
    assert np.array_equal(raw_find(buf, t_now, now, w * 0.03)[1], before)
    ts2, vals2 = linear_history(270, h, w, vel)
    fill(buf, ts2[200:], vals2[200:])
    assert len(buf) == 120 and buf.oldest_time == ts[150]
    t_now = ts2[-1]
    tau, _ = buf.find_delay(t_now, w * t_now, w, vel * t_now, vel, w * 0.1)
    assert tau == pytest.approx(0.1, abs=1e-12)
    with pytest.raises(ValueError):
        buf.grow(100)


def test_kernel_grow_order_and_errors():
    times, values, meta = buffer_allocate(5)
    for k in range(8):  # wraps: holds samples 3..7, head at 3
        assert buffer_push(times, values, meta, float(k), k, 1.0, 2.0 * k, 2.0) == 0
    assert list(meta) == [3, 5]
    t2, v2, m2 = buffer_grow(times, values, meta, 9)
    np.testing.assert_array_equal(t2[:5], [3.0, 4.0, 5.0, 6.0, 7.0])
    np.testing.assert_array_equal(v2[:5, 2], [6.0, 8.0, 10.0, 12.0, 14.0])
    assert list(m2) == [5, 5] and t2.shape == (9,) and v2.shape == (9, 4)
    t3, _, m3 = buffer_grow(times, values, meta, 5)
    assert list(m3) == [0, 5] and list(t3) == [3.0, 4.0, 5.0, 6.0, 7.0]
    with pytest.raises(ValueError):
        buffer_grow(times, values, meta, 4)


def test_status_codes():
    times, values, meta = buffer_allocate(6)
    out = np.empty(4)
    assert buffer_find_delay(times, values, meta, 0.0, 1.0, 1.0, 0.0, 0.0, 0.5, out) == 1
    assert buffer_interpolate(times, values, meta, 0.0, out) == 1
    assert buffer_push(times, values, meta, 0.0, 0.0, 1.0, 0.0, 0.0) == 0
    assert buffer_push(times, values, meta, 0.0, 0.0, 1.0, 0.0, 0.0) == 1
    assert buffer_push(times, values, meta, -1.0, 0.0, 1.0, 0.0, 0.0) == 1
    assert buffer_push(times, values, meta, np.nan, 0.0, 1.0, 0.0, 0.0) == 1
    assert buffer_push(times, values, meta, 1.0, 1.0, 1.0, 0.0, 0.0) == 0
    assert list(meta) == [2, 2]
    # one sample + the virtual one replacing it: no segment
    t1, v1, m1 = buffer_allocate(3)
    buffer_push(t1, v1, m1, 0.0, 0.0, 1.0, 0.0, 0.0)
    assert buffer_find_delay(t1, v1, m1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, out) == 1
    assert np.isnan(out[0]) and out[3] == -1.0
    assert buffer_find_delay(t1, v1, m1, 1.0, 1.0, 1.0, 0.0, 0.0, 0.5, out) == 0
    assert out[0] == pytest.approx(0.5, abs=1e-15)
    assert buffer_find_delay(times, values, meta, 0.5, 1.0, 1.0, 0.0, 0.0, 0.5, out) == 2
    assert buffer_find_delay(times, values, meta, 2.0, 2.0, 1.0, 0.0, 0.0, 0.0, out) == 3
    assert buffer_find_delay(times, values, meta, 2.0, 2.0, 1.0, 0.0, 0.0, -1.0, out) == 3
    assert buffer_find_delay(times, values, meta, 2.0, 2.0, 1.0, 0.0, 0.0, np.nan, out) == 3
    buf = DelayBuffer(6)
    buf.push(0.0, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="strictly after"):
        buf.push(0.0, 0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="angle_gap"):
        buf.find_delay(1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="before the newest"):
        buf.find_delay(-1.0, 1.0, 1.0, 0.0, 0.0, 0.5)
    with pytest.raises(DelayHistoryError):
        buf.find_delay(1.0, 1.0, 1.0, 0.0, 0.0, 1.5)
    assert issubclass(DelayHistoryError, RuntimeError)
    with pytest.raises(ValueError):
        DelayBuffer(1)


def test_capacity_helpers():
    h = 1e-3
    assert buffer_capacity(0.08, h) == math.ceil(1.125 * 0.08 / h) + CAPACITY_EXTRA_SAMPLES
    for d in (1e-3, 0.08, 0.5, 3.7, 12.0):
        for step in (1e-4, 1e-3, 2.5e-3):
            cap = buffer_capacity(d, step)
            assert longest_delay(cap, step) >= 1.125 * d
            assert DelayBuffer(cap).longest_delay(step) == longest_delay(cap, step)
    assert longest_delay(101, 1e-3) == pytest.approx(0.1)
    for bad in ((0.0, h), (-1.0, h), (0.1, 0.0), (np.nan, h), (np.inf, h)):
        with pytest.raises(ValueError):
            buffer_capacity(*bad)
    assert buffer_next_capacity(100, 100) == 200
    assert buffer_next_capacity(800, 100) == 1600
    assert buffer_next_capacity(1600, 100) == -1
    assert MAX_GROWTH_FACTOR == 16
    assert DelayBuffer.for_delay(0.08, h).capacity == buffer_capacity(0.08, h)
    # the capacity really holds a delay of max_delay (full ring, stage at the newest sample)
    d, w = 0.08, 20.0
    buf = DelayBuffer.for_delay(d, h)
    ts, vals = linear_history(3 * buf.capacity, h, w)
    fill(buf, ts, vals)
    tau, _ = buf.find_delay(ts[-1], *vals[-1], w * d * 1.125)
    assert tau == pytest.approx(1.125 * d, abs=1e-12)


def test_push_would_drop():
    ts, vals = linear_history(10)
    buf = DelayBuffer(5)
    fill(buf, ts[:4], vals[:4])
    assert not buf.would_drop(ts[0])  # not full yet
    buf.push(ts[4], *vals[4])
    assert buf.would_drop(ts[0])      # next push keeps ts[1..]: nothing at or before ts[0]
    assert not buf.would_drop(ts[1])
    assert buffer_push_would_drop(buf.times, buf.meta, ts[0] + 1e-4)
    assert not buffer_push_would_drop(buf.times, buf.meta, ts[1] + 1e-4)


def test_set_state_validation_and_grow():
    ts, vals = linear_history(30)
    small = DelayBuffer(10)
    small.set_state({"times": ts, "values": vals})
    assert small.capacity == 30 and len(small) == 30
    np.testing.assert_array_equal(small.get_state()["times"], ts)
    with pytest.raises(ValueError):
        small.set_state({"times": ts[::-1], "values": vals})
    with pytest.raises(ValueError):
        small.set_state({"times": ts, "values": vals[:, :3]})
    small.set_state({"times": ts[:0], "values": vals[:0]})
    assert len(small) == 0 and small.span == 0.0
    small.set_state({"times": ts[:5], "values": vals[:5], "capacity": 64})
    assert small.capacity == 64 and len(small) == 5


# ---------------------------------------------------------------------------------------
# properties
# ---------------------------------------------------------------------------------------
_increment = st.one_of(st.floats(0.0, 0.05), st.floats(0.0, 0.05), st.floats(0.0, 0.05),
                       st.just(0.0), st.floats(-0.01, 0.0))


@st.composite
def histories(draw):
    n = draw(st.integers(3, 160))
    dts = draw(st.lists(st.floats(1e-4, 2e-3), min_size=n - 1, max_size=n - 1))
    dphis = draw(st.lists(_increment, min_size=n - 1, max_size=n - 1))
    dus = draw(st.lists(st.floats(-1e-4, 1e-4), min_size=n - 1, max_size=n - 1))
    t0 = draw(st.floats(-5.0, 500.0))
    a0 = draw(st.floats(-100.0, 100.0))
    ts = t0 + np.concatenate([[0.0], np.cumsum(dts)])
    ok = np.diff(ts) > 0
    ts = np.concatenate([[ts[0]], ts[1:][ok]])
    if len(ts) < 3:
        ts = t0 + 1e-3 * np.arange(3)
    m = len(ts)
    phi = a0 + np.concatenate([[0.0], np.cumsum(dphis)])[:m]
    u = np.concatenate([[0.0], np.cumsum(dus)])[:m]
    rate_mode = draw(st.sampled_from(["gradient", "noisy", "zero"]))
    rates = np.gradient(phi, ts)
    if rate_mode == "noisy":
        mult = draw(st.lists(st.floats(0.0, 2.5), min_size=m, max_size=m))
        rates = rates * np.array(mult)
    elif rate_mode == "zero":
        rates = np.zeros(m)
    vals = np.column_stack([phi, rates, u, np.gradient(u, ts)])
    return ts, vals


@HYPO
@given(hist=histories(), gap=st.floats(1e-6, 3.0), ahead=st.booleans(),
       cap_frac=st.floats(0.3, 1.5))
def test_property_latest_crossing(hist, gap, ahead, cap_frac):
    ts, vals = hist
    n = len(ts)
    cap = max(2, int(cap_frac * n))
    buf = DelayBuffer(cap)
    n_push = n - 1 if ahead else n
    fill(buf, ts[:n_push], vals[:n_push])
    t_now, now = ts[-1], vals[-1]
    status, out = raw_find(buf, t_now, now, gap)
    # the nodes the kernel sees: the stored samples, plus the virtual one when ahead
    start = max(0, n_push - cap)
    T, V = ts[start:], vals[start:]
    target = now[0] - gap
    dense_t, dense_v = ref_dense(T, V[:, 0], V[:, 1])
    if status == 1:
        assert np.all(V[:, 0] > target)
        assert np.all(dense_v > target - 1e-12)
        with pytest.raises(DelayHistoryError):
            buf.find_delay(t_now, *now, gap)
        return
    assert status == 0
    tau = out[0]
    s = t_now - tau
    assert T[0] <= s <= t_now and tau >= 0.0
    # s is a crossing ...
    assert abs(ref_eval(T, V[:, 0], V[:, 1], s) - target) <= 1e-9
    assert abs(out[2] - target) <= 1e-9
    assert out[1] == pytest.approx(ref_eval(T, V[:, 2], V[:, 3], s), abs=1e-12)
    # ... and the latest one: nothing later reaches the target (samples, dense interpolant)
    assert np.all(V[T > s, 0] > target)
    assert np.all(dense_v[dense_t > s] > target - 1e-9)
    k = int(out[3])
    assert T[k] <= s <= T[k + 1]
    if not ahead:  # and identical through the Python wrapper
        assert buf.find_delay(t_now, *now, gap) == (out[0], out[1])


@HYPO
@given(hist=histories(), gaps=st.lists(st.floats(1e-3, 2.0), min_size=1, max_size=4),
       cap_frac=st.floats(0.3, 1.2), other_cap=st.integers(2, 400),
       fracs=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4))
def test_property_state_round_trip_bitwise(hist, gaps, cap_frac, other_cap, fracs):
    ts, vals = hist
    cap = max(2, int(cap_frac * len(ts)))
    buf = DelayBuffer(cap)
    fill(buf, ts, vals)
    state = buf.get_state()
    start = max(0, len(ts) - cap)
    np.testing.assert_array_equal(state["times"], ts[start:])
    np.testing.assert_array_equal(state["values"], vals[start:])
    other = DelayBuffer(other_cap)
    other.set_state(state)
    assert len(other) == len(buf) and other.capacity == max(other_cap, len(buf))

    def answers(b):
        res = []
        t_now = ts[-1] + 3e-4
        now = vals[-1] + np.array([1e-3, 0.0, 0.0, 0.0])
        for gap in gaps:
            status, out = raw_find(b, t_now, now, gap)
            res.append((status, out.tobytes()))
        for f in fracs:
            tq = state["times"][0] + f * (state["times"][-1] - state["times"][0])
            o = np.zeros(4)
            res.append((buffer_interpolate(b.times, b.values, b.meta, tq, o), o.tobytes()))
        return res

    assert answers(buf) == answers(other)
    again = other.get_state()
    assert again["times"].tobytes() == state["times"].tobytes()
    assert again["values"].tobytes() == state["values"].tobytes()


def test_against_a_plain_list_and_np_interp():
    """A smooth, monotone bit trajectory kept in a plain list: the delay and the delayed
    position from np.interp (linear, O(h^2)) agree with the Hermite buffer (O(h^4))."""
    h, gap = 1e-3, 2 * np.pi / 4
    angle = lambda t: 20.0 * t + 0.5 * np.sin(3.0 * t)      # noqa: E731
    rate = lambda t: 20.0 + 1.5 * np.cos(3.0 * t)           # noqa: E731
    pos = lambda t: 0.03 * t + 1e-3 * np.sin(5.0 * t)       # noqa: E731
    vel = lambda t: 0.03 + 5e-3 * np.cos(5.0 * t)           # noqa: E731
    buf = DelayBuffer(3000)
    samples = []                                           # the plain list
    queries = set(np.random.default_rng(3).integers(500, 2000, 25).tolist())
    checked = 0
    for k in range(2000):
        t = k * h
        samples.append((t, angle(t), pos(t)))
        buf.push(t, angle(t), rate(t), pos(t), vel(t))
        if k not in queries:
            continue
        ts, angles, positions = (np.array(c) for c in zip(*samples))
        t_now = t + 0.4 * h                                # a stage time ahead of the newest sample
        tau, delayed = buf.find_delay(t_now, angle(t_now), rate(t_now), pos(t_now), vel(t_now), gap)
        s_naive = np.interp(angle(t_now) - gap, angles, ts)     # angle increases: invert it
        assert abs((t_now - tau) - s_naive) < 1e-7
        assert abs(delayed - np.interp(s_naive, ts, positions)) < 1e-8
        # and against the exact trajectory (the buffer is the more accurate one)
        assert abs(angle(t_now - tau) - (angle(t_now) - gap)) < 1e-9
        checked += 1
    assert checked == len(queries)
