"""Quaternion algebra, scalar first: q = [w, x, y, z] (thesis eq 2.1).

Conventions (docs/conventions.md):

* ``q_BN`` is the attitude of the body frame B relative to the inertial frame N
  (ECI = TEME).
* Product (thesis eq 2.2): ``q3 = q1 ⊗ q2`` with
  ``w3 = w1 w2 − v1·v2``, ``v3 = w1 v2 + w2 v1 + v1 × v2``.
* ``dcm_BN = to_dcm(q_BN)`` is thesis eq 2.7, the matrix that maps N components
  to B components: ``x_B = dcm_BN @ x_N``.
* Kinematics (thesis eq 2.14): ``dq/dt = ½ q ⊗ [0, ω_B]``.

The functions work on plain float sequences or numpy arrays of shape (4,);
those marked *vectorised* also accept (N, 4).
"""
from __future__ import annotations

import math

import numpy as np


def multiply(q1, q2) -> np.ndarray:
    """Quaternion product q1 ⊗ q2 (thesis eq 2.2). Vectorised over leading axes."""
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    w1, x1, y1, z1 = q1[..., 0], q1[..., 1], q1[..., 2], q1[..., 3]
    w2, x2, y2, z2 = q2[..., 0], q2[..., 1], q2[..., 2], q2[..., 3]
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """Conjugate q* = [w, −v] (thesis eq 2.3). Vectorised."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q) -> np.ndarray:
    """Unit quaternion q/|q|; raises ValueError for a zero or non-finite q. Vectorised."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(q)) or np.any(n == 0.0):
        raise ValueError(f"quaternion {q.tolist()} cannot be normalised")
    return q / n


def to_dcm(q) -> np.ndarray:
    """Direction cosine matrix of thesis eq 2.7 (maps N components to B for q_BN)."""
    w, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
            [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
            [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def to_dcm_array(q) -> np.ndarray:
    """Vectorised eq 2.7: q of shape (N, 4) → dcm of shape (N, 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((q.shape[0], 3, 3))
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y + w * z)
    out[:, 0, 2] = 2 * (x * z - w * y)
    out[:, 1, 0] = 2 * (x * y - w * z)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z + w * x)
    out[:, 2, 0] = 2 * (x * z + w * y)
    out[:, 2, 1] = 2 * (y * z - w * x)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def rotate_to_body(q_BN, v_N) -> np.ndarray:
    """Components in B of a vector given in N: v_B = dcm_BN(q_BN) v_N (eq 2.6/2.7)."""
    return to_dcm(q_BN) @ np.asarray(v_N, dtype=float)


def kinematics(q, omega_B) -> np.ndarray:
    """Quaternion rate dq/dt = ½ Ω(ω) q (thesis eq 2.14) = ½ q ⊗ [0, ω_B]."""
    w, x, y, z = q
    p, r, s = omega_B
    return 0.5 * np.array(
        [
            -x * p - y * r - z * s,
            w * p + y * s - z * r,
            w * r - x * s + z * p,
            w * s + x * r - y * p,
        ]
    )


def error_quaternion(q_d, q) -> np.ndarray:
    """Error quaternion q_err = conj(q_d) ⊗ q (thesis §3.1). Vectorised."""
    return multiply(conjugate(q_d), q)


def error_angle_rad(q_err) -> np.ndarray | float:
    """Attitude error angle θ = 2 acos(|w_err|), the shortest rotation (rad). Vectorised."""
    w = np.clip(np.abs(np.asarray(q_err, dtype=float)[..., 0]), 0.0, 1.0)
    return 2.0 * np.arccos(w)


def from_axis_angle(axis, angle_rad: float) -> np.ndarray:
    """Unit quaternion of a rotation by angle_rad about axis (thesis eq 2.1)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[math.cos(angle_rad / 2)], math.sin(angle_rad / 2) * a])


