"""SGP4 orbit wrapper and TLE validation."""
import numpy as np
import pytest
from sgp4.api import Satrec

from fmus.dynamics.orbit import Orbit, tle_checksum
from fmus.dynamics.plant import TLE_LINE1_RAIKO_RECONSTRUCTED as L1, TLE_LINE2_RAIKO_RECONSTRUCTED as L2

EPOCH = "2013-02-19T21:13:37.147872Z"


def _with_checksum(line):
    return line[:68] + str(tle_checksum(line))


def test_state_matches_sgp4_and_is_vectorised():
    orb = Orbit(L1, L2, EPOCH)
    assert abs(orb.epoch_offset_s) < 1e-3  # the TLE epoch is the thesis epoch
    t = np.array([0.0, 60.0, 5400.0, 36000.0])
    r, v = orb.state(t)
    assert r.shape == v.shape == (4, 3)
    sat = Satrec.twoline2rv(L1, L2)
    for i, ti in enumerate(t):
        e, rr, vv = sat.sgp4(orb.jd0, orb.fr0 + ti / 86400.0)
        assert e == 0
        assert np.allclose(r[i], np.array(rr) * 1e3, atol=1e-6)
        assert np.allclose(v[i], np.array(vv) * 1e3, atol=1e-9)
    # LEO sanity: ~390 km, ~7.7 km/s; ascending-node start (z ≈ 0, v_z > 0)
    assert 6.6e6 < np.linalg.norm(r[0]) < 6.9e6
    assert 7.5e3 < np.linalg.norm(v[0]) < 7.9e3
    assert abs(r[0, 2]) < 20e3 and v[0, 2] > 0


def test_bad_checksum_names_field():
    bad = L1[:68] + str((int(L1[68]) + 1) % 10)
    with pytest.raises(ValueError, match=r"^tle_line1='1 38852U.*checksum"):
        Orbit(bad, L2, EPOCH)
    bad2 = L2[:68] + str((int(L2[68]) + 3) % 10)
    with pytest.raises(ValueError, match=r"^tle_line2=.*checksum"):
        Orbit(L1, bad2, EPOCH)


@pytest.mark.parametrize("line1,line2,field", [
    (L1[:60], L2, "tle_line1"),                                     # too short
    ("3" + L1[1:], L2, "tle_line1"),                                # wrong line number
    (L1, _with_checksum(L2[:8] + "  xx.abc" + L2[16:]), "tle_line2"),   # inclination not numeric
    (_with_checksum(L1[:18] + "13O50.88445773" + L1[32:]), L2, "tle_line1"),  # epoch typo
    (L1, _with_checksum(L2[:2] + "38853" + L2[7:]), "tle_line2"),   # catalogue mismatch
    (12345, L2, "tle_line1"),
])
def test_malformed_tle_names_field(line1, line2, field):
    with pytest.raises(ValueError, match=f"^{field}="):
        Orbit(line1, line2, EPOCH)


def test_unreachable_start_epoch_names_start_epoch():
    # The drag terms make this TLE decay within ~2 years (SGP4 error 6 / 1).
    with pytest.raises(ValueError, match=r"^start_epoch='2016-01-01T00:00:00Z'.*error"):
        Orbit(L1, L2, "2016-01-01T00:00:00Z")
    with pytest.raises(ValueError, match=r"^start_epoch="):
        Orbit(L1, L2, "not a date")


def test_propagation_error_names_time():
    orb = Orbit(L1, L2, EPOCH)
    with pytest.raises(ValueError, match=r"^t_s=.*SGP4 error"):
        orb.state(np.array([0.0, 3 * 365 * 86400.0]))
