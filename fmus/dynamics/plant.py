"""CubeSat attitude plant: orbit, field, torques and rigid-body motion (thesis §2).

``CubeSatPlant`` integrates the rigid-body dynamics (thesis eq 2.17, principal
axes) and quaternion kinematics (eq 2.14, ``q̇ = ½ q ⊗ [0, ω]``) of the 1U
CubeSat under the magnetic control torque (eq 2.18) and the disturbance torques
of §2.3 (gravity gradient eq 2.23, aerodynamic drag eq 2.21, optional solar
pressure eq 2.22), along an SGP4 orbit (§2.5.2) in the IGRF field (§2.5.1).

Integration: classical Runge–Kutta 4 with a rate-adaptive number of equal
substeps. A communication step dt_s is split into

    n = max(ceil(dt_s / max_step_s), ceil(dt_s · |ω| / max_angle_rad))

equal substeps h = dt_s / n, |ω| the body rate at the start of the step (so n
is a deterministic function of the state and dt_s). The first bound resolves
the time variation of the environment (orbit period ~5550 s, gravity gradient
and field along the orbit), the second the rotation of the N-frame vectors in
body axes, which is what limits RK4's accuracy here (the torques are tiny, the
body-frame field and position rotate at |ω|). The quaternion is normalised
after every substep. The step-halving tests in tests/test_dynamics_plant.py
fix the defaults.

Orbit and field do not depend on the attitude, so SGP4 and IGRF are evaluated
for all RK4 nodes t + k·h/2 of a communication step — and, by look-ahead, of
the following steps of the same dt and n — in one vectorised call (IGRF is the
dominant cost, ~9 µs per point). Inside the stages only the rotation of those
N-frame vectors into B depends on the state; the stages are plain-float Python
(NumPy's per-call overhead on 3-vectors would cost more than the arithmetic).

The commanded dipole is clipped per axis at ±m_max and held constant over the
communication step (zero-order hold, §4.3.2).

Frames: N = TEME (thesis ECI), E = ECEF (pseudo Earth-fixed, GMST rotation),
B = body principal axes; ``dcm_BN`` maps N components to B (eq 2.7).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from ..common import quaternion
from . import igrf, torques
from .constants import DAY_S, OMEGA_E_RADPS, R_EARTH_M
from .orbit import Orbit, validate_tle
from .timescale import decimal_year_array, ecef_to_teme, gmst_rad, parse_utc, teme_to_ecef

#: Desired attitude wrt ECI (thesis Table 5.1), scalar first.
Q_D_DESIGN = (0.9679, 0.0, 0.1, -0.2306)
#: Initial error quaternion conj(q_d) ⊗ q0 (thesis Table 5.1, 60.00°).
Q_ERR0_DESIGN = (0.8660, 0.2811, -0.2008, 0.3614)

#: Reconstructed RAIKO (NORAD 38852) element set at the thesis epoch (scenario.md):
#: node and perigee back-propagated with J2 rates from a May 2013 TLE, mean
#: anomaly chosen for an ascending-node start. Reconstructed, not the thesis's TLE.
TLE_LINE1_RAIKO_RECONSTRUCTED = "1 38852U 98067CN  13050.88445773  .00040000  00000-0  38000-3 0  9999"
TLE_LINE2_RAIKO_RECONSTRUCTED = "2 38852  51.6410 325.7682 0013500 294.8127  65.1873 15.58000000 21507"

#: Default RK4 substep (s). Chosen by step halving on the default scenario
#: (see tests/test_dynamics_plant.py and the module report): halving it changes
#: the attitude after 10 h by far less than 0.01°.
DEFAULT_MAX_STEP_S = 1.0

#: Look-ahead of the environment cache: at a cache miss, SGP4/IGRF are evaluated
#: for the nodes of up to this many future steps of the same dt in one call.
DEFAULT_ENV_LOOKAHEAD_STEPS = 64
#: Point budget of one look-ahead evaluation (the per-point cost is flat above ~128).
_LOOKAHEAD_POINTS = 256


def _default_q0() -> tuple:
    q = quaternion.normalize(quaternion.multiply(Q_D_DESIGN, Q_ERR0_DESIGN))
    return tuple(float(c) for c in q)


def _vec(name, value, n):
    """Value as a tuple of n finite floats, else ValueError("name=value: reason")."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: not a vector of {n} numbers") from None
    if arr.shape != (n,):
        raise ValueError(f"{name}={value!r}: must have {n} components, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r}: must be finite (no NaN/inf)")
    return tuple(float(c) for c in arr)


