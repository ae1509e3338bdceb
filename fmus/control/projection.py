"""Magnetorquer command from a desired torque (thesis eq 3.9) and saturation.

With the dipole M constrained to the plane perpendicular to B, the torque
τ = M × B (eq 2.18) equals the component of τ_des perpendicular to B when

    M = B × τ_des / |B|²                                   (eq 3.9)

The component of τ_des along B cannot be produced by magnetic actuation.
"""
from __future__ import annotations

import numpy as np

SATURATION_STYLES = ("clip", "scale")


def dipole_from_torque(tau_des_B_Nm, b_B_T) -> np.ndarray:
    """Eq 3.9: M = B × τ_des / |B|² (A m²). Zero field → zero dipole."""
    b = np.asarray(b_B_T, dtype=float)
    tau = np.asarray(tau_des_B_Nm, dtype=float)
    b2 = float(b @ b)
    if b2 == 0.0:
        return np.zeros(3)
    if b.shape == (3,) and tau.shape == (3,):   # np.cross(b, tau) / b2 in plain floats: the same operations
        bx, by, bz = b.tolist()
        tx, ty, tz = tau.tolist()
        return np.array(((by * tz - bz * ty) / b2, (bz * tx - bx * tz) / b2, (bx * ty - by * tx) / b2))
    return np.cross(b, tau) / b2


def saturate(m_B_Am2, m_max_Am2: float, style: str = "clip") -> np.ndarray:
    """Limit a dipole to |m_i| ≤ m_max per axis.

    ``clip`` clips each axis independently (changes the direction, keeps M's
    in-limit axes); ``scale`` scales the whole vector so its largest axis is
    m_max (keeps the direction, so M stays perpendicular to B).
    """
    m = np.asarray(m_B_Am2, dtype=float)
    if style == "clip":
        if m.shape == (3,) and type(m_max_Am2) is float and m_max_Am2 > 0.0:   # np.clip in floats: the same values
            lo = -m_max_Am2
            return np.array([m_max_Am2 if c > m_max_Am2 else (lo if c < lo else c) for c in m.tolist()])
        return np.clip(m, -m_max_Am2, m_max_Am2)
    if style == "scale":
        peak = float(np.max(np.abs(m)))
        return m if peak <= m_max_Am2 else m * (m_max_Am2 / peak)
    raise ValueError(f"saturation={style!r}: must be one of {SATURATION_STYLES}")
