"""The controllers' plain-float paths against their numpy references, bit for bit.

``SampledController`` measures with plain floats (``quat.normalize_scalar``, ``multiply_scalar``,
``error_vector_floats``, the float branch of ``saturate``, ``error_angle_rad_w``, ``PDLaw.torque_floats``)
and takes its inputs as one flat tuple (``sample_flat``). Each piece is compared here with the numpy
function it stands for, on random and edge values (signed zeros, |w| > 1, ties at the limits, NaN,
infinities), and the whole measurement with the array code it replaced (``_measure_reference``
below, the previous ``SampledController._measure``) for the PD, LQR and fuzzy laws, both error
signs and both saturation styles. Also the FMU base's cached fmi2SetReal (same stores, same error).
"""
from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from fmus.common import quaternion as quat
from fmus.control.error_vector import error_vector, error_vector_floats
from fmus.control.projection import dipole_from_torque, saturate
from fmus.controller_fuzzy.law import make_fuzzy_controller
from fmus.controller_lqr.law import make_lqr_controller
from fmus.controller_pd.law import PDLaw, make_pd_controller, pd_torque, pd_torque_floats

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.04, -0.04, 2.5e-7, -3e-5, 1e-300, 1e300, 5e-324]


def _bits(x):
    return np.asarray(x, dtype=float).tobytes()


def _random_quaternions(rng, n):
    q = rng.standard_normal((n, 4)) * np.exp(rng.uniform(-20.0, 20.0, (n, 1)))
    q[rng.random((n, 4)) < 0.05] = 0.0
    q[rng.random((n, 4)) < 0.02] = -0.0
    return q


def test_normalize_scalar_equals_normalize():
    rng = np.random.default_rng(11)
    qs = np.concatenate([_random_quaternions(rng, 20000),
                         rng.standard_normal((4000, 4)) * np.exp(rng.uniform(-400.0, 400.0, (4000, 1)))])
    for q in qs:   # the large and tiny ones: |q|² overflows to inf (q/|q| = ±0) or underflows to 0 (an error)
        try:
            with np.errstate(over="ignore"):
                ref = ("ok", _bits(quat.normalize(q)))
        except ValueError as exc:
            ref = ("error", str(exc))
        try:
            got = quat.normalize_scalar(tuple(q.tolist()))
            assert all(type(c) is float for c in got)
            got = ("ok", _bits(got))
        except ValueError as exc:
            got = ("error", str(exc))
        assert got == ref, q


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (0.0, -0.0, 0.0, -0.0), (math.nan, 0.0, 0.0, 1.0),
                               (1.0, math.inf, 0.0, 0.0), (1.0, 0.0, -math.inf, 0.0)])
def test_normalize_scalar_raises_what_normalize_raises(q):
    with pytest.raises(ValueError) as ref:
        quat.normalize(np.array(q))
    with pytest.raises(ValueError) as got:
        quat.normalize_scalar(q)
    assert str(got.value) == str(ref.value)


def test_error_angle_from_w_equals_error_angle_rad():
    rng = np.random.default_rng(12)
    ws = np.concatenate([rng.uniform(-1.0, 1.0, 20000), rng.uniform(-1.0 - 1e-12, 1.0 + 1e-12, 2000),
                         [0.0, -0.0, 1.0, -1.0, 1.0 + 2e-16, -1.0 - 2e-16, 1e-300, math.nan, math.inf]])
    for w in ws.tolist():
        ref = quat.error_angle_rad(np.array([w, 0.1, 0.2, 0.3]))
        got = quat.error_angle_rad_w(w)
        assert _bits(got) == _bits(ref), w
        assert math.degrees(float(got)) == math.degrees(float(ref)) or math.isnan(w)


@pytest.mark.parametrize("sign", ["shortest", "raw"])
def test_error_vector_floats_equals_error_vector(sign):
    rng = np.random.default_rng(13)
    for q in _random_quaternions(rng, 3000).tolist() + [[-0.0, 1.0, -0.0, 0.0], [-1e-300, 0.0, -0.0, 1.0]]:
        assert _bits(error_vector_floats(q, sign)) == _bits(error_vector(q, sign)), q
    with pytest.raises(ValueError, match="error_sign='x'"):
        error_vector_floats((1.0, 0.0, 0.0, 0.0), "x")


def test_saturate_clip_float_branch_equals_np_clip():
    rng = np.random.default_rng(14)
    cases = [rng.choice(SPECIAL + [math.nan, math.inf, -math.inf, 0.04000000000000001], 3) for _ in range(3000)]
    cases += list(rng.standard_normal((3000, 3)) * 0.05)
    for m_max in (0.04, 1e-300, 5e-324, 1e300):
        for m in cases:
            m = np.asarray(m, dtype=float)
            ref = np.clip(m, -m_max, m_max)
            got = saturate(m, m_max, "clip")
            assert _bits(got) == _bits(ref), (m, m_max)


def test_pd_torque_floats_equals_pd_torque():
    rng = np.random.default_rng(15)
    law = PDLaw()
    for _ in range(3000):
        v, w = rng.standard_normal(3) * 0.5, rng.standard_normal(3) * 1e-2
        ref = pd_torque(law.P, law.D, law._I, v, w)
        got, diag = law.torque_floats(tuple(v.tolist()), tuple(w.tolist()), None, None)
        assert _bits(got) == _bits(ref) and diag == {}
        assert _bits(pd_torque_floats(3, 0.5, law._I.tolist(), v.tolist(), w.tolist())) == \
            _bits(pd_torque(3, 0.5, law._I, v, w))


