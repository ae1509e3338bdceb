"""International Geomagnetic Reference Field, degree 13 (thesis §2.5.1, Appendix A).

Coefficients: IGRF-14 (IAGA V-MOD, 2024), file ``data/IGRF14.shc`` (see
``data/README.md``). The .shc table lists g_n^m (m ≥ 0) and h_n^m (rows with
m < 0) in nT at 5-year epochs 1900 … 2025 plus a 2030 column that is the 2025
model advanced with its secular variation (SV) — so linear interpolation in the
decimal year over the table *is* the IGRF rule: interpolation between
consecutive 5-year models and linear SV extrapolation after the last one,
valid up to 2030.0.

Field evaluation (geocentric, spherical Earth, r ≥ 0 from the Earth's centre,
θ = colatitude, φ = east longitude; the thesis calls θ "latitude" but its
formulas are in colatitude):

* Schmidt semi-normalisation factors S_n,m (eqs A.7–A.10) applied to the Gauss
  coefficients, g^{n,m} = S_n,m g_n^m, h^{n,m} = S_n,m h_n^m (eqs A.5–A.6).
* Gauss-normalised associated Legendre functions and their θ-derivatives by the
  recursions A.11–A.18 (K_n,m = ((n−1)² − m²)/((2n−1)(2n−3)), K_1,m = 0).
* cos(mφ), sin(mφ) by the recursions A.19–A.20.
* B_r, B_θ, B_φ by eqs A.2–A.4 (B_r outward, B_θ southward, B_φ eastward), nT.

Vectorised over points (and per-point dates). At the geographic poles the
B_φ term 1/sin θ is evaluated with sin θ clamped to 1e-10 (no orbit in this
project passes within ~1 mm of the pole axis).
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .constants import R_IGRF_REF_M

NMAX = 13
DATA_FILE = Path(__file__).parent / "data" / "IGRF14.shc"


@functools.lru_cache(maxsize=None)
def load_coefficients(path: str | None = None):
    """Read an .shc table → (epochs (T,), g (T, N+1, N+1), h (T, N+1, N+1)) in nT.

    g[:, n, m] = g_n^m, h[:, n, m] = h_n^m; unused entries are zero.
    """
    p = Path(path) if path is not None else DATA_FILE
    header = None
    epochs = None
    rows = []
    with open(p, "r", encoding="ascii") as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            if header is None:
                header = [float(x) for x in line.split()]
                continue
            if epochs is None:
                epochs = np.array([float(x) for x in line.split()])
                continue
            parts = line.split()
            rows.append((int(parts[0]), int(parts[1]), [float(x) for x in parts[2:]]))
    nmax = max(n for n, _, _ in rows)
    g = np.zeros((len(epochs), nmax + 1, nmax + 1))
    h = np.zeros_like(g)
    for n, m, vals in rows:
        if len(vals) != len(epochs):
            raise ValueError(f"{p}: row n={n} m={m} has {len(vals)} values, expected {len(epochs)}")
        if m >= 0:
            g[:, n, m] = vals
        else:
            h[:, n, -m] = vals
    return epochs, g, h


def schmidt_factors(nmax: int = NMAX) -> np.ndarray:
    """S_n,m of eqs A.7–A.10 (Wertz's form): S_0,0 = 1,
    S_n,0 = S_n−1,0 (2n−1)/n,  S_n,m = S_n,m−1 sqrt((n−m+1)(δ_m^1 + 1)/(n+m))."""
    S = np.zeros((nmax + 1, nmax + 1))
    S[0, 0] = 1.0
    for n in range(1, nmax + 1):
        S[n, 0] = S[n - 1, 0] * (2.0 * n - 1.0) / n
        for m in range(1, n + 1):
            S[n, m] = S[n, m - 1] * np.sqrt((n - m + 1.0) * ((m == 1) + 1.0) / (n + m))
    return S


def k_factors(nmax: int = NMAX) -> np.ndarray:
    """K_n,m of eqs A.11–A.12 (zero for n = 1 and for m ≥ n)."""
    K = np.zeros((nmax + 1, nmax + 1))
    for n in range(2, nmax + 1):
        for m in range(0, n):
            K[n, m] = ((n - 1.0) ** 2 - m * m) / ((2.0 * n - 1.0) * (2.0 * n - 3.0))
    return K


@functools.lru_cache(maxsize=None)
def _model(nmax: int = NMAX):
    epochs, g, h = load_coefficients()
    S = schmidt_factors(g.shape[1] - 1)
    gs = (g * S)[:, : nmax + 1, : nmax + 1]  # eq A.5
    hs = (h * S)[:, : nmax + 1, : nmax + 1]  # eq A.6
    dg = np.diff(gs, axis=0) / np.diff(epochs)[:, None, None]
    dh = np.diff(hs, axis=0) / np.diff(epochs)[:, None, None]
    return epochs, gs, hs, dg, dh, k_factors(nmax)


def coefficients_at(decimal_year, nmax: int = NMAX):
    """Schmidt-scaled g^{n,m}, h^{n,m} (nT) at the given decimal year(s), shape (N, n+1, n+1).

    Linear in time between table epochs (5-year models, then SV to 2030).
    Raises ValueError outside the table (1900.0 … 2030.0).
    """
    epochs, gs, hs, dg, dh, _ = _model(nmax)
    y = np.atleast_1d(np.asarray(decimal_year, dtype=float))
    if not np.all(np.isfinite(y)) or np.any(y < epochs[0]) or np.any(y > epochs[-1]):
        bad = y[~(np.isfinite(y) & (y >= epochs[0]) & (y <= epochs[-1]))][0]
        raise ValueError(f"decimal_year={bad!r}: outside the IGRF-14 validity "
                         f"{epochs[0]:.1f}–{epochs[-1]:.1f}")
    i = np.clip(np.searchsorted(epochs, y, side="right") - 1, 0, len(epochs) - 2)
    dt = (y - epochs[i])[:, None, None]
    return gs[i] + dt * dg[i], hs[i] + dt * dh[i]


def legendre(theta_rad, nmax: int = NMAX):
    """Gauss-normalised P_n,m(θ) and dP_n,m/dθ by eqs A.13–A.18, shape (N, n+1, n+1)."""
    _, _, _, _, _, K = _model(nmax)
    th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    st = np.sin(th)[:, None]
    ct = np.cos(th)[:, None]
    npts = th.shape[0]
    P = np.zeros((npts, nmax + 1, nmax + 1))
    dP = np.zeros_like(P)
    P[:, 0, 0] = 1.0                                   # A.13 (A.16: dP_0,0 = 0)
    for n in range(1, nmax + 1):
        # A.14 / A.17 (diagonal)
        P[:, n, n] = st[:, 0] * P[:, n - 1, n - 1]
        dP[:, n, n] = st[:, 0] * dP[:, n - 1, n - 1] + ct[:, 0] * P[:, n - 1, n - 1]
        # A.15 / A.18 (m < n); K_1,m = 0 (A.12), so the n−2 row is not needed for n = 1
        if n == 1:
            P[:, 1, :1] = ct * P[:, 0, :1]
            dP[:, 1, :1] = ct * dP[:, 0, :1] - st * P[:, 0, :1]
        else:
            k = K[n, :n]
            P[:, n, :n] = ct * P[:, n - 1, :n] - k * P[:, n - 2, :n]
            dP[:, n, :n] = ct * dP[:, n - 1, :n] - st * P[:, n - 1, :n] - k * dP[:, n - 2, :n]
    return P, dP


def field_spherical_nT(r_m, theta_rad, phi_rad, decimal_year, nmax: int = NMAX):
    """Geocentric IGRF field (eqs A.2–A.4): (B_r, B_θ, B_φ) in nT, each shape (N,).

    r_m: radius (m); theta_rad: colatitude; phi_rad: east longitude;
    decimal_year: scalar or per point. Vectorised over points.
    """
    r = np.atleast_1d(np.asarray(r_m, dtype=float))
    th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    ph = np.atleast_1d(np.asarray(phi_rad, dtype=float))
    r, th, ph = np.broadcast_arrays(r, th, ph)
    npts = r.shape[0]
    y = np.broadcast_to(np.atleast_1d(np.asarray(decimal_year, dtype=float)), (npts,))
    g, h = coefficients_at(y, nmax)
    if g.shape[0] == 1 and npts > 1:
        g, h = g[0], h[0]
    P, dP = legendre(th, nmax)
    # cos(mφ), sin(mφ) by eqs A.19–A.20
    cm = np.empty((npts, nmax + 1))
    sm = np.empty((npts, nmax + 1))
    c1, s1 = np.cos(ph), np.sin(ph)
    cm[:, 0], sm[:, 0] = 1.0, 0.0
    for m in range(1, nmax + 1):
        cm[:, m] = cm[:, m - 1] * c1 - sm[:, m - 1] * s1
        sm[:, m] = sm[:, m - 1] * c1 + cm[:, m - 1] * s1
    n = np.arange(nmax + 1)
    m = n
    ar = (R_IGRF_REF_M / r)[:, None] ** (n + 2)          # (a/r)^(n+2), (N, n+1)
    cm3, sm3 = cm[:, None, :], sm[:, None, :]
    gc_hs = g * cm3 + h * sm3                              # g cos mφ + h sin mφ
    hc_gs = m * (h * cm3 - g * sm3)                        # m(−g sin mφ + h cos mφ)
    br = np.einsum("in,inm->i", ar * (n + 1), gc_hs * P)                    # A.2
    bt = -np.einsum("in,inm->i", ar, gc_hs * dP)                            # A.3
    st = np.sin(th)
    st = np.where(np.abs(st) < 1e-10, np.copysign(1e-10, st), st)
    bp = -np.einsum("in,inm->i", ar, hc_gs * P) / st                        # A.4
    return br, bt, bp


def field_ecef_T(r_E_m, decimal_year, nmax: int = NMAX) -> np.ndarray:
    """IGRF field vector in ECEF (T) at ECEF positions r_E_m (N, 3) (m). Returns (N, 3)."""
    x = np.atleast_2d(np.asarray(r_E_m, dtype=float))
    rho2 = x[:, 0] ** 2 + x[:, 1] ** 2
    r = np.sqrt(rho2 + x[:, 2] ** 2)
    rho = np.sqrt(rho2)
    th = np.arctan2(rho, x[:, 2])
    ph = np.arctan2(x[:, 1], x[:, 0])
    br, bt, bp = field_spherical_nT(r, th, ph, decimal_year, nmax)
    st, ct = rho / r, x[:, 2] / r
    cp = np.where(rho > 0, x[:, 0] / np.where(rho > 0, rho, 1.0), 1.0)
    sp = np.where(rho > 0, x[:, 1] / np.where(rho > 0, rho, 1.0), 0.0)
    # e_r = (sθcφ, sθsφ, cθ), e_θ = (cθcφ, cθsφ, −sθ), e_φ = (−sφ, cφ, 0)
    out = np.empty_like(x)
    out[:, 0] = (br * st + bt * ct) * cp - bp * sp
    out[:, 1] = (br * st + bt * ct) * sp + bp * cp
    out[:, 2] = br * ct - bt * st
    return out * 1e-9
