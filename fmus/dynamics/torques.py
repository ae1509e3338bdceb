"""External torques on the CubeSat, body frame B (thesis §2.3.2–2.3.5).

All functions take and return body-frame components in SI units. Scalar
versions (3-sequences of floats → tuple of floats) are written in plain Python
because they are called inside every Runge–Kutta stage, where NumPy's per-call
overhead on 3-vectors dominates; the ``*_array`` helpers are vectorised
(N, 3) versions for tests and post-processing.
"""
from __future__ import annotations

import math

import numpy as np

from .constants import AU_M, C_LIGHT_MPS, JD_J2000, MU_E_M3PS2, R_EARTH_M, SOLAR_FLUX_WPM2


def clip_dipole(m_cmd_B_Am2, m_max_Am2: float) -> tuple[float, float, float]:
    """Per-axis saturation of the commanded dipole at ±m_max (magnetorquer limit, §2.3.2)."""
    if type(m_cmd_B_Am2) is tuple and len(m_cmd_B_Am2) == 3:      # fast path (plant inner loop)
        x, y, z = m_cmd_B_Am2
        lo = -m_max_Am2
        return (min(max(float(x), lo), m_max_Am2), min(max(float(y), lo), m_max_Am2),
                min(max(float(z), lo), m_max_Am2))
    return tuple(min(max(float(c), -m_max_Am2), m_max_Am2) for c in m_cmd_B_Am2)


def magnetic(m_B_Am2, b_B_T) -> tuple[float, float, float]:
    """Magnetic control torque τ = M × B (thesis eq 2.18 / 2.19), N·m."""
    mx, my, mz = m_B_Am2
    bx, by, bz = b_B_T
    return (my * bz - mz * by, mz * bx - mx * bz, mx * by - my * bx)


def gravity_gradient(r_B_m, inertia_B_kgm2) -> tuple[float, float, float]:
    """Gravity-gradient torque, thesis eq 2.23, N·m.

    τ = 3 μ_E / |R|^5 · [R_y R_z (I_z − I_y), R_x R_z (I_x − I_z), R_x R_y (I_y − I_x)],
    R = Earth-to-spacecraft position in body axes (the sign of R cancels), I the
    principal moments. Equivalent to 3μ/|R|^5 · R × (I R).
    """
    x, y, z = r_B_m
    ix, iy, iz = inertia_B_kgm2
    r2 = x * x + y * y + z * z
    k = 3.0 * MU_E_M3PS2 / (r2 * r2 * math.sqrt(r2))
    return (k * y * z * (iz - iy), k * x * z * (ix - iz), k * x * y * (iy - ix))


def gravity_gradient_bound(r_m: float, inertia_B_kgm2) -> float:
    """Conservative bound of |τ_gg|, thesis eq 2.24: 3 μ_E / |R|^3 · ΔI_max."""
    i = inertia_B_kgm2
    d = max(abs(i[1] - i[2]), abs(i[0] - i[2]), abs(i[1] - i[0]))
    return 3.0 * MU_E_M3PS2 / r_m ** 3 * d


def aerodynamic(v_rel_B_mps, rho_kgpm3: float, drag_coefficient: float,
                face_area_B_m2, cp_offset_B_m) -> tuple[float, float, float]:
    """Aerodynamic drag torque, thesis eq 2.20–2.21 *as printed*, N·m.

    Reading of eq 2.21: a one-dimensional drag force acts independently along
    each body axis i (eq 2.20),

        F_i = −½ ρ V_i² S_i C_D · V_i/|V|  = −½ ρ C_D S_i V_i³ / |V|,

    with V the spacecraft velocity relative to the atmosphere (the atmosphere
    co-rotates with the Earth: V = v_N − ω_E × r_N, rotated into B), V_i its body
    components, S_i the face area seen along axis i, and the torque is
    τ = δ × F with δ the centre-of-pressure offset from the centre of mass
    (eq 2.21's determinant). Note the printed V_i³/|V| (not V_i|V_i|): the force
    is not parallel to −V unless V is along a body axis; this is kept because it
    is the thesis model.
    """
    vx, vy, vz = v_rel_B_mps
    vn = math.sqrt(vx * vx + vy * vy + vz * vz)
    if vn == 0.0:
        return (0.0, 0.0, 0.0)
    sx, sy, sz = face_area_B_m2
    k = -0.5 * rho_kgpm3 * drag_coefficient / vn
    fx, fy, fz = k * sx * vx ** 3, k * sy * vy ** 3, k * sz * vz ** 3
    dx, dy, dz = cp_offset_B_m
    return (dy * fz - dz * fy, dz * fx - dx * fz, dx * fy - dy * fx)


