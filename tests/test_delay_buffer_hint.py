"""The hinted delay search returns bitwise what the plain backward scan returns."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from drillstring.delay_buffer import (buffer_allocate, buffer_find_delay, buffer_find_delay_hinted,
                                      buffer_grow, buffer_push_counted, hint_allocate)

GAP = 2 * np.pi / 4


def _compare(times, values, meta, hint, t, angle, rate, pos, vel):
    plain, hinted = np.zeros(4), np.zeros(4)
    s1 = buffer_find_delay(times, values, meta, t, angle, rate, pos, vel, GAP, plain)
    s2 = buffer_find_delay_hinted(times, values, meta, hint, t, angle, rate, pos, vel, GAP, hinted)
    assert s1 == s2
    if s1 == 0:
        assert plain.tobytes() == hinted.tobytes(), (plain, hinted)
    return s1


# motion phases: (duration in steps, mean speed rad/s); stick = 0, back-rotation < 0
phase = st.tuples(st.integers(1, 400), st.sampled_from([20.0, 5.0, 0.0, 0.0, 1e-3, -0.5, 40.0]))


@settings(max_examples=120, deadline=None)
@given(phases=st.lists(phase, min_size=1, max_size=8), capacity=st.sampled_from([300, 2000]),
       grow_at=st.integers(0, 3000), stage=st.sampled_from([0.0, 0.5, 1.0]))
def test_hinted_search_equals_plain_search(phases, capacity, grow_at, stage):
    h = 1e-3
    times, values, meta = buffer_allocate(capacity)
    hint = hint_allocate(0)
    t, angle, pos = -0.5, -10.0, 0.0
    for _ in range(500):   # steady history
        angle += 20.0 * h
        pos += 0.03 * h
        t += h
        buffer_push_counted(times, values, meta, hint, t, angle, 20.0, pos, 0.03)
    n = 0
    for steps, speed in phases:
        for _ in range(steps):
            n += 1
            w = speed + 0.3 * np.sin(7.0 * t)
            v = 0.03 + 0.01 * np.sin(9.0 * t)
            # stage query ahead of the newest sample (as RK4 does), then the push
            ts = t + stage * h
            _compare(times, values, meta, hint, ts, angle + stage * h * w, w, pos + stage * h * v, v)
            angle += h * w
            pos += h * v
            t += h
            if speed == 0.0 and n % 50:    # thinned pushes while stuck
                continue
            buffer_push_counted(times, values, meta, hint, t, angle, w, pos, v)
            if n == grow_at:
                times, values, meta = buffer_grow(times, values, meta, 2 * len(times))
            _compare(times, values, meta, hint, t, angle, w, pos, v)


def test_long_stick_is_found_without_rescanning():
    """During a stick the hinted search jumps to the remembered crossing: same answer."""
    h = 1e-3
    times, values, meta = buffer_allocate(50000)
    hint = hint_allocate(0)
    t, angle = 0.0, 0.0
    for _ in range(1000):
        t += h
        angle += 20.0 * h
        buffer_push_counted(times, values, meta, hint, t, angle, 20.0, 0.03 * t, 0.03)
    for i in range(20000):   # 20 s stuck, sampled every 50 ms
        t += h
        if i % 50 == 0:
            buffer_push_counted(times, values, meta, hint, t, angle, 0.0, 0.03, 0.0)
        status = _compare(times, values, meta, hint, t, angle, 0.0, 0.03, 0.0)
        assert status == 0
    assert hint[0] == 1.0
