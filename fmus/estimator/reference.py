"""Onboard reference vectors: the flight software's own orbit, field and Sun models (thesis §1.2.3).

The estimator needs the geomagnetic field and the Sun direction in N at its position
("ephemeris models of the sun vector and the magnetic field direction", §1.2.3). On board
they come from an SGP4 propagation of the *onboard* TLE (which may differ from the truth
TLE: ephemeris error), IGRF and the low-precision Sun, evaluated with the same code as the
plant (fmus/dynamics/ephemeris.py: one place), on a 10-s time grid with 6-point Lagrange
interpolation (ephemeris.UniformGrid, the plant's scheme).
"""
from __future__ import annotations

import numpy as np

from ..dynamics import ephemeris
from ..dynamics.orbit import Orbit

__all__ = ["OnboardReference"]


class OnboardReference:
    """Reference vectors from an onboard TLE; times in s after start_epoch (ISO-8601 UTC)."""

    def __init__(self, tle_line1: str, tle_line2: str, start_epoch: str, step_s: float = 10.0):
        self.orbit = orbit = Orbit(tle_line1, tle_line2, start_epoch)

        def rows(t):
            r_N, _, _, _, b_N, _ = ephemeris.orbit_and_field(orbit, t)
            return np.concatenate([r_N, b_N, ephemeris.sun_position_N_m(orbit, t)], axis=1)

        self._grid = ephemeris.UniformGrid(rows, ("onboard", tle_line1, tle_line2, start_epoch), step_s)
        self._cache_t = None
        self._cache = None
        self._floats_t = None
        self._floats = None

    def at(self, t_s: float) -> dict:
        """{"r_N_m", "b_N_T", "sun_N_unit", "lit"} at time t_s (arrays; cached for the last time)."""
        if self._cache_t != t_s:
            r, b, u, lit = self.at_floats(t_s)
            self._cache = {"r_N_m": np.array(r), "b_N_T": np.array(b), "sun_N_unit": np.array(u), "lit": lit}
            self._cache_t = t_s
        return self._cache

    def at_floats(self, t_s: float) -> tuple:
        """:meth:`at` as plain floats: (r_N_m, b_N_T, sun_N_unit) tuples of 3 floats and lit (cached for the last
        time); the grid's interpolation (UniformGrid.at_floats) and the Sun direction in plain floats."""
        if self._floats_t != t_s:
            row = self._grid.at_floats(t_s)
            u, lit = ephemeris.sun_direction_and_shadow_floats(*row[0:3], *row[6:9])
            self._floats = (row[0:3], row[3:6], u, lit)
            self._floats_t = t_s
        return self._floats
