"""Time scales, GMST (Vallado Example 3-5, sgp4.gstime) and TEME ↔ ECEF."""
import datetime as dt
import math

import numpy as np
import pytest
from sgp4.api import jday as sgp4_jday
from sgp4.propagation import gstime

from fmus.dynamics import timescale as ts


def test_parse_and_jday_match_sgp4():
    jd, fr = ts.utc_to_jd("2013-02-19T21:13:37.147872Z")
    jd_ref, fr_ref = sgp4_jday(2013, 2, 19, 21, 13, 37.147872)
    assert jd == jd_ref
    assert fr == pytest.approx(fr_ref, abs=1e-12 / 86400)  # 1 ps


def test_parse_offsets_and_naive():
    a = ts.parse_utc("2013-02-19T21:13:37Z")
    b = ts.parse_utc("2013-02-19T22:13:37+01:00")
    c = ts.parse_utc("2013-02-19T21:13:37")
    assert a == b == c


@pytest.mark.parametrize("bad", ["", "2013-13-01T00:00:00Z", "yesterday", None])
def test_parse_rejects_garbage(bad):
    with pytest.raises(ValueError, match="start_epoch="):
        ts.parse_utc(bad, "start_epoch")


def test_gmst_vallado_example_3_5():
    # Vallado, Fundamentals of Astrodynamics and Applications, Example 3-5:
    # 1992 Aug 20, 12:14 UT1 → GMST = 152.578787810°
    jd, fr = ts.jday(dt.datetime(1992, 8, 20, 12, 14))
    assert jd + fr == pytest.approx(2448855.009722, abs=1e-6)
    assert math.degrees(ts.gmst_rad(jd, fr)) == pytest.approx(152.578787810, abs=1e-6)  # 3.6 mas


def test_gmst_matches_sgp4_gstime():
    rng = np.random.default_rng(3)
    jd = 2451545.0 + rng.uniform(-8000, 12000, 200)
    ours = ts.gmst_rad(np.floor(jd) + 0.5, jd - (np.floor(jd) + 0.5))
    ref = np.array([gstime(x) for x in jd])
    d = np.angle(np.exp(1j * (ours - ref)))
    assert np.max(np.abs(d)) < 1e-9  # rad (~0.2 mas, float rounding of the one-part JD)


def test_teme_ecef_rotation():
    g = np.array([0.3, 2.0, 5.5])
    r = np.array([[7000e3, 0.0, 0.0], [1e6, -2e6, 3e6], [-4e6, 5e6, 6e6]])
    e = ts.teme_to_ecef(r, g)
    # rotation about z by +GMST: x_E = R3(θ) x_N
    for i in range(3):
        assert e[i] == pytest.approx(ts.dcm_EN(g[i]) @ r[i], abs=1e-6)
    assert np.allclose(np.linalg.norm(e, axis=1), np.linalg.norm(r, axis=1), rtol=1e-15)
    assert np.allclose(ts.ecef_to_teme(e, g), r, atol=1e-6)
    # vernal equinox direction in ECEF is at longitude −GMST
    x = ts.teme_to_ecef(np.array([[1.0, 0, 0]]), np.array([0.5]))[0]
    assert math.atan2(x[1], x[0]) == pytest.approx(-0.5)


def test_decimal_year():
    assert ts.decimal_year(dt.datetime(2013, 1, 1)) == 2013.0
    assert ts.decimal_year(dt.datetime(2012, 7, 2)) == pytest.approx(2012 + 183 / 366)
    t0 = dt.datetime(2013, 12, 31, 23, 0, 0)
    y = ts.decimal_year_array(t0, np.array([0.0, 7200.0]))
    assert y[0] == pytest.approx(ts.decimal_year(t0))
    assert y[1] == pytest.approx(2014 + 3600 / (365 * 86400))
