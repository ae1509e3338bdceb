"""Discrete sampling of continuous inputs at communication points (sensors, estimator).

Two pieces shared by the sensor and estimator models (one place for the timing rules):

* :class:`SampleClock` — the sample instants t_k = phase + k·period of a digital
  sensor (thesis §6.3: "the values used for a control system are discrete"), and
  which of them fall in a communication interval (t_last, t].
* :class:`Tentative` — the evaluation rule of a model with direct feedthrough, the same
  as the controllers' (docs/fmu_semantics.md): the outputs at a communication point t
  are a function of the state committed at the previous point and of the inputs set at
  t; a second evaluation at the same t (fresher inputs) redoes it from the committed
  state; once time moves on, the last evaluation is committed. So a careless host that
  gets twice, or sets again before stepping, never consumes noise twice.

Times are s; the tolerance for "an instant has been reached" is 1e-9·max(1, |t|) s.
"""
from __future__ import annotations

import copy
import math

__all__ = ["SampleClock", "Tentative", "time_tolerance"]


def time_tolerance(t_s: float) -> float:
    """Tolerance (s) within which two instants near t_s are the same instant."""
    return 1e-9 * max(1.0, abs(t_s))


class SampleClock:
    """Sample instants t_k = phase_s + k·period_s, k integer.

    Parameters
    ----------
    period_s : float
        Sample period (> 0 s).
    phase_s : float
        Offset of the instants from t = 0 (s), reduced modulo the period.
    """

    def __init__(self, period_s: float, phase_s: float = 0.0):
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"sample period={period_s!r}: must be a finite number > 0 s")
        if not math.isfinite(phase_s):
            raise ValueError(f"sample phase={phase_s!r}: must be finite")
        self.period_s = float(period_s)
        self.phase_s = float(phase_s) % self.period_s
        self._last = (None, None)       # (t_s, index_at_or_before(t_s)) of the latest call: a pure memo

    def index_at_or_before(self, t_s: float) -> int:
        """Largest k with t_k ≤ t_s (instants within the tolerance count as reached)."""
        last_t, last_k = self._last
        if t_s == last_t and type(t_s) is float:
            return last_k
        # time_tolerance(t_s), written out (this runs at every communication point)
        k = math.floor((t_s - self.phase_s + 1e-9 * max(1.0, abs(t_s))) / self.period_s)
        self._last = (t_s, k)
        return k

    def instant(self, k: int) -> float:
        return self.phase_s + k * self.period_s

    def new_indices(self, t_last_s, t_s: float) -> range:
        """Indices k of the instants in (t_last_s, t_s]; t_last_s None = the first evaluation ([t_s, t_s])."""
        if t_last_s is None:
            k1 = self.index_at_or_before(t_s)
            k0 = k1 if abs(self.instant(k1) - t_s) <= time_tolerance(t_s) else k1 + 1
        else:   # t_last_s first: it is usually the previous call's t_s (the memo), then t_s becomes the memo
            k0 = self.index_at_or_before(t_last_s) + 1
            k1 = self.index_at_or_before(t_s)
        return range(k0, k1 + 1)


class Tentative:
    """Committed state + one pending evaluation (see the module docstring).

    Subclasses implement ``_evaluate(state, t_s, inputs) -> new_state`` (pure: it must
    not modify ``state``) and keep everything that determines the future in the state
    dict, ``state["t_s"]`` being the time of the evaluation that produced it
    (None before the first).
    """

    def __init__(self, initial_state: dict):
        self._committed = initial_state
        self._pending = None

    def _evaluate(self, state: dict, t_s: float, inputs) -> dict:
        raise NotImplementedError

    def evaluate(self, t_s: float, inputs) -> dict:
        """The state (and so the outputs) at t_s for these inputs; commits a pending earlier evaluation."""
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise ValueError(f"t_s={t_s!r}: must be finite")
        tol = 1e-9 * max(1.0, abs(t_s))                 # time_tolerance(t_s), written out (every point)
        p = self._pending
        if p is not None and p["t_s"] < t_s - tol:
            self._committed, self._pending = p, None
        c = self._committed["t_s"]
        if c is not None and t_s < c - tol:
            raise ValueError(f"t_s={t_s!r}: time went backwards (last evaluation at t = {c!r} s)")
        if c is not None and t_s <= c + tol:
            return self._committed  # the committed instant itself: its inputs are final
        self._pending = self._evaluate(self._committed, t_s, inputs)
        return self._pending

    @property
    def current(self) -> dict:
        """The latest evaluation (pending or committed)."""
        return self._pending if self._pending is not None else self._committed

    def get_state(self) -> dict:
        return copy.deepcopy({"committed": self._committed, "pending": self._pending})

    def set_state(self, state: dict) -> None:
        self._committed = copy.deepcopy(state["committed"])
        self._pending = copy.deepcopy(state["pending"])
