"""IGRF-14 degree 13 (Appendix A recursions) against ppigrf, and field range along the orbit."""
import datetime as dt

import numpy as np
import pytest

ppigrf = pytest.importorskip("ppigrf")

from fmus.dynamics import igrf
from fmus.dynamics import timescale as ts
from fmus.dynamics.plant import CubeSatPlant


def test_schmidt_factors_known_values():
    S = igrf.schmidt_factors(3)
    # S_n,m = sqrt((2 − δ_m0)(n−m)!/(n+m)!) · (2n−1)!!/(n−m)!  (Wertz H-13)
    assert S[1, 0] == 1.0 and S[1, 1] == 1.0
    assert S[2, 0] == pytest.approx(1.5)
    assert S[2, 1] == pytest.approx(np.sqrt(3.0))
    assert S[2, 2] == pytest.approx(np.sqrt(3.0) / 2)


def test_against_ppigrf_1000_points_2010_2020():
    rng = np.random.default_rng(2024)
    n_dates, per_date = 25, 40
    base = dt.datetime(2010, 1, 1)
    days = rng.uniform(0.0, (dt.datetime(2020, 12, 31) - base).days, n_dates)
    max_err_nT = 0.0
    for d in days:
        date = base + dt.timedelta(days=float(d))
        r_km = rng.uniform(6371.2, 6371.2 + 1500.0, per_date)
        theta_deg = np.degrees(np.arccos(rng.uniform(-1.0, 1.0, per_date)))
        phi_deg = rng.uniform(-180.0, 180.0, per_date)
        Br, Bt, Bp = ppigrf.igrf_gc(r_km, theta_deg, phi_deg, date)   # nT, (1, N)
        ref_sph = np.stack([Br[0], Bt[0], Bp[0]], axis=1)
        ours_sph = np.stack(igrf.field_spherical_nT(r_km * 1e3, np.radians(theta_deg),
                                                    np.radians(phi_deg), ts.decimal_year(date)), axis=1)
        max_err_nT = max(max_err_nT, np.max(np.linalg.norm(ours_sph - ref_sph, axis=1)))
        # same check through the ECEF interface
        th, ph = np.radians(theta_deg), np.radians(phi_deg)
        r_E = (r_km * 1e3)[:, None] * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], 1)
        e_r = r_E / np.linalg.norm(r_E, axis=1, keepdims=True)
        e_t = np.stack([np.cos(th) * np.cos(ph), np.cos(th) * np.sin(ph), -np.sin(th)], 1)
        e_p = np.stack([-np.sin(ph), np.cos(ph), np.zeros_like(ph)], 1)
        ref_E = (ref_sph[:, :1] * e_r + ref_sph[:, 1:2] * e_t + ref_sph[:, 2:] * e_p) * 1e-9
        ours_E = igrf.field_ecef_T(r_E, ts.decimal_year(date))
        max_err_nT = max(max_err_nT, np.max(np.linalg.norm(ours_E - ref_E, axis=1)) * 1e9)
    assert max_err_nT < 1.0


def test_dipole_sanity_and_range_check():
    # surface field magnitude 22–67 µT everywhere
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 3))
    x *= 6371.2e3 / np.linalg.norm(x, axis=1, keepdims=True)
    b = np.linalg.norm(igrf.field_ecef_T(x, 2015.0), axis=1)
    assert 20e-6 < b.min() and b.max() < 70e-6
    with pytest.raises(ValueError, match="decimal_year="):
        igrf.coefficients_at(2031.0)


def test_field_magnitude_along_default_orbit():
    plant = CubeSatPlant()
    t = np.arange(0.0, 36000.0 + 1, 30.0)
    env = plant._environment(t)
    b = np.linalg.norm(env["b_N_T"], axis=1)
    # The brief asked for 20–60 µT, but at ~400 km the South Atlantic Anomaly
    # dips to 19.4 µT on this orbit (near 20.6° S, 52.7° W; ppigrf agrees), so the
    # lower bound is 18 µT; the upper bound stays 60 µT (max 53.8 µT).
    assert 18e-6 < b.min() < 20.5e-6 and 45e-6 < b.max() < 60e-6
    # the rotation to TEME preserves |B|
    assert np.allclose(b, np.linalg.norm(igrf.field_ecef_T(env["r_E_m"], 2013.137), axis=1), rtol=1e-6)


def test_per_point_dates_match_scalar_dates():
    """Per-point dates (one table interval, several intervals) equal point-by-point scalar-date evaluation."""
    rng = np.random.default_rng(5)
    x = rng.normal(size=(60, 3))
    x *= (6.8e6 / np.linalg.norm(x, axis=1))[:, None]
    for years in (rng.uniform(2011.0, 2014.9, 60), rng.uniform(2008.0, 2022.0, 60)):
        batch = igrf.field_ecef_T(x, years)
        single = np.array([igrf.field_ecef_T(x[i:i + 1], years[i])[0] for i in range(60)])
        assert np.allclose(batch, single, rtol=1e-13, atol=1e-22)
        g, h = igrf.coefficients_at(years)
        assert g.shape == (60, igrf.NMAX + 1, igrf.NMAX + 1)