def sun_position_N_m(jd, fr=0.0) -> np.ndarray:
    """Low-precision geocentric Sun position (m), mean equator/equinox of date ≈ TEME.

    Vallado Algorithm 29 (Astronomical Almanac low-precision formulas, ~0.01°):
    λ_M = 280.460° + 36000.771° T, M = 357.5291092° + 35999.05034° T,
    λ = λ_M + 1.914666471° sin M + 0.019994643° sin 2M,
    ε = 23.439291° − 0.0130042° T, r = 1.000140612 − 0.016708617 cos M
    − 0.000139589 cos 2M (AU), T in Julian centuries (UT1 ≈ TDB here).
    Vectorised over (jd, fr); returns (N, 3).
    """
    t = ((np.atleast_1d(np.asarray(jd, dtype=float)) - JD_J2000) + np.asarray(fr, dtype=float)) / 36525.0
    lam_m = np.radians(280.460 + 36000.771 * t)
    m = np.radians(357.5291092 + 35999.05034 * t)
    lam = lam_m + np.radians(1.914666471 * np.sin(m) + 0.019994643 * np.sin(2 * m))
    eps = np.radians(23.439291 - 0.0130042 * t)
    r_au = 1.000140612 - 0.016708617 * np.cos(m) - 0.000139589 * np.cos(2 * m)
    out = np.stack([np.cos(lam), np.cos(eps) * np.sin(lam), np.sin(eps) * np.sin(lam)], axis=-1)
    return out * (r_au * AU_M)[:, None]


def sunlit_fraction(r_N_m, r_sun_N_m) -> np.ndarray:
    """Cylindrical Earth shadow: 0 in the shadow cylinder of radius R_E behind the Earth, else 1.

    Vectorised over (N, 3) inputs.
    """
    r = np.atleast_2d(r_N_m)
    s = np.atleast_2d(r_sun_N_m)
    u = s / np.linalg.norm(s, axis=1, keepdims=True)
    along = np.sum(r * u, axis=1)
    perp2 = np.sum(r * r, axis=1) - along ** 2
    return np.where((along < 0.0) & (perp2 < R_EARTH_M ** 2), 0.0, 1.0)


def solar_pressure(sun_B_unit, lit: float, face_area_B_m2, cp_offset_B_m,
                   flux_Wpm2: float = SOLAR_FLUX_WPM2) -> tuple[float, float, float]:
    """Solar radiation pressure torque, thesis eq 2.22, N·m (optional extra).

    Eq 2.22, F = 2 F_e/c · S, for perfectly specular reflection at normal
    incidence. Applied per body axis like the drag model: the face whose
    normal is ±e_i and which faces the Sun has projected area S_i |s_i| and the
    specular momentum transfer is along its normal with another factor |s_i|, so

        F_i = −2 (F_e/c) S_i s_i |s_i| · lit,

    s the unit spacecraft→Sun vector in B, lit ∈ {0, 1} the shadow factor;
    τ = δ × F at the centre-of-pressure offset δ. F_e is kept at the 1 AU mean
    (the thesis's constant), no distance scaling.
    """
    if lit == 0.0:
        return (0.0, 0.0, 0.0)
    sx, sy, sz = sun_B_unit
    ax, ay, az = face_area_B_m2
    k = -2.0 * flux_Wpm2 / C_LIGHT_MPS * lit
    fx, fy, fz = k * ax * sx * abs(sx), k * ay * sy * abs(sy), k * az * sz * abs(sz)
    dx, dy, dz = cp_offset_B_m
    return (dy * fz - dz * fy, dz * fx - dx * fz, dx * fy - dy * fx)


def gravity_gradient_array(r_B_m, inertia_B_kgm2) -> np.ndarray:
    """Vectorised eq 2.23: r_B_m (N, 3) → τ (N, 3)."""
    r = np.atleast_2d(np.asarray(r_B_m, dtype=float))
    ix, iy, iz = inertia_B_kgm2
    k = 3.0 * MU_E_M3PS2 / np.linalg.norm(r, axis=1) ** 5
    return k[:, None] * np.stack([r[:, 1] * r[:, 2] * (iz - iy), r[:, 0] * r[:, 2] * (ix - iz),
                                  r[:, 0] * r[:, 1] * (iy - ix)], axis=1)