def _scalar(name, value, *, positive=False, nonneg=False):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: not a number") from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise ValueError(f"{name}={value!r}: must be a finite number")
    if positive and not x > 0.0:
        raise ValueError(f"{name}={value!r}: must be > 0")
    if nonneg and not x >= 0.0:
        raise ValueError(f"{name}={value!r}: must be ≥ 0")
    return x


@dataclass
class PlantParameters:
    """Plant parameters; defaults are the scenario.md design case (thesis Tables 1.1, 5.1).

    Units are in the names. ``q0_BN`` is normalised by the plant (the printed
    quaternions are rounded); it must be finite and non-zero.
    """

    inertia_B_kgm2: tuple = (8.817e-4, 9.804e-4, 1.035e-3)   # principal Ix, Iy, Iz (Table 1.1)
    q0_BN: tuple = field(default_factory=_default_q0)          # q_d ⊗ q_err0, normalised
    omega0_BN_B_radps: tuple = (0.001, 0.005, 0.002)           # Table 5.1
    tle_line1: str = TLE_LINE1_RAIKO_RECONSTRUCTED
    tle_line2: str = TLE_LINE2_RAIKO_RECONSTRUCTED
    start_epoch: str = "2013-02-19T21:13:37.147872Z"           # Table 5.1 (UTC)
    gravity_gradient: bool = True
    aero: bool = False
    solar: bool = False
    rho_kgpm3: float = 5.2e-13                                 # §2.3.3, constant density
    drag_coefficient: float = 2.0                              # C_D, §2.3.3
    face_area_B_m2: tuple = (0.01, 0.01, 0.01)                 # S_x, S_y, S_z
    cp_offset_B_m: tuple = (1e-3, 1e-3, 1e-3)                  # δ (scenario.md default)
    m_max_Am2: float = 0.04                                    # per-axis dipole limit (ArduSat)
    max_step_s: float = DEFAULT_MAX_STEP_S                     # RK4 substep limit
    env_lookahead_steps: int = DEFAULT_ENV_LOOKAHEAD_STEPS     # speed only; 1 = no look-ahead

    def validate(self) -> None:
        """Raise ValueError("<field>=<value>: <reason>") for any invalid parameter."""
        inertia = _vec("inertia_B_kgm2", self.inertia_B_kgm2, 3)
        if min(inertia) <= 0.0:
            raise ValueError(f"inertia_B_kgm2={self.inertia_B_kgm2!r}: principal moments must be > 0")
        ix, iy, iz = inertia
        for a, b, c, lbl in ((ix, iy, iz, "Ix + Iy ≥ Iz"), (iy, iz, ix, "Iy + Iz ≥ Ix"),
                             (iz, ix, iy, "Iz + Ix ≥ Iy")):
            if a + b < c * (1.0 - 1e-12):
                raise ValueError(f"inertia_B_kgm2={self.inertia_B_kgm2!r}: violates the triangle "
                                 f"inequality {lbl} (not a physical rigid body)")
        q0 = _vec("q0_BN", self.q0_BN, 4)
        if math.sqrt(sum(c * c for c in q0)) < 1e-12:
            raise ValueError(f"q0_BN={self.q0_BN!r}: zero quaternion cannot be normalised")
        _vec("omega0_BN_B_radps", self.omega0_BN_B_radps, 3)
        for name in ("gravity_gradient", "aero", "solar"):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise ValueError(f"{name}={v!r}: must be a bool")
        _scalar("rho_kgpm3", self.rho_kgpm3, nonneg=True)
        _scalar("drag_coefficient", self.drag_coefficient, nonneg=True)
        area = _vec("face_area_B_m2", self.face_area_B_m2, 3)
        if min(area) < 0.0:
            raise ValueError(f"face_area_B_m2={self.face_area_B_m2!r}: areas must be ≥ 0")
        _vec("cp_offset_B_m", self.cp_offset_B_m, 3)
        _scalar("m_max_Am2", self.m_max_Am2, nonneg=True)
        _scalar("max_step_s", self.max_step_s, positive=True)
        la = self.env_lookahead_steps
        if isinstance(la, bool) or not isinstance(la, (int, np.integer)) or la < 1:
            raise ValueError(f"env_lookahead_steps={la!r}: must be an integer ≥ 1")
        validate_tle(self.tle_line1, self.tle_line2)
        parse_utc(self.start_epoch, "start_epoch")


