"""Orbit propagation with SGP4 from a two-line element set (thesis §2.5.2).

Positions and velocities are in TEME (the thesis's ECI frame N, §2.1.1), SI
units. The propagator is the ``sgp4`` package (Vallado's SGP4, WGS-72 constants,
as in the TLE theory), called through the vectorised ``Satrec.sgp4_array``.

Time argument: seconds since ``start_epoch`` (an ISO-8601 UTC string), which may
differ from the TLE epoch (``epoch_offset_s`` = start − TLE epoch).
"""
from __future__ import annotations

import datetime as _dt

import numpy as np
from sgp4.api import Satrec

from .constants import DAY_S
from .timescale import jday, parse_utc

#: Meaning of the SGP4 error codes (sgp4 package, Vallado 2006).
SGP4_ERRORS = {
    1: "mean eccentricity is outside 0 ≤ e < 1",
    2: "mean motion has fallen below zero",
    3: "perturbed eccentricity is outside 0 ≤ e ≤ 1",
    4: "semi-latus rectum is below zero",
    5: "epoch elements are sub-orbital",
    6: "the satellite has decayed",
}


def tle_checksum(line: str) -> int:
    """TLE modulo-10 checksum of columns 1–68: digits count their value, '-' counts 1."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def _bad(field: str, line: str, reason: str) -> ValueError:
    return ValueError(f"{field}={line!r}: {reason}")


def _check_float(field, line, a, b, what):
    txt = line[a:b]
    try:
        float(txt)
    except ValueError:
        raise _bad(field, line, f"{what} (columns {a + 1}-{b}) {txt!r} is not a number") from None


def _check_implied(field, line, a, b, what):
    """Check an implied-decimal 'assumed point' field such as ' 38000-3'."""
    txt = line[a:b].strip()
    body = txt.replace("+", "-")
    ok = len(body) >= 2 and body[-2] == "-" and body[-1].isdigit()
    mant = body[:-2]
    if mant.startswith("-"):
        mant = mant[1:]
    if not ok or not mant.isdigit():
        raise _bad(field, line, f"{what} (columns {a + 1}-{b}) {line[a:b]!r} is not in TLE exponent format")


def validate_tle(tle_line1: str, tle_line2: str) -> None:
    """Check TLE format and checksums; raise ValueError naming tle_line1/tle_line2.

    Checks: type str, length ≥ 69, line numbers '1 '/'2 ', checksum (col 69),
    matching catalogue numbers, numeric fields parse, eccentricity and mean
    motion physical (e < 1, n > 0).
    """
    for field, line, num in (("tle_line1", tle_line1, "1"), ("tle_line2", tle_line2, "2")):
        if not isinstance(line, str):
            raise ValueError(f"{field}={line!r}: not a string")
        if len(line.rstrip()) < 69:
            raise _bad(field, line, f"has {len(line.rstrip())} characters, a TLE line needs 69")
        if line[0] != num or line[1] != " ":
            raise _bad(field, line, f"must start with '{num} '")
        if not line[68].isdigit():
            raise _bad(field, line, f"checksum column 69 {line[68]!r} is not a digit")
        if tle_checksum(line) != int(line[68]):
            raise _bad(field, line, f"checksum mismatch: column 69 is {line[68]}, computed {tle_checksum(line)}")
    l1, l2 = tle_line1, tle_line2
    if l1[2:7] != l2[2:7]:
        raise _bad("tle_line2", l2, f"catalogue number {l2[2:7]!r} differs from tle_line1's {l1[2:7]!r}")
    _check_float("tle_line1", l1, 18, 32, "epoch")
    _check_float("tle_line1", l1, 33, 43, "first derivative of mean motion")
    _check_implied("tle_line1", l1, 44, 52, "second derivative of mean motion")
    _check_implied("tle_line1", l1, 53, 61, "BSTAR")
    for a, b, what in ((8, 16, "inclination"), (17, 25, "RAAN"), (34, 42, "argument of perigee"),
                       (43, 51, "mean anomaly"), (52, 63, "mean motion")):
        _check_float("tle_line2", l2, a, b, what)
    if not l2[26:33].strip().isdigit():
        raise _bad("tle_line2", l2, f"eccentricity (columns 27-33) {l2[26:33]!r} is not digits")
    if float(l2[52:63]) <= 0.0:
        raise _bad("tle_line2", l2, f"mean motion {l2[52:63].strip()} rev/day must be > 0")
    inc = float(l2[8:16])
    if not 0.0 <= inc <= 180.0:
        raise _bad("tle_line2", l2, f"inclination {inc} deg outside [0, 180]")


class Orbit:
    """SGP4 orbit of one TLE, timed from ``start_epoch`` (ISO-8601 UTC).

    Raises ValueError naming ``tle_line1``/``tle_line2`` for a malformed TLE and
    ``start_epoch`` if the string is unparsable or SGP4 cannot propagate to it
    (e.g. error 6: decayed).
    """

    def __init__(self, tle_line1: str, tle_line2: str, start_epoch: str):
        validate_tle(tle_line1, tle_line2)
        self.tle_line1, self.tle_line2 = tle_line1, tle_line2
        self.sat = Satrec.twoline2rv(tle_line1, tle_line2)
        if self.sat.error != 0:
            raise ValueError(f"tle_line2={tle_line2!r}: SGP4 initialisation error "
                             f"{self.sat.error} ({SGP4_ERRORS.get(self.sat.error, 'unknown')})")
        self.start_epoch = start_epoch
        self.start_dt: _dt.datetime = parse_utc(start_epoch, "start_epoch")
        self.jd0, self.fr0 = jday(self.start_dt)
        #: start epoch − TLE epoch (s)
        self.epoch_offset_s = ((self.jd0 - self.sat.jdsatepoch) + (self.fr0 - self.sat.jdsatepochF)) * DAY_S
        e, r, v = self.sat.sgp4(self.jd0, self.fr0)
        if e != 0 or not np.all(np.isfinite(r)):
            raise ValueError(
                f"start_epoch={start_epoch!r}: SGP4 cannot propagate the TLE "
                f"{self.epoch_offset_s / DAY_S:+.2f} days from its epoch: error {e} "
                f"({SGP4_ERRORS.get(e, 'non-finite state')})")

    def state(self, t_s):
        """TEME position (m) and velocity (m/s) at t_s seconds after start_epoch.

        t_s: scalar or 1-D array. Returns (r_N_m, v_N_mps), each of shape (N, 3).
        Raises ValueError naming the time if SGP4 reports an error.
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        jd = np.full(t.shape, self.jd0)
        fr = self.fr0 + t / DAY_S
        e, r, v = self.sat.sgp4_array(jd, fr)
        if np.any(e != 0) or not np.all(np.isfinite(r)):
            i = int(np.flatnonzero((e != 0) | ~np.all(np.isfinite(r), axis=1))[0])
            when = self.start_dt + _dt.timedelta(seconds=float(t[i]))
            raise ValueError(
                f"t_s={t[i]!r}: SGP4 error {int(e[i])} ({SGP4_ERRORS.get(int(e[i]), 'non-finite state')}) "
                f"at {when.isoformat()}Z")
        return r * 1e3, v * 1e3
