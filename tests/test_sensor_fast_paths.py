"""The float fast paths of the sensor/estimator models (what their FMU wrappers call) against the general paths.

``finite_floats`` accepts a tuple of 3 or 4 floats without numpy and without generators: the same
result and the same error as ``finite_vector`` (the reference) for finite, signed-zero, huge,
subnormal, NaN and infinite components. ``output_floats`` (what fmus/common/sampled_slave.py
copies into the FMU variables) equals ``outputs()`` bit for bit along a seeded run of each model.
The sun sensors' ``ndarray.dot`` equals the reference's ``q @ q``; ``NoiseStream.address`` points at
the rows ``rows()`` returns (what the packed kernels read).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.estimator.estimator import AttitudeEstimator, EstimatorParameters
from fmus.sensors.errors import finite_floats, finite_vector
from fmus.sensors.gyro import RateGyro
from fmus.sensors.magnetometer import Magnetometer
from fmus.sensors.sun_sensor import CoarseSunSensors

SPECIAL = [0.0, -0.0, 1.0, -2.5e-7, 1e308, -1e308, 5e-324, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("n", [3, 4])
def test_finite_floats_fast_path_matches_finite_vector(n):
    rng = np.random.default_rng(3)
    for _ in range(400):
        v = tuple(float(x) for x in rng.choice(SPECIAL, n))
        try:
            ref = ("ok", tuple(finite_vector("x_B", v, n).tolist()))
        except ValueError as exc:
            ref = ("error", str(exc))
        try:
            got = ("ok", finite_floats("x_B", v, n))
        except ValueError as exc:
            got = ("error", str(exc))
        assert got[0] == ref[0], v
        if got[0] == "ok":
            assert got[1] == ref[1] and all(type(c) is float for c in got[1])
            assert [math.copysign(1.0, c) for c in got[1]] == [math.copysign(1.0, c) for c in ref[1]]
        else:
            assert got[1] == ref[1]


def test_finite_floats_converts_non_float_components():
    assert finite_floats("x_B", (1, 2, 3)) == (1.0, 2.0, 3.0)
    assert all(type(c) is float for c in finite_floats("x_B", (np.float64(1.0), 2.0, 3.0)))
    with pytest.raises(ValueError, match="x_B"):
        finite_floats("x_B", (1.0, 2.0))


def _same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        x, y = np.asarray(a[k], dtype=float), np.asarray(b[k], dtype=float)
        assert x.shape == y.shape and np.array_equal(x, y), k
        assert np.array_equal(np.signbit(x), np.signbit(y)), k


def test_output_floats_equal_outputs_along_a_run():
    mag, gyro, css = Magnetometer(), RateGyro(), CoarseSunSensors()
    est = AttitudeEstimator(EstimatorParameters())
    for k in range(400):
        t = 10.0 * k
        b = (3e-5 * math.cos(1e-3 * t), 3e-5 * math.sin(1e-3 * t), 1.2e-5)
        w = (1e-3 * math.sin(2e-3 * t), -5e-4, 2e-4)
        q = (math.cos(1e-4 * t), 0.0, math.sin(1e-4 * t), 0.0)
        r = (6.9e6 * math.cos(1.1e-3 * t), 6.9e6 * math.sin(1.1e-3 * t), 0.0)
        mag.evaluate(t, (b, (0.1, 0.0, 0.0)))
        gyro.evaluate(t, (w,))
        css.evaluate(t, (q, r))
        for model in (mag, gyro, css):
            _same(model.output_floats(), model.outputs())
        a, g, s = mag.output_floats(), gyro.output_floats(), css.output_floats()
        est.evaluate(t, (g["omega_gyro_B"], a["b_meas_B_T"], a["t_sample_s"], s["sun_meas_B"], s["sun_valid"],
                         s["t_sample_s"]))
        _same(est.output_floats(), est.outputs())
    assert est.outputs()["valid"] == 1.0           # the run reached the filter's updates


def test_quaternion_dot_equals_matmul():
    """CoarseSunSensors computes q·q with ndarray.dot, the reference with q @ q: both are numpy's BLAS ddot (on this
    machine a fused multiply-add chain, not the sequential float sum), so they agree bit for bit."""
    rng = np.random.default_rng(12)
    q = rng.normal(size=(20000, 4)) * 10.0 ** rng.uniform(-100, 100, (20000, 1))
    q[::7, 1] = -0.0
    for a in q:
        assert a.dot(a) == a @ a


def test_noise_address_points_at_the_rows():
    """NoiseStream.address: the doubles at the address are rows(k0, n), inside a block (no copy), at its edges and
    across blocks (a copy); a negative index is refused as rows() refuses it."""
    import ctypes

    from fmus.sensors.errors import NoiseStream

    s = NoiseStream(5, 6)
    B = NoiseStream.BLOCK
    for k0, n in [(0, 1), (3, 10), (B - 10, 10), (B - 3, 10), (B, 1), (2 * B - 1, 2), (5 * B + 7, 1), (0, 1),
                  (3 * B - 1, B + 2)]:
        owner, addr = s.address(k0, n)
        got = np.ctypeslib.as_array((ctypes.c_double * (6 * n)).from_address(addr)).reshape(n, 6)
        assert np.array_equal(got, s.rows(k0, n)), (k0, n)
        del owner
    with pytest.raises(ValueError, match="sample index -1"):
        s.address(-1, 1)
