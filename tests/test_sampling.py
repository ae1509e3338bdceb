"""fmus/common/sampling.py: SampleClock's memo of the latest index and the written-out tolerances change nothing.

The reference is the definition itself: index_at_or_before(t) = floor((t − phase + time_tolerance(t)) / period),
new_indices(t_last, t) the instants in (t_last, t] (or the instant at t on the first evaluation); a clock that
is asked in any order (repeated times, re-evaluations at the same t, jumps back after a state restore) gives
exactly what a fresh clock computes from the definition.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.sampling import SampleClock, Tentative, time_tolerance


def _index(clock, t):
    return math.floor((t - clock.phase_s + time_tolerance(t)) / clock.period_s)


def _indices(clock, t_last, t):
    k1 = _index(clock, t)
    if t_last is None:
        k0 = k1 if abs(clock.instant(k1) - t) <= time_tolerance(t) else k1 + 1
    else:
        k0 = _index(clock, t_last) + 1
    return range(k0, k1 + 1)


@pytest.mark.parametrize("period, phase", [(1.0, 0.0), (0.7, 0.0), (70.0, 20.0), (10.0, 3.3), (1e-3, 5e-4)])
def test_clock_with_its_memo_equals_the_definition(period, phase):
    rng = np.random.default_rng(11)
    clock = SampleClock(period, phase)
    t, times = 0.0, [0.0]
    for _ in range(3000):
        step = float(rng.choice([0.0, 1e-10, 0.05, 0.3, period, 10.0, 31.7]))
        t = t + step
        if rng.random() < 0.05:                       # a jump back (a restored FMU state)
            t = max(0.0, t - 50.0)
        times.append(t)
    times += [k * period + phase for k in range(5)] + [k * period + phase - 1e-10 for k in range(1, 5)]
    prev = None
    for t in times:
        for t_last in (prev, None, t):
            assert clock.new_indices(t_last, t) == _indices(SampleClock(period, phase), t_last, t)
        assert clock.index_at_or_before(t) == _index(clock, t)
        prev = t


def test_tentative_tolerance_is_time_tolerance():
    """Evaluations within time_tolerance of the committed instant return it; beyond it, a new evaluation."""
    class Count(Tentative):
        def _evaluate(self, state, t_s, inputs):
            return {"t_s": t_s, "n": state["n"] + 1}

    for t0 in (0.0, 1.0, 3600.0, 1e7):
        m = Count({"t_s": None, "n": 0})
        m.evaluate(t0, None)
        m.evaluate(t0 + 10.0, None)                  # commits t0
        m.evaluate(t0 + 20.0, None)                  # commits t0 + 10
        c = t0 + 10.0
        tol = time_tolerance(c)
        assert m.evaluate(c + 0.5 * tol, None)["t_s"] == c          # the committed instant itself
        with pytest.raises(ValueError, match="time went backwards"):
            m.evaluate(c - 3.0 * tol, None)