def _measure_reference(ctrl, q, w, b):
    """The array form of the measurement (SampledController._measure before the float path)."""
    q, w, b = np.array(q), np.array(w), np.array(b)
    q_err = quat.error_quaternion(ctrl.q_d, quat.normalize(q))
    v_err = error_vector(q_err, ctrl.settings.error_sign)
    tau_des, diag = ctrl.law.torque(v_err, w, q_err, b)
    m = dipole_from_torque(tau_des, b)
    st = ctrl.settings
    m_on = np.clip(m, -st.m_max_Am2, st.m_max_Am2) if st.saturation == "clip" else saturate(m, st.m_max_Am2, "scale")
    return {"m_on_B": m_on, "q_err": q_err, "theta_err_deg": math.degrees(float(quat.error_angle_rad(q_err))),
            "tau_des_B": np.asarray(tau_des, dtype=float), "diag": dict(diag), "zero_field": not np.any(b)}


CONTROLLERS = {
    "pd": lambda **s: make_pd_controller(**s),
    "lqr": lambda **s: make_lqr_controller(**s),
    "fuzzy": lambda **s: make_fuzzy_controller(**s),
}


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
@pytest.mark.parametrize("error_sign", ["shortest", "raw"])
@pytest.mark.parametrize("saturation", ["clip", "scale"])
def test_measurement_equals_the_array_reference(kind, error_sign, saturation):
    rng = np.random.default_rng(zlib.crc32(f"{kind} {error_sign} {saturation}".encode()))
    ctrl = CONTROLLERS[kind](error_sign=error_sign, saturation=saturation, q_desired=(0.9679, 0.0, 0.1, -0.2306))
    n = 60 if kind == "fuzzy" else 400
    for i in range(n):
        q = tuple(rng.standard_normal(4).tolist())
        w = tuple((rng.standard_normal(3) * 10.0 ** rng.uniform(-5, -1)).tolist())
        b = tuple((rng.standard_normal(3) * 3e-5).tolist()) if i % 17 else (0.0, -0.0, 0.0)
        ref = _measure_reference(ctrl, q, w, b)
        ctrl._measure(q, w, b)
        s = ctrl.state
        for key in ("m_on_B", "q_err", "tau_des_B"):
            assert type(getattr(s, key)) is np.ndarray and _bits(getattr(s, key)) == _bits(ref[key]), (key, i)
        assert s.theta_err_deg == ref["theta_err_deg"] and type(s.theta_err_deg) is float
        assert s.diag == ref["diag"] and s.zero_field == ref["zero_field"]


def test_sample_flat_equals_sample():
    rng = np.random.default_rng(16)
    a, b = make_pd_controller(), make_pd_controller()
    t = 0.0
    for k in range(700):
        u = rng.standard_normal(10) * np.array([1, 1, 1, 1, 1e-3, 1e-3, 1e-3, 3e-5, 3e-5, 3e-5])
        a.sample(t, u[:4], list(u[4:7]), tuple(u[7:]))
        b.sample_flat(t, tuple(u.tolist()))
        if k % 3 == 0:   # fresher inputs at the same instant redo the measurement
            u = u * 1.01
            a.sample(t, u[:4], u[4:7], u[7:])
            b.sample_flat(t, u)
        sa, sb = a.state, b.state
        assert (sa.last_cycle, sa.t_measured_s, sa.measured_inputs, sa.t_next_switch_s) == \
            (sb.last_cycle, sb.t_measured_s, sb.measured_inputs, sb.t_next_switch_s)
        assert all(type(x) is float for x in sb.measured_inputs)
        assert _bits(sa.m_cmd_B) == _bits(sb.m_cmd_B) and _bits(sa.q_err) == _bits(sb.q_err)
        t += 10.0
    with pytest.raises(ValueError, match="expected q_BN"):
        b.sample_flat(t, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"omega_BN_B=\[0.0, nan, 0.0\]: must be finite"):
        b.sample_flat(t, (1.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0, 1e-5, 0.0, 0.0))


def test_cached_set_real_stores_and_rejects_as_before():
    from fmus.controller_pd.slave import CubeSatPDController

    s = CubeSatPDController(instance_name="c", resources=".")
    vr = {v.name: v.value_reference for v in s.vars.values()}
    refs = [vr["q_BN_w"], vr["b_B_x"], vr["omega_BN_B_z"]]
    for values in ([0.5, 2e-5, 1e-3], [0.25, -3e-5, -1e-3]):   # the second set reuses the cached names
        s.set_real(refs, values)
        assert (s.values["q_BN_w"], s.values["b_B_x"], s.values["omega_BN_B_z"]) == tuple(values)
    bad = [vr["q_BN_x"], vr["m_cmd_B_x"], vr["q_BN_y"]]        # an output in the middle
    for _ in range(2):
        s.log_queue.clear()
        s.set_real(bad, [0.125, 1.0, 0.75])
        assert s.values["q_BN_x"] == 0.125 and s.values["q_BN_y"] != 0.75 and s.values["m_cmd_B_x"] != 1.0
        assert [m.msg for m in s.log_queue] == [
            f"c: fmi2SetReal: TypeError('Variable with valueReference={vr['m_cmd_B_x']} is not a settable Real')"]
    assert tuple(bad) not in s._real_setters and not s.failed


def test_error_quaternion_scalar_equals_error_quaternion():
    rng = np.random.default_rng(13)
    for q_d, q in zip(_random_quaternions(rng, 5000), _random_quaternions(rng, 5000)):
        got = quat.error_quaternion_scalar(tuple(q_d.tolist()), tuple(q.tolist()))
        assert all(type(c) is float for c in got)
        assert _bits(got) == _bits(quat.error_quaternion(q_d, q))