def to_scalar_last(q) -> np.ndarray:
    """[w, x, y, z] → [x, y, z, w] (the order rerun and SciPy use). Vectorised."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


# --------------------------------------------------------------------------
# Scalar fast paths (plain floats, no NumPy): for the inner loop of the plant's
# Runge–Kutta stages, where NumPy's per-call overhead on 3- and 4-vectors costs
# more than the arithmetic. Same conventions as the functions above.

def dcm_scalar(w: float, x: float, y: float, z: float) -> tuple:
    """Row-major entries (d00, d01, d02, d10, …, d22) of eq 2.7 for q/|q|.

    Homogeneous form of :func:`to_dcm` divided by |q|², so q need not be unit
    (an RK4 stage's intermediate quaternion is not): for a unit q it equals
    ``to_dcm(q)`` to rounding. Raises ZeroDivisionError for q = 0.
    """
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    s = 1.0 / (ww + xx + yy + zz)
    t = 2.0 * s
    xy, wz, xz, wy, yz, wx = x * y, w * z, x * z, w * y, y * z, w * x
    return ((ww + xx - yy - zz) * s, (xy + wz) * t, (xz - wy) * t,
            (xy - wz) * t, (ww - xx + yy - zz) * s, (yz + wx) * t,
            (xz + wy) * t, (yz - wx) * t, (ww - xx - yy + zz) * s)


def rotate_to_body_scalar(q_BN, v_N) -> tuple:
    """Scalar :func:`rotate_to_body`: v_B = dcm_BN(q_BN/|q_BN|) v_N as a tuple of floats."""
    d00, d01, d02, d10, d11, d12, d20, d21, d22 = dcm_scalar(*q_BN)
    x, y, z = v_N
    return (d00 * x + d01 * y + d02 * z, d10 * x + d11 * y + d12 * z, d20 * x + d21 * y + d22 * z)


def kinematics_scalar(w: float, x: float, y: float, z: float,
                      p: float, r: float, s: float) -> tuple:
    """Scalar :func:`kinematics`: (ẇ, ẋ, ẏ, ż) = ½ q ⊗ [0, ω] for q = (w, x, y, z), ω = (p, r, s)."""
    return (-0.5 * (x * p + y * r + z * s), 0.5 * (w * p + y * s - z * r),
            0.5 * (w * r - x * s + z * p), 0.5 * (w * s + x * r - y * p))


def multiply_scalar(a, b) -> tuple:
    """Scalar :func:`multiply`: a ⊗ b for two 4-sequences of floats (eq 2.2)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def error_quaternion_scalar(q_d, q) -> tuple:
    """Scalar :func:`error_quaternion`: conj(q_d) ⊗ q for two 4-sequences of floats (thesis §3.1; the same
    floats as the array form, whose conjugate multiplies by [1, −1, −1, −1])."""
    w, x, y, z = q_d
    return multiply_scalar((w, -x, -y, -z), q)


def normalize_scalar(q) -> tuple:
    """Scalar :func:`normalize` of a 4-sequence of floats: q/|q| as a tuple of the same floats (|q|² summed
    left to right, as np.linalg.norm sums one quaternion: tests/test_control_fast_paths.py); the same
    ValueError for a zero or non-finite q."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(w) and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)) or n == 0.0:
        raise ValueError(f"quaternion {[w, x, y, z]} cannot be normalised")
    return (w / n, x / n, y / n, z / n)


def error_angle_rad_w(w_err: float):
    """:func:`error_angle_rad` of one error quaternion from its scalar part w_err (a float): the same value
    (NumPy's arccos, which is not libm's on every machine), as a NumPy float."""
    a = abs(w_err)
    return 2.0 * np.arccos(1.0 if a > 1.0 else a)


def error_angle_rad_scalar(q_d, q) -> float:
    """Scalar :func:`error_angle_rad` of :func:`error_quaternion` (q_d, q) for a unit q_d (rad).

    w_err = (conj(q_d) ⊗ q)_w = q_d · q, so θ = 2 acos(min(1, |q_d · q|)): one row of a trace
    without NumPy's per-call overhead (the master computes it at every communication point).
    """
    w = q_d[0] * q[0] + q_d[1] * q[1] + q_d[2] * q[2] + q_d[3] * q[3]
    return 2.0 * math.acos(min(1.0, abs(w)))


def exp_scalar(vx: float, vy: float, vz: float) -> tuple:
    """Unit quaternion of the rotation vector v (angle |v| about v/|v|): [cos(|v|/2), sin(|v|/2) v/|v|].

    ``q ⊗ exp_scalar(ω h)`` is the exact solution of eq 2.14 after a time h at a
    constant body rate ω. Series form below |v| = 1e-4 (error < 1e-18).
    """
    a2 = vx * vx + vy * vy + vz * vz
    if a2 < 1e-8:
        c = 1.0 - a2 / 8.0
        s = 0.5 - a2 / 48.0
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return (c, s * vx, s * vy, s * vz)