class CubeSatPlant:
    """Uncontrolled/controlled CubeSat attitude plant (API: docs/architecture.md).

    Attributes ``t_s`` (s since start_epoch), ``q_BN`` (4,), ``omega_BN_B`` (3,)
    are read-only views of the current state (copies).
    """

    def __init__(self, params: PlantParameters | None = None):
        params = PlantParameters() if params is None else params
        params.validate()
        self.params = params
        self.orbit = Orbit(params.tle_line1, params.tle_line2, params.start_epoch)
        self._inertia = _vec("inertia_B_kgm2", params.inertia_B_kgm2, 3)
        self._area = _vec("face_area_B_m2", params.face_area_B_m2, 3)
        self._cp = _vec("cp_offset_B_m", params.cp_offset_B_m, 3)
        self._m_max = float(params.m_max_Am2)
        self._max_step = float(params.max_step_s)
        self._rho = float(params.rho_kgpm3)
        self._cd = float(params.drag_coefficient)
        self._gg = bool(params.gravity_gradient)
        self._aero = bool(params.aero)
        self._solar = bool(params.solar)
        self._jd0, self._fr0 = self.orbit.jd0, self.orbit.fr0
        self._t0_dt = self.orbit.start_dt
        # state
        self._t = 0.0
        self._q = quaternion.normalize(_vec("q0_BN", params.q0_BN, 4))
        self._w = np.array(_vec("omega0_BN_B_radps", params.omega0_BN_B_radps, 3))
        self._m = (0.0, 0.0, 0.0)
        self._env_now = self._environment(np.array([0.0]))
        self._lookahead = int(params.env_lookahead_steps)
        # (t0_s, dt_s) → environment at the 2n+1 RK4 nodes of that step. Entries are
        # never mutated in place, so states share them (shallow copy of the dict).
        self._env_cache: dict = {}

    # ------------------------------------------------------------------ state
    @property
    def t_s(self) -> float:
        return self._t

    @property
    def q_BN(self) -> np.ndarray:
        return self._q.copy()

    @property
    def omega_BN_B(self) -> np.ndarray:
        return self._w.copy()

    @property
    def m_held_B_Am2(self) -> np.ndarray:
        """The (clipped) dipole currently held."""
        return np.array(self._m)

    def get_state(self) -> dict:
        """Everything that determines the next steps and outputs (deep copy)."""
        return {"t_s": self._t, "q_BN": self._q.copy(), "omega_BN_B": self._w.copy(),
                "m_held_B_Am2": self._m, "env_now": copy.deepcopy(self._env_now),
                "env_cache": dict(self._env_cache)}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (continuation is bit-identical)."""
        t = _scalar("t_s", state["t_s"])
        q = np.array(_vec("q_BN", state["q_BN"], 4))
        w = np.array(_vec("omega_BN_B", state["omega_BN_B"], 3))
        m = _vec("m_held_B_Am2", state["m_held_B_Am2"], 3)
        env = state.get("env_now")
        env = copy.deepcopy(env) if env is not None else self._environment(np.array([t]))
        self._t, self._q, self._w, self._m, self._env_now = t, q, w, m, env
        self._env_cache = dict(state.get("env_cache", {}))

    # ------------------------------------------------------------ environment
    def _environment(self, t_s: np.ndarray) -> dict:
        """Attitude-independent quantities at times t_s (N,): orbit, field, Sun (N-frame)."""
        fr = self._fr0 + t_s / DAY_S
        gmst = gmst_rad(np.full(t_s.shape, self._jd0), fr)
        r_N, v_N = self.orbit.state(t_s)
        r_E = teme_to_ecef(r_N, gmst)
        b_E = igrf.field_ecef_T(r_E, decimal_year_array(self._t0_dt, t_s))
        b_N = ecef_to_teme(b_E, gmst)
        # velocity relative to the atmosphere co-rotating with the Earth: v − ω_E ẑ × r
        v_rel_N = v_N.copy()
        v_rel_N[:, 0] += OMEGA_E_RADPS * r_N[:, 1]
        v_rel_N[:, 1] -= OMEGA_E_RADPS * r_N[:, 0]
        env = {"t_s": t_s, "r_N_m": r_N, "v_N_mps": v_N, "v_rel_N_mps": v_rel_N,
               "b_N_T": b_N, "r_E_m": r_E}
        if self._solar:
            s = torques.sun_position_N_m(np.full(t_s.shape, self._jd0), fr) - r_N
            env["sun_N_unit"] = s / np.linalg.norm(s, axis=1, keepdims=True)
            env["lit"] = torques.sunlit_fraction(r_N, s + r_N)
        else:
            env["sun_N_unit"] = np.zeros_like(r_N)
            env["lit"] = np.zeros(t_s.shape)
        # rows per node: b, r, v_rel, sun  → (N, 4, 3); rotated in one matmul per stage
        env["stack_N"] = np.stack([b_N, r_N, v_rel_N, env["sun_N_unit"]], axis=1)
        return env

    def _step_nodes(self, t0: float, dt: float, n: int) -> np.ndarray:
        nodes = t0 + np.arange(2 * n + 1) * (0.5 * (dt / n))
        nodes[-1] = t0 + dt
        return nodes

    def _step_environment(self, t0: float, dt: float, n: int) -> dict:
        """Environment at the RK4 nodes of the step [t0, t0 + dt], from the look-ahead cache.

        On a miss, the nodes of this step and of up to ``env_lookahead_steps − 1``
        following steps of the same dt (start times t0 + dt + dt …, accumulated
        exactly as do_step does) are evaluated in one vectorised call. If that
        batch fails (e.g. SGP4 decay beyond the end of the run), only this step
        is evaluated, so errors are raised for the times actually requested.
        """
        key = (t0, dt)
        env = self._env_cache.pop(key, None)
        if env is not None:
            return env
        self._env_cache = {}
        steps = max(1, min(self._lookahead, _LOOKAHEAD_POINTS // (2 * n + 1)))
        if steps > 1:
            starts = [t0]
            for _ in range(steps - 1):
                starts.append(starts[-1] + dt)
            try:
                big = self._environment(np.concatenate([self._step_nodes(s, dt, n) for s in starts]))
            except ValueError:
                big = None
            if big is not None:
                w = 2 * n + 1
                for i, s in enumerate(starts):
                    sl = slice(i * w, (i + 1) * w)
                    self._env_cache[(s, dt)] = {k: (v[sl] if isinstance(v, np.ndarray) else v)
                                                for k, v in big.items()}
                return self._env_cache.pop(key)
        return self._environment(self._step_nodes(t0, dt, n))

    # --------------------------------------------------------------- dynamics
    def _torques(self, q, stack_N, lit, m):
        """Torques (mag, gg, aero, srp) in B for attitude q and N-frame vectors stack_N (4, 3)."""
        dcm_BN = quaternion.to_dcm(q / math.sqrt(float(q @ q)))
        (b_B, r_B, v_B, s_B) = (stack_N @ dcm_BN.T).tolist()
        zero = (0.0, 0.0, 0.0)
        t_mag = torques.magnetic(m, b_B)
        t_gg = torques.gravity_gradient(r_B, self._inertia) if self._gg else zero
        t_aero = (torques.aerodynamic(v_B, self._rho, self._cd, self._area, self._cp)
                  if self._aero else zero)
        t_srp = torques.solar_pressure(s_B, lit, self._area, self._cp) if self._solar else zero
        return t_mag, t_gg, t_aero, t_srp, b_B

    def _deriv(self, q, w, stack_N, lit, m):
        """(q̇, ω̇): eq 2.14 and eq 2.17."""
        t_mag, t_gg, t_aero, t_srp, _ = self._torques(q, stack_N, lit, m)
        tx = t_mag[0] + t_gg[0] + t_aero[0] + t_srp[0]
        ty = t_mag[1] + t_gg[1] + t_aero[1] + t_srp[1]
        tz = t_mag[2] + t_gg[2] + t_aero[2] + t_srp[2]
        ix, iy, iz = self._inertia
        wx, wy, wz = w.tolist()
        wdot = np.array([(wy * wz * (iy - iz) + tx) / ix,
                         (wx * wz * (iz - ix) + ty) / iy,
                         (wx * wy * (ix - iy) + tz) / iz])
        return quaternion.kinematics(q, w), wdot

    def _rk4(self, q, w, stack, lit, m, n, h, t0, dt):
        """n classical RK4 substeps of length h; q normalised after each (eq 2.14, 2.17)."""
        for k in range(n):
            j = 2 * k
            s0, s1, s2 = stack[j], stack[j + 1], stack[j + 2]
            l0, l1, l2 = lit[j], lit[j + 1], lit[j + 2]
            k1q, k1w = self._deriv(q, w, s0, l0, m)
            k2q, k2w = self._deriv(q + 0.5 * h * k1q, w + 0.5 * h * k1w, s1, l1, m)
            k3q, k3w = self._deriv(q + 0.5 * h * k2q, w + 0.5 * h * k2w, s1, l1, m)
            k4q, k4w = self._deriv(q + h * k3q, w + h * k3w, s2, l2, m)
            q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
            w = w + (h / 6.0) * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
            nq = math.sqrt(float(q @ q))
            if not (math.isfinite(nq) and nq > 0.0 and np.all(np.isfinite(w))):
                raise ValueError(f"t_s={t0 + (k + 1) * h!r}: integration produced a non-finite "
                                 f"state (dt_s={dt!r}, m_cmd_B_Am2={m!r}); state left at t_s={t0!r}")
            q = q / nq
        return q, w

    def do_step(self, dt_s: float, m_cmd_B_Am2) -> None:
        """Advance by dt_s holding the clipped dipole m_cmd_B_Am2 (A·m²) constant.

        Raises ValueError naming dt_s / m_cmd_B_Am2 for invalid inputs, and
        leaves the state untouched if the step fails (SGP4 error, non-finite state).
        """
        dt = _scalar("dt_s", dt_s, positive=True)
        m = torques.clip_dipole(_vec("m_cmd_B_Am2", m_cmd_B_Am2, 3), self._m_max)
        n = max(1, math.ceil(dt / self._max_step - 1e-9))
        h = dt / n
        t0 = self._t
        env = self._step_environment(t0, dt, n)
        stack, lit = env["stack_N"], env["lit"].tolist()
        q, w = self._q, self._w
        try:
            with np.errstate(over="ignore", invalid="ignore"):   # finiteness checked in _rk4
                q, w = self._rk4(q, w, stack, lit, m, n, h, t0, dt)
        except OverflowError:
            raise ValueError(f"t_s={t0!r}: integration overflowed (dt_s={dt!r}, m_cmd_B_Am2={m!r}); "
                             f"state left at t_s={t0!r}") from None
        last = slice(2 * n, 2 * n + 1)
        env_now = {k: (v[last] if isinstance(v, np.ndarray) else v) for k, v in env.items()}
        env_now = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in env_now.items()}
        self._t, self._q, self._w, self._m, self._env_now = t0 + dt, q, w, m, env_now

    # ---------------------------------------------------------------- outputs
    def outputs(self) -> dict:
        """Outputs at the current time (names of docs/architecture.md, no component suffix)."""
        e = self._env_now
        t_mag, t_gg, t_aero, t_srp, b_B = self._torques(self._q, e["stack_N"][0], float(e["lit"][0]), self._m)
        x, y, z = e["r_E_m"][0].tolist()
        r = math.sqrt(x * x + y * y + z * z)
        return {
            "q_BN": self._q.copy(),
            "omega_BN_B": self._w.copy(),
            "b_B_T": np.array(b_B),
            "r_N_m": e["r_N_m"][0].copy(),
            "v_N_mps": e["v_N_mps"][0].copy(),
            "lat_deg": math.degrees(math.asin(z / r)),
            "lon_deg": math.degrees(math.atan2(y, x)),
            "alt_m": r - R_EARTH_M,
            "tau_mag_B": np.array(t_mag),
            "tau_gg_B": np.array(t_gg),
            "tau_aero_B": np.array(t_aero),
            "tau_srp_B": np.array(t_srp),
        }
