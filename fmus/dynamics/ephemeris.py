"""Orbit, geomagnetic field and Sun seen from the spacecraft: the one place that evaluates them.

Used by the plant (truth, ``plant.py``), by the coarse sun sensors (true Sun
direction and Earth shadow, ``fmus/sensors/sun_sensor.py``) and by the onboard
estimator's reference vectors (``fmus/estimator/reference.py``, from its own
TLE), so that truth and onboard models are the same code (thesis §1.2.3: the
"ephemeris models of the sun vector and the magnetic field direction").

* Orbit: SGP4 in TEME (``orbit.Orbit``, thesis §2.5.2).
* Field: IGRF-14 in ECEF (``igrf.field_ecef_T``, thesis §2.5.1, Appendix A),
  rotated between TEME and ECEF by GMST (``timescale``, Vallado eq 3-47).
* Sun: low-precision geocentric Sun position (``torques.sun_position_N_m``,
  Vallado Algorithm 29) and the cylindrical Earth shadow
  (``torques.sunlit_fraction``).

All functions are vectorised over a 1-D array of times t_s (seconds after the
orbit's start epoch) and return (N, 3) arrays in SI units.
"""
from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np

from . import igrf, torques
from .constants import DAY_S, OMEGA_E_RADPS, R_EARTH_M
from .orbit import Orbit
from .timescale import decimal_year_array, ecef_to_teme, gmst_rad, teme_to_ecef

__all__ = ["orbit_and_field", "sun_direction_and_shadow", "sun_position_N_m", "sun_direction_and_shadow_one",
           "lagrange6_weights", "UniformGrid"]


def orbit_and_field(orbit: Orbit, t_s: np.ndarray):
    """Exact r_N (m), v_N (m/s), v_rel_N (m/s), r_E (m), b_N (T) and the day fraction at times t_s (N,).

    v_rel_N is the velocity relative to the atmosphere co-rotating with the Earth,
    v − ω_E ẑ × r (thesis §2.3.3). b_N is the IGRF field at r rotated into TEME.
    """
    t_s = np.asarray(t_s, dtype=float)
    fr = orbit.fr0 + t_s / DAY_S
    gmst = gmst_rad(np.full(t_s.shape, orbit.jd0), fr)
    r_N, v_N = orbit.state(t_s)
    r_E = teme_to_ecef(r_N, gmst)
    b_E = igrf.field_ecef_T(r_E, decimal_year_array(orbit.start_dt, t_s))
    b_N = ecef_to_teme(b_E, gmst)
    v_rel_N = v_N.copy()
    v_rel_N[:, 0] += OMEGA_E_RADPS * r_N[:, 1]
    v_rel_N[:, 1] -= OMEGA_E_RADPS * r_N[:, 0]
    return r_N, v_N, v_rel_N, r_E, b_N, fr


def sun_position_N_m(orbit: Orbit, t_s: np.ndarray) -> np.ndarray:
    """Geocentric Sun position (m, TEME ≈ mean of date) at times t_s after the orbit's start epoch."""
    t_s = np.asarray(t_s, dtype=float)
    return torques.sun_position_N_m(np.full(t_s.shape, orbit.jd0), orbit.fr0 + t_s / DAY_S)


def sun_direction_and_shadow(r_N_m, sun_N_m):
    """Unit spacecraft→Sun vector (N, 3) and the shadow factor lit ∈ {0, 1} (N,).

    r_N_m: spacecraft positions (N, 3); sun_N_m: geocentric Sun positions (N, 3).
    The shadow is the cylindrical model of ``torques.sunlit_fraction`` (the plant's).
    """
    r = np.atleast_2d(np.asarray(r_N_m, dtype=float))
    s = np.atleast_2d(np.asarray(sun_N_m, dtype=float))
    d = s - r
    return d / np.linalg.norm(d, axis=1, keepdims=True), torques.sunlit_fraction(r, s)


def sun_direction_and_shadow_one(r_N_m, sun_N_m):
    """Scalar :func:`sun_direction_and_shadow` for one position (3,) and Sun position (3,): (unit (3,), lit)."""
    u, lit = sun_direction_and_shadow_floats(*map(float, r_N_m), *map(float, sun_N_m))
    return np.array(u), lit


def sun_direction_and_shadow_floats(rx, ry, rz, sx, sy, sz):
    """:func:`sun_direction_and_shadow_one` of the position (rx, ry, rz) and Sun position (sx, sy, sz) (floats, m):
    (unit vector as a tuple of 3 floats, lit)."""
    dx, dy, dz = sx - rx, sy - ry, sz - rz
    nd = math.sqrt(dx * dx + dy * dy + dz * dz)
    ns = math.sqrt(sx * sx + sy * sy + sz * sz)
    along = (rx * sx + ry * sy + rz * sz) / ns
    perp2 = rx * rx + ry * ry + rz * rz - along * along
    lit = 0.0 if (along < 0.0 and perp2 < R_EARTH_M ** 2) else 1.0   # torques.sunlit_fraction
    return (dx / nd, dy / nd, dz / nd), lit


def lagrange6_weights(s: float) -> tuple:
    """Weights of the grid points k−2 … k+3 at s ∈ [0, 1): w_i = Π_{j≠i} (s − o_j)/(o_i − o_j).

    Plain-float products (a time's weights do not depend on which other times are
    evaluated with it); exactly (0, 0, 1, 0, 0, 0) at s = 0, so grid times get the
    grid values themselves. Used by the plant's environment grid and by UniformGrid.
    """
    a, b, d, e, f = s + 2.0, s + 1.0, s - 1.0, s - 2.0, s - 3.0
    ab, cd, ef = a * b, s * d, e * f
    return (b * cd * ef / -120.0, a * cd * ef / 24.0, ab * d * ef / -12.0,
            ab * s * ef / 12.0, ab * cd * f / -24.0, ab * cd * e / 120.0)


#: process-wide cache of UniformGrid chunks: (key, chunk index) → rows (read-only), LRU
_CHUNKS: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_CHUNKS_LOCK = threading.Lock()
_CHUNKS_MAX = 256


class UniformGrid:
    """A function of time evaluated exactly on t_k = k·step_s in chunks, 6-point Lagrange in between.

    The same scheme as the plant's environment grid (plant.py docstring: error ∝ Δ⁶,
    |Δb| ≈ 2e-15 T, |Δr| ≈ 7e-6 m at Δ = 10 s): the onboard estimator's reference vectors
    and the sun sensors' Sun position are evaluated once per grid point (vectorised,
    ~4 µs per point) instead of once per call (~1 ms). A row depends only on its time.

    Parameters
    ----------
    fn : callable
        fn(t_s (N,)) → (N, k) array, vectorised.
    key : tuple
        Identifies fn (e.g. the TLE and epoch) for the process-wide chunk cache.
    step_s : float
        Grid spacing (s).
    """

    CHUNK = 256

    def __init__(self, fn, key: tuple, step_s: float = 10.0):
        self.fn, self.key, self.step_s = fn, tuple(key) + (float(step_s),), float(step_s)
        self._local: dict = {}
        self._local_rows: dict = {}     # chunk index → its rows as lists of floats (at_floats)

    def _chunk(self, j: int) -> np.ndarray:
        ch = self._local.get(j)
        if ch is not None:
            return ch
        key = self.key + (j,)
        with _CHUNKS_LOCK:
            ch = _CHUNKS.get(key)
            if ch is not None:
                _CHUNKS.move_to_end(key)
        if ch is None:
            c = self.CHUNK
            ch = np.asarray(self.fn(np.arange(j * c - 2, (j + 1) * c + 3, dtype=float) * self.step_s), dtype=float)
            ch.flags.writeable = False
            with _CHUNKS_LOCK:
                _CHUNKS[key] = ch
                while len(_CHUNKS) > _CHUNKS_MAX:
                    _CHUNKS.popitem(last=False)
        if len(self._local) >= 4:
            self._local.clear()
        self._local[j] = ch
        return ch

    def at(self, t_s: float) -> np.ndarray:
        """The interpolated row (k,) at time t_s (exact at grid times)."""
        x = float(t_s) / self.step_s
        k = math.floor(x)
        c = self.CHUNK
        j = k // c
        i = k - (j * c - 2)
        ch = self._chunk(j)
        s = x - k
        if s == 0.0:
            return ch[i].copy()
        w = lagrange6_weights(s)
        return w[0] * ch[i - 2] + w[1] * ch[i - 1] + w[2] * ch[i] + w[3] * ch[i + 1] + w[4] * ch[i + 2] + \
            w[5] * ch[i + 3]

    def at_floats(self, t_s: float) -> tuple:
        """:meth:`at` as a tuple of floats, bit-identical: the same products and left-to-right sums per column in
        plain floats (numpy's scalar × array and array + array are elementwise IEEE operations), no arrays."""
        x = float(t_s) / self.step_s
        k = math.floor(x)
        c = self.CHUNK
        j = k // c
        i = k - (j * c - 2)
        rows = self._local_rows.get(j)
        if rows is None:
            if len(self._local_rows) >= 4:
                self._local_rows.clear()
            rows = self._local_rows[j] = self._chunk(j).tolist()
        s = x - k
        if s == 0.0:
            return tuple(rows[i])
        w0, w1, w2, w3, w4, w5 = lagrange6_weights(s)
        return tuple([w0 * a + w1 * b + w2 * d + w3 * e + w4 * f + w5 * g
                      for a, b, d, e, f, g in zip(rows[i - 2], rows[i - 1], rows[i], rows[i + 1], rows[i + 2], rows[i + 3])])
