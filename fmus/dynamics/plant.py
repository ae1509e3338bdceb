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
and field along the orbit) and the slow change of ω (Euler's equations), the
second the rotation of the body. Within a substep the attitude is written
q = q̃ ⊗ exp(ω₀ τ) in a frame co-rotating at the substep's initial rate ω₀ and
classical RK4 is applied to (q̃, ω) (see ``_rk4``): the rotation at ω₀ is exact,
so RK4's attitude error scales with |ω̇| rather than |ω|. The quaternion is
normalised after every substep. The step-halving and conservation tests in
tests/test_dynamics_plant.py fix the defaults (the torque-free 1e-9 momentum
test at 60-s steps is the binding one: it needs h ≲ 8.6 s at the design rate).

Environment. Orbit, field and Sun do not depend on the attitude. They are
evaluated exactly (SGP4 + IGRF + low-precision Sun) on a fixed uniform time grid
t_k = k·Δ, Δ = ``env_step_s`` (default 10 s), in chunks of ENV_GRID_CHUNK = 256
intervals (one vectorised call of 261 points, ~3.5–5 µs per point), and
interpolated at any RK4 node by 6-point Lagrange interpolation (points k−2 … k+3
around [t_k, t_k+1), quintic, error ∝ Δ⁶): b_N, r_N, v_N, the velocity relative
to the co-rotating atmosphere, r_E and the Sun position; k_gg = 3μ/|r|⁵, the Sun
direction and the cylindrical shadow are computed from the interpolated r_N and
Sun position at the node. So the cost no longer depends on the step pattern
(the fuzzy duty cycle's switching instants make dt change at almost every
communication step), a node's environment is a function of its time alone (not
of the steps or of the other nodes evaluated with it), and at grid times it is
the exact grid value. Chunks are a pure function of (TLE, epoch, Δ, chunk index)
and are shared by all plants of a process (LRU of ENV_GRID_CACHE_CHUNKS chunks):
the GA's thousands of candidates on one orbit evaluate the environment once. The
grid is not part of get_state(): recomputing it gives the same bits. Rows at a grid
offset s that recurs within a chunk (fixed steps, a duty cycle) come from a
process-wide offset table, the chunk's rows at that s computed at once with the
same row-wise operations (the same floats; ~1 µs instead of ~10 µs per row).

Interpolation error against direct evaluation at 20 000 random off-grid times
along the default orbit over 10 h (tests/test_dynamics_plant.py asserts ×5–×20
above the Δ = 10 s figures):

    Δ (s)   |Δb| (T)   |Δr| (m)   |Δv| (m/s)  k_gg (rel)
    10      1.8e-15    6.8e-6     7.7e-9      6e-14
    20      1.1e-13    6.6e-6     8.0e-9      4e-12
    30      1.3e-12    5.6e-5     7.4e-8      4e-11
    60      7.9e-11    3.6e-3     4.7e-6      3e-9

At Δ ≤ 20 s the r, v figures are SGP4's own round-off (they do not shrink with
Δ); r_E carries the exact path's GMST round-off, ~1.2e-4 m; the Sun direction
agrees to 5e-14 and the shadow flag is identical. env_step_s = 0 evaluates every
node exactly (batched over the nodes of up to env_lookahead_steps future steps of
the same dt); a grid chunk that SGP4 cannot evaluate (decay) falls back to it,
so errors name the times actually requested. Inside the stages only the rotation
of the N-frame vectors into B depends on the state; the stages are plain-float
Python (NumPy's per-call overhead on 3-vectors would cost more than the arithmetic).

The commanded dipole is clipped per axis at ±m_max and held constant over the
communication step (zero-order hold, §4.3.2).

Compiled kernel (docs/kernels.md). With the kernel library, ``_rk4`` (and, on the grid, the
node rows of ``_grid_rows``) and the torques of ``outputs_flat`` run in C
(``plant_kernel.py``: fmus/native/kernels/plant_rk4.c, plant_env.c), the same operations in
the same order, so the same floats (tests/test_plant_kernel.py, ==). This file stays the
reference: without the library or with CUBESAT_KERNELS=python it is what runs, and a kernel
that meets a non-finite value hands the step back to it, so errors are the ones raised here.

Frames: N = TEME (thesis ECI), E = ECEF (pseudo Earth-fixed, GMST rotation),
B = body principal axes; ``dcm_BN`` maps N components to B (eq 2.7).
"""
from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ..common import ckernels, quaternion
from . import ephemeris, torques
from .constants import MU_E_M3PS2, R_EARTH_M
from ..common.checks import finite_number as _scalar
from ..common.interface import MAX_ENV_STEP_S  # the env_step_s parameter's max
from .magnetorquer import Magnetorquers, MagnetorquerParameters
from .orbit import Orbit, validate_tle
from .plant_kernel import PlantKernel, euler_coefficients
from .timescale import parse_utc

#: Desired attitude wrt ECI (thesis Table 5.1), scalar first.
Q_D_DESIGN = (0.9679, 0.0, 0.1, -0.2306)
#: Initial error quaternion conj(q_d) ⊗ q0 (thesis Table 5.1, 60.00°).
Q_ERR0_DESIGN = (0.8660, 0.2811, -0.2008, 0.3614)

#: Reconstructed RAIKO (NORAD 38852) element set at the thesis epoch (scenario.md):
#: node and perigee back-propagated with J2 rates from a May 2013 TLE, mean
#: anomaly chosen for an ascending-node start. Reconstructed, not the thesis's TLE.
TLE_LINE1_RAIKO_RECONSTRUCTED = "1 38852U 98067CN  13050.88445773  .00040000  00000-0  38000-3 0  9999"
TLE_LINE2_RAIKO_RECONSTRUCTED = "2 38852  51.6410 325.7682 0013500 294.8127  65.1873 15.58000000 21507"

#: Default largest RK4 substep (s): resolves the environment's time variation
#: (orbit period ~5550 s). Chosen with DEFAULT_MAX_ANGLE_RAD by step halving on
#: the design case and a spun-up body (tests/test_dynamics_plant.py): halving
#: both changes the attitude after 10 h by far less than 0.01°.
DEFAULT_MAX_STEP_S = 10.0
#: Default largest body rotation per RK4 substep (rad), |ω|·h ≤ this.
DEFAULT_MAX_ANGLE_RAD = 0.05
#: Upper bound on the substeps of one communication step (guards against a
#: runaway rate making a step unboundedly slow).
MAX_SUBSTEPS_PER_STEP = 10_000_000

#: Default spacing Δ (s) of the uniform time grid t_k = k·Δ on which the environment
#: (orbit, field, Sun) is evaluated exactly and from which it is interpolated
#: (6-point Lagrange) at the RK4 nodes; 0 = exact evaluation at every node.
DEFAULT_ENV_STEP_S = 10.0
#: Grid intervals per environment chunk (one SGP4 + IGRF call of CHUNK + 5 points).
ENV_GRID_CHUNK = 256
#: Chunks kept by the process-wide grid cache (LRU; 42 KiB each, ≈ 5 MiB, ~91 h of one orbit).
ENV_GRID_CACHE_CHUNKS = 128
#: Look-ahead of the exact-evaluation cache (env_step_s = 0 only): at a cache miss,
#: SGP4/IGRF are evaluated for the nodes of up to this many future steps of the same dt in one call.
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


def _vec3(name, value):
    """_vec(name, value, 3) with a fast path for 3 finite floats in a tuple, list or (3,) array."""
    if type(value) is np.ndarray and value.shape == (3,) and value.dtype == np.float64:
        x, y, z = value.tolist()
    elif type(value) in (tuple, list) and len(value) == 3:
        x, y, z = value
    else:
        return _vec(name, value, 3)
    if (isinstance(x, float) and isinstance(y, float) and isinstance(z, float)
            and math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return (float(x), float(y), float(z))
    return _vec(name, value, 3)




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
    max_step_s: float = DEFAULT_MAX_STEP_S                     # RK4 substep limit (s)
    max_angle_rad: float = DEFAULT_MAX_ANGLE_RAD               # RK4 rotation per substep limit
    env_step_s: float = DEFAULT_ENV_STEP_S                     # environment grid Δ (s); 0 = exact at nodes
    env_lookahead_steps: int = DEFAULT_ENV_LOOKAHEAD_STEPS     # env_step_s = 0 only, speed; 1 = none
    #: non-ideal magnetorquers (fmus/dynamics/magnetorquer.py); the default is today's ideal torquers
    torquer: MagnetorquerParameters = field(default_factory=MagnetorquerParameters)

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
        _scalar("max_angle_rad", self.max_angle_rad, positive=True)
        es = _scalar("env_step_s", self.env_step_s, nonneg=True)
        if es > MAX_ENV_STEP_S:
            raise ValueError(f"env_step_s={self.env_step_s!r}: must be ≤ {MAX_ENV_STEP_S} s (the "
                             f"interpolation error grows as env_step_s⁶), or 0 for exact evaluation")
        la = self.env_lookahead_steps
        if isinstance(la, bool) or not isinstance(la, (int, np.integer)) or la < 1:
            raise ValueError(f"env_lookahead_steps={la!r}: must be an integer ≥ 1")
        validate_tle(self.tle_line1, self.tle_line2)
        parse_utc(self.start_epoch, "start_epoch")
        if not isinstance(self.torquer, MagnetorquerParameters):
            raise ValueError(f"torquer={self.torquer!r}: must be a MagnetorquerParameters")
        self.torquer.validate(float(self.m_max_Am2))



# Layout of one environment node row (a list of floats, N-frame unless noted):
# b_N (T), r_N (m), k_gg = 3 μ_E / |r|^5, v_rel_N (m/s), sun unit vector, lit, v_N (m/s), r_E (m).
_B, _R, _KGG, _VREL, _SUN, _LIT, _V, _RE = 0, 3, 6, 7, 10, 13, 14, 17
_NCOL = 20
# The environment grid stores rows in the same layout, except that _SUN holds the
# geocentric Sun position (m) and _KGG, _LIT are unused (they are derived after
# interpolation: k_gg from the interpolated r_N, the Sun direction and the shadow
# from the interpolated r_N and Sun position).

#: 6-point Lagrange interpolation on t ∈ [t_k, t_k+1): grid points k−2 … k+3, s = t/Δ − k.
_LAG_OFFSETS = np.arange(-2, 4)


#: 6-point Lagrange weights (fmus/dynamics/ephemeris.py: one place, shared with the onboard grids)
_lagrange_weights = ephemeris.lagrange6_weights


#: Process-wide LRU cache of environment grid chunks, keyed by (TLE, epoch, Δ, chunk size, chunk
#: index). A chunk is a pure function of its key (always the same points in one call), so sharing
#: it between plants (e.g. the thousands of GA candidates on one orbit) changes no result.
_GRID_CACHE: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_GRID_LOCK = threading.Lock()
#: process-wide offset tables: (grid key, chunk j, offset s) → the interpolated rows (ENV_GRID_CHUNK, 20)
#: at t = (k + s)·Δ for every k of chunk j (read-only, the oldest dropped first), and how often each (key, j, s) was asked for
_OFFSET_CACHE: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_OFFSET_SEEN: dict = {}
#: Offset tables kept (45 KiB each, ≈ 11 MiB): a 10-h run at 10-s steps uses 15 chunks × 2–4 offsets.
OFFSET_CACHE_TABLES = 256
#: A table is built at the third request of its (chunk, offset): a time pattern that recurs (fixed
#: steps, a duty cycle) then costs ~1 µs per row instead of ~10 µs; one-off times keep the direct path.
OFFSET_TABLE_AFTER = 3
#: Tables serve calls of at most this many times (steps of up to 4 RK4 substeps), where the per-call
#: cost of the direct path dominates; above, the offsets of a step rarely recur and one call is cheap per row.
OFFSET_TABLE_MAX_TIMES = 8


def clear_environment_cache() -> None:
    """Empty the process-wide environment grid cache (tests; results do not depend on it)."""
    with _GRID_LOCK:
        _GRID_CACHE.clear()
        _OFFSET_CACHE.clear()
        _OFFSET_SEEN.clear()


def _make_deriv(inertia, gg, aero, solar, rho, cd, area, cp):
    """Euler's equations (eq 2.17) ω̇ as a plain-float closure.

    ``deriv(qw, qx, qy, qz, wx, wy, wz, node, mx, my, mz)`` → (ω̇x, ω̇y, ω̇z). q need not
    be unit (the DCM is that of q/|q|). Magnetic (eq 2.18) and gravity-gradient
    (eq 2.23, with k = 3μ/|r|^5 precomputed per node) torques are inlined; they
    equal torques.magnetic / torques.gravity_gradient (tests check this).
    """
    (cx, cy, cz), (jx, jy, jz) = euler_coefficients(inertia)
    dcm_scalar = quaternion.dcm_scalar
    aerodynamic, solar_pressure = torques.aerodynamic, torques.solar_pressure

    def deriv(qw, qx, qy, qz, wx, wy, wz, node, mx, my, mz):
        d00, d01, d02, d10, d11, d12, d20, d21, d22 = dcm_scalar(qw, qx, qy, qz)
        x, y, z = node[0], node[1], node[2]
        bx = d00 * x + d01 * y + d02 * z
        by = d10 * x + d11 * y + d12 * z
        bz = d20 * x + d21 * y + d22 * z
        tx = my * bz - mz * by                      # eq 2.18: τ = M × B
        ty = mz * bx - mx * bz
        tz = mx * by - my * bx
        if aero:
            x, y, z = node[7], node[8], node[9]
            ta = aerodynamic((d00 * x + d01 * y + d02 * z, d10 * x + d11 * y + d12 * z,
                              d20 * x + d21 * y + d22 * z), rho, cd, area, cp)
            tx += ta[0]
            ty += ta[1]
            tz += ta[2]
        if solar:
            x, y, z = node[10], node[11], node[12]
            ts = solar_pressure((d00 * x + d01 * y + d02 * z, d10 * x + d11 * y + d12 * z,
                                 d20 * x + d21 * y + d22 * z), node[13], area, cp)
            tx += ts[0]
            ty += ts[1]
            tz += ts[2]
        if gg:
            # eq 2.17 + 2.23: I_x ω̇_x = (I_y − I_z)(ω_y ω_z − 3μ/|R|^5 R_y R_z) + τ_x, etc.
            x, y, z = node[3], node[4], node[5]
            k = node[6]
            rx = d00 * x + d01 * y + d02 * z
            ry = d10 * x + d11 * y + d12 * z
            rz = d20 * x + d21 * y + d22 * z
            ax = cx * (wy * wz - k * ry * rz) + jx * tx
            ay = cy * (wx * wz - k * rx * rz) + jy * ty
            az = cz * (wx * wy - k * rx * ry) + jz * tz
        else:
            ax = cx * wy * wz + jx * tx
            ay = cy * wx * wz + jy * ty
            az = cz * wx * wy + jz * tz
        return ax, ay, az

    return deriv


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
        self._max_angle = float(params.max_angle_rad)
        self._rho = float(params.rho_kgpm3)
        self._cd = float(params.drag_coefficient)
        self._gg = bool(params.gravity_gradient)
        self._aero = bool(params.aero)
        self._solar = bool(params.solar)
        self._deriv = _make_deriv(self._inertia, self._gg, self._aero, self._solar,
                                  self._rho, self._cd, self._area, self._cp)
        # the compiled twin of _rk4 (docs/kernels.md), or None: the Python path
        lib = ckernels.library()
        self._kernel = (None if lib is None else
                        PlantKernel(lib, self._inertia, self._gg, self._aero, self._solar, self._rho, self._cd,
                                    self._area, self._cp))
        self._jd0, self._fr0 = self.orbit.jd0, self.orbit.fr0
        self._t0_dt = self.orbit.start_dt
        self._lookahead = int(params.env_lookahead_steps)
        self._env_step = float(params.env_step_s)
        self._grid_key = (params.tle_line1, params.tle_line2, params.start_epoch, self._env_step, ENV_GRID_CHUNK)
        self._chunks: dict = {}          # chunk index → grid rows; a view of _GRID_CACHE, not state
        self._chunk_addr: dict = {}      # chunk index → (grid rows, their address) for the kernel, not state
        # state: plain floats (q normalised, ω) and the environment row at t
        self._t = 0.0
        self._q = tuple(float(c) for c in quaternion.normalize(_vec("q0_BN", params.q0_BN, 4)))
        self._w = _vec("omega0_BN_B_radps", params.omega0_BN_B_radps, 3)
        self._m = (0.0, 0.0, 0.0)
        # non-ideal torquers only: None keeps today's code path (and results) untouched
        self._torquer = (Magnetorquers.create(params.torquer, self._m_max) if params.torquer.active else None)
        if self._torquer is not None:
            self._m = self._torquer.total_dipole_B()
        self._now = self._rows_at([0.0])[0]
        # (t0_s, dt_s, n) → environment rows at the 2n+1 RK4 nodes of that step. Rows
        # are never mutated, so states share them (shallow copy of the dict).
        self._env_cache: dict = {}

    # ------------------------------------------------------------------ state
    @property
    def t_s(self) -> float:
        return self._t

    @property
    def q_BN(self) -> np.ndarray:
        return np.array(self._q)

    @property
    def omega_BN_B(self) -> np.ndarray:
        return np.array(self._w)

    @property
    def m_held_B_Am2(self) -> np.ndarray:
        """The (clipped) dipole currently held."""
        return np.array(self._m)

    def get_state(self) -> dict:
        """Everything that determines the next steps and outputs (a copy)."""
        state = {"t_s": self._t, "q_BN": np.array(self._q), "omega_BN_B": np.array(self._w),
                 "m_held_B_Am2": self._m, "env_now": tuple(self._now),
                 "env_cache": dict(self._env_cache)}
        if self._torquer is not None:
            state["torquer"] = self._torquer.get_state()
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (continuation is bit-identical)."""
        t = _scalar("t_s", state["t_s"])
        q = _vec("q_BN", state["q_BN"], 4)
        w = _vec("omega_BN_B", state["omega_BN_B"], 3)
        m = _vec("m_held_B_Am2", state["m_held_B_Am2"], 3)
        now = state.get("env_now")
        now = list(now) if now is not None else self._rows_at([t])[0]
        if self._torquer is not None and "torquer" in state:
            self._torquer.set_state(state["torquer"])
        self._t, self._q, self._w, self._m, self._now = t, q, w, m, now
        self._env_cache = dict(state.get("env_cache", {}))

    # ------------------------------------------------------------ environment
    def _orbit_field(self, t_s: np.ndarray):
        """Exact r_N, v_N, v_rel_N, r_E, b_N (each (N, 3)) and the day fraction at times t_s (N,)."""
        return ephemeris.orbit_and_field(self.orbit, t_s)

    def _environment(self, t_s: np.ndarray) -> dict:
        """Attitude-independent quantities at times t_s (N,), evaluated exactly: orbit, field, Sun (N-frame).

        Arrays keyed by name, plus ``rows``: one list of floats per time in the
        layout of the _B … _RE offsets above, for the plain-float stages.
        """
        r_N, v_N, v_rel_N, r_E, b_N, fr = self._orbit_field(t_s)
        r2 = np.einsum("ij,ij->i", r_N, r_N)
        k_gg = 3.0 * MU_E_M3PS2 / (r2 * r2 * np.sqrt(r2))
        env = {"t_s": t_s, "r_N_m": r_N, "v_N_mps": v_N, "v_rel_N_mps": v_rel_N,
               "b_N_T": b_N, "r_E_m": r_E}
        if self._solar:
            s = torques.sun_position_N_m(np.full(t_s.shape, self._jd0), fr) - r_N
            env["sun_N_unit"] = s / np.linalg.norm(s, axis=1, keepdims=True)
            env["lit"] = torques.sunlit_fraction(r_N, s + r_N)
        else:
            env["sun_N_unit"] = np.zeros_like(r_N)
            env["lit"] = np.zeros(t_s.shape)
        env["rows"] = np.concatenate([b_N, r_N, k_gg[:, None], v_rel_N, env["sun_N_unit"],
                                      env["lit"][:, None], v_N, r_E], axis=1).tolist()
        return env

    # ------------------------------------------------------- environment grid
    def _grid_chunk(self, j: int) -> np.ndarray:
        """Grid rows (ENV_GRID_CHUNK + 5, 20) at t_k = k·Δ, k = j·C − 2 … (j+1)·C + 2 (C = ENV_GRID_CHUNK).

        They serve the intervals [t_k, t_k+1) with k in [j·C, (j+1)·C), 6-point stencils
        included. Evaluated exactly in one SGP4 + IGRF call, always for the same points,
        and cached process-wide (pure function of the key). Raises ValueError if SGP4 fails.
        """
        ch = self._chunks.get(j)
        if ch is not None:
            return ch
        key = self._grid_key + (j,)
        with _GRID_LOCK:
            ch = _GRID_CACHE.get(key)
            if ch is not None:
                _GRID_CACHE.move_to_end(key)
        if ch is None:
            c = ENV_GRID_CHUNK
            t = np.arange(j * c - 2, (j + 1) * c + 3, dtype=float) * self._env_step
            r_N, v_N, v_rel_N, r_E, b_N, fr = self._orbit_field(t)
            ch = np.zeros((t.shape[0], _NCOL))
            ch[:, _B:_B + 3] = b_N
            ch[:, _R:_R + 3] = r_N
            ch[:, _VREL:_VREL + 3] = v_rel_N
            ch[:, _SUN:_SUN + 3] = torques.sun_position_N_m(np.full(t.shape, self._jd0), fr)
            ch[:, _V:_V + 3] = v_N
            ch[:, _RE:_RE + 3] = r_E
            ch.flags.writeable = False
            with _GRID_LOCK:
                _GRID_CACHE[key] = ch
                while len(_GRID_CACHE) > ENV_GRID_CACHE_CHUNKS:
                    _GRID_CACHE.popitem(last=False)
        if len(self._chunks) >= 4:
            self._chunks.clear()
        self._chunks[j] = ch
        return ch

    def _grid_rows(self, t_s) -> list:
        """Environment rows at sorted times t_s (sequence of floats), interpolated from the grid.

        6-point Lagrange interpolation of b_N, r_N, v_N, v_rel_N (linear in r, v), r_E
        and the Sun position; k_gg, the Sun direction and the shadow are derived from
        the interpolated r_N and Sun position. A row depends only on its time (and the
        orbit and Δ), not on the step pattern nor on the other times of the call; at
        grid times (s = 0) it is the grid value itself.

        A time t = (k + s)·Δ whose (chunk, offset s) recurs is served from an offset table
        (:meth:`_offset_table`: the rows of all k of the chunk at that s, computed with the
        same operations, so the same floats); the others are interpolated here.
        """
        step = self._env_step
        floor = math.floor
        c = ENV_GRID_CHUNK
        if len(t_s) > OFFSET_TABLE_MAX_TIMES:     # many substeps: one vectorised call is cheap per row
            ks = [floor(t / step) for t in t_s]
            ws = [_lagrange_weights(t / step - k) for t, k in zip(t_s, ks)]
            return self._interpolate(np.array(ks), np.array(ws)).tolist()
        key0 = (self._grid_key, self._solar)     # the table's Sun columns depend on the SRP switch
        rows, miss = [], []
        for t in t_s:
            x = t / step
            k = floor(x)
            s = x - k
            j = k // c
            key = (key0, j, s)
            tab = _OFFSET_CACHE.get(key)
            if tab is None:
                seen = _OFFSET_SEEN.get(key, 0) + 1
                if seen >= OFFSET_TABLE_AFTER:
                    tab = self._offset_table(j, s, key)
                else:
                    if len(_OFFSET_SEEN) > 16 * OFFSET_CACHE_TABLES:
                        _OFFSET_SEEN.clear()
                    _OFFSET_SEEN[key] = seen
            if tab is None:
                miss.append(len(rows))
                rows.append((k, s))
            else:
                rows.append(tab[k - j * c].tolist())
        if miss:
            ks = [rows[i][0] for i in miss]
            ws = [_lagrange_weights(rows[i][1]) for i in miss]
            for i, row in zip(miss, self._interpolate(np.array(ks), np.array(ws)).tolist()):
                rows[i] = row
        return rows

    def _offset_table(self, j: int, s: float, key) -> np.ndarray:
        """The rows at t = (k + s)·Δ for every k of chunk j, as :meth:`_interpolate` gives them one by one."""
        c = ENV_GRID_CHUNK
        k = np.arange(j * c, (j + 1) * c)
        tab = self._interpolate(k, np.tile(np.array(_lagrange_weights(s)), (c, 1)))
        tab.flags.writeable = False
        with _GRID_LOCK:
            _OFFSET_CACHE[key] = tab
            while len(_OFFSET_CACHE) > OFFSET_CACHE_TABLES:
                _OFFSET_CACHE.popitem(last=False)
        return tab

    def _interpolate(self, k: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Rows (N, 20) at t = (k + s)·Δ from the grid: k (N,) interval indices, w (N, 6) their weights.

        Every operation is row-wise (the einsum's sum over the 6 stencil points, the Sun
        direction's norm, the shadow test, k_gg), so a row does not depend on the others.
        """
        c = ENV_GRID_CHUNK
        j0, j1 = int(k[0]) // c, int(k[-1]) // c
        if j0 == j1:
            g = self._grid_chunk(j0).take((k - (j0 * c - 2))[:, None] + _LAG_OFFSETS, axis=0)
        else:
            j = k // c
            g = np.empty((k.shape[0], 6, _NCOL))
            for jj in range(j0, j1 + 1):
                sel = j == jj
                if sel.any():
                    g[sel] = self._grid_chunk(jj).take((k[sel] - (jj * c - 2))[:, None] + _LAG_OFFSETS, axis=0)
        v = np.einsum("ij,ijc->ic", w, g)
        if self._solar:
            r = v[:, _R:_R + 3]
            sun = v[:, _SUN:_SUN + 3]
            lit = torques.sunlit_fraction(r, sun)
            d = sun - r
            v[:, _SUN:_SUN + 3] = d / np.linalg.norm(d, axis=1, keepdims=True)
            v[:, _LIT] = lit
        else:
            v[:, _SUN:_LIT + 1] = 0.0
        x, y, z = v[:, _R], v[:, _R + 1], v[:, _R + 2]   # k_gg = 3 μ_E / |r|^5 of the interpolated r_N
        r2 = x * x + y * y + z * z
        v[:, _KGG] = (3.0 * MU_E_M3PS2) / (r2 * r2 * np.sqrt(r2))
        return v

    def _rows_at(self, t_s) -> list:
        """Environment rows at sorted times t_s (sequence of floats): from the grid, or exact if env_step_s = 0.

        If a grid chunk cannot be evaluated (SGP4 failure somewhere in it, possibly after
        the requested times), the rows are evaluated exactly, so that errors are raised
        for the times actually requested.
        """
        if self._env_step > 0.0:
            try:
                return self._grid_rows(t_s)
            except ValueError:
                pass
        return self._environment(np.asarray(t_s, dtype=float))["rows"]

    @staticmethod
    def _step_nodes(t0: float, dt: float, n: int) -> np.ndarray:
        nodes = t0 + np.arange(2 * n + 1) * (0.5 * (dt / n))
        nodes[-1] = t0 + dt
        return nodes

    def _step_environment(self, t0: float, dt: float, n: int) -> list:
        """Environment rows at the 2n+1 RK4 nodes of the step [t0, t0 + dt], from the look-ahead cache.

        On a miss, the nodes of this step and of up to ``env_lookahead_steps − 1``
        following steps of the same dt and n (start times t0 + dt + dt …,
        accumulated exactly as do_step does) are evaluated in one vectorised
        call; the shared end/start node of consecutive steps is evaluated once.
        Cached steps of the same dt but another n are kept (the rate bound can
        switch n back and forth). If the batch fails (e.g. SGP4 decay beyond the
        end of the run), only this step is evaluated, so errors are raised for
        the times actually requested.
        """
        key = (t0, dt, n)
        rows = self._env_cache.pop(key, None)
        if rows is not None:
            return rows
        self._env_cache = {k: v for k, v in self._env_cache.items() if k[1] == dt and k[0] > t0}
        w = 2 * n
        steps = max(1, min(self._lookahead, _LOOKAHEAD_POINTS // w))
        if steps > 1:
            starts = [t0]
            for _ in range(steps - 1):
                starts.append(starts[-1] + dt)
            nodes = [self._step_nodes(s, dt, n)[:-1] for s in starts]
            nodes.append(np.array([starts[-1] + dt]))
            try:
                big = self._environment(np.concatenate(nodes))["rows"]
            except ValueError:
                big = None
            if big is not None:
                cache = self._env_cache
                for i, s in enumerate(starts):
                    cache[(s, dt, n)] = big[i * w:(i + 1) * w + 1]
                return cache.pop(key)
        return self._environment(self._step_nodes(t0, dt, n))["rows"]

    # --------------------------------------------------------------- dynamics
    def _substeps(self, dt: float) -> int:
        """n = max(ceil(dt / max_step_s), ceil(dt·|ω| / max_angle_rad)) for the current ω."""
        wx, wy, wz = self._w
        n_rate = dt * math.sqrt(wx * wx + wy * wy + wz * wz) / self._max_angle
        n_time = dt / self._max_step
        if not n_rate <= MAX_SUBSTEPS_PER_STEP or not n_time <= MAX_SUBSTEPS_PER_STEP:
            raise ValueError(f"dt_s={dt!r}: needs more than {MAX_SUBSTEPS_PER_STEP} RK4 substeps "
                             f"(|omega_BN_B|·dt_s/max_angle_rad = {n_rate:.3g}, dt_s/max_step_s = "
                             f"{n_time:.3g}); state left at t_s={self._t!r}")
        return max(1, math.ceil(n_time - 1e-9), math.ceil(n_rate - 1e-9))

    def _rk4(self, rows, m, n, h, t0, dt, m_nodes=None):
        """n RK4 substeps of length h from the current state; q normalised after each.

        Classical RK4 on (q̃, ω) in a frame co-rotating at the substep's initial
        rate ω₀: q(τ) = q̃(τ) ⊗ E(τ), E(τ) = exp(ω₀ τ) (quaternion of the rotation
        vector ω₀ τ), so eq 2.14 becomes q̃' = ½ q ⊗ [0, ω − ω₀] ⊗ E(τ)*. The rotation
        at ω₀ is then exact and RK4 only integrates the slow change of ω (its error
        scales with |ω̇| h instead of |ω| h); q̃' = 0 at the first stage.
        ``m_nodes`` (non-ideal torquers with a lag, fmus/dynamics/magnetorquer.py): per substep,
        the dipoles of stage 1, stages 2–3 and stage 4 instead of the constant ``m``.
        """
        deriv = self._deriv
        mx, my, mz = m
        qw, qx, qy, qz = self._q
        wx, wy, wz = self._w
        hh, h6, h3 = 0.5 * h, h / 6.0, h / 3.0
        sqrt, isfinite = math.sqrt, math.isfinite
        mul, qexp = quaternion.multiply_scalar, quaternion.exp_scalar
        for k in range(n):
            j = 2 * k
            n0, n1, n2 = rows[j], rows[j + 1], rows[j + 2]
            q0 = (qw, qx, qy, qz)
            eh = qexp(hh * wx, hh * wy, hh * wz)          # E(h/2)
            ef = qexp(h * wx, h * wy, h * wz)             # E(h)
            ehc = (eh[0], -eh[1], -eh[2], -eh[3])
            efc = (ef[0], -ef[1], -ef[2], -ef[3])
            if m_nodes is not None:
                m_stages = m_nodes[k]
                mx, my, mz = m_stages[0]
            # stage 1: τ = 0, q = q0, ω = ω0 → q̃' = 0
            a4, a5, a6 = deriv(qw, qx, qy, qz, wx, wy, wz, n0, mx, my, mz)
            if m_nodes is not None:
                mx, my, mz = m_stages[1]
            # stage 2: τ = h/2, q̃ = q0
            dx, dy, dz = hh * a4, hh * a5, hh * a6
            q = mul(q0, eh)
            b4, b5, b6 = deriv(q[0], q[1], q[2], q[3], wx + dx, wy + dy, wz + dz, n1, mx, my, mz)
            b0, b1, b2, b3 = mul(quaternion.kinematics_scalar(q[0], q[1], q[2], q[3], dx, dy, dz), ehc)
            # stage 3: τ = h/2, q̃ = q0 + h/2 k2
            dx, dy, dz = hh * b4, hh * b5, hh * b6
            q = mul((qw + hh * b0, qx + hh * b1, qy + hh * b2, qz + hh * b3), eh)
            c4, c5, c6 = deriv(q[0], q[1], q[2], q[3], wx + dx, wy + dy, wz + dz, n1, mx, my, mz)
            c0, c1, c2, c3 = mul(quaternion.kinematics_scalar(q[0], q[1], q[2], q[3], dx, dy, dz), ehc)
            # stage 4: τ = h, q̃ = q0 + h k3
            dx, dy, dz = h * c4, h * c5, h * c6
            if m_nodes is not None:
                mx, my, mz = m_stages[2]
            q = mul((qw + h * c0, qx + h * c1, qy + h * c2, qz + h * c3), ef)
            d4, d5, d6 = deriv(q[0], q[1], q[2], q[3], wx + dx, wy + dy, wz + dz, n2, mx, my, mz)
            d0, d1, d2, d3 = mul(quaternion.kinematics_scalar(q[0], q[1], q[2], q[3], dx, dy, dz), efc)
            qw, qx, qy, qz = mul((qw + h3 * (b0 + c0) + h6 * d0, qx + h3 * (b1 + c1) + h6 * d1,
                                  qy + h3 * (b2 + c2) + h6 * d2, qz + h3 * (b3 + c3) + h6 * d3), ef)
            wx += h6 * (a4 + 2.0 * (b4 + c4) + d4)
            wy += h6 * (a5 + 2.0 * (b5 + c5) + d5)
            wz += h6 * (a6 + 2.0 * (b6 + c6) + d6)
            nq = sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if not (isfinite(nq + wx + wy + wz) and nq > 0.0):
                raise ValueError(f"t_s={t0 + (k + 1) * h!r}: integration produced a non-finite "
                                 f"state (dt_s={dt!r}, m_cmd_B_Am2={m!r}); state left at t_s={t0!r}")
            qw, qx, qy, qz = qw / nq, qx / nq, qy / nq, qz / nq
        return (qw, qx, qy, qz), (wx, wy, wz)

    def do_step(self, dt_s: float, m_cmd_B_Am2) -> None:
        """Advance by dt_s holding the clipped dipole m_cmd_B_Am2 (A·m²) constant.

        Raises ValueError naming dt_s / m_cmd_B_Am2 for invalid inputs, and
        leaves the state untouched if the step fails (SGP4 error, non-finite state).
        """
        self.do_step_checked(_scalar("dt_s", dt_s, positive=True), _vec3("m_cmd_B_Am2", m_cmd_B_Am2))

    def do_step_checked(self, dt: float, m_cmd_B_Am2: tuple) -> None:
        """:meth:`do_step` for inputs its caller has checked: dt a float > 0 (finite), the dipole a tuple of
        three finite floats (the FMU wrapper checks both before; the same step)."""
        m = torques.clip_dipole(m_cmd_B_Am2, self._m_max)
        n = self._substeps(dt)
        h = dt / n
        t0 = self._t
        if self._kernel is not None and self._env_step > 0.0 and self._kernel_step(dt, m, n, h, t0):
            return
        if self._env_step > 0.0:
            # the start node is the current row (a deterministic function of t0 either way)
            hh = 0.5 * (dt / n)
            nodes = [t0 + i * hh for i in range(1, 2 * n)]
            nodes.append(t0 + dt)
            rows = [self._now] + self._rows_at(nodes)
        else:
            rows = self._step_environment(t0, dt, n)
        m, m_nodes, torquer_state = self._acting_dipole(m, n, dt)
        try:
            qw = None if self._kernel is None else self._kernel.rk4(self._q, self._w, rows, m, n, h, m_nodes)
            # None: the kernel met a non-finite value; the Python path raises what it always raised
            q, w = qw if qw is not None else self._rk4(rows, m, n, h, t0, dt, m_nodes)
        except (OverflowError, ZeroDivisionError, ValueError) as exc:
            if torquer_state is not None:
                self._torquer.set_state(torquer_state)
            if isinstance(exc, ValueError):
                raise
            raise ValueError(f"t_s={t0!r}: integration overflowed (dt_s={dt!r}, m_cmd_B_Am2={m!r}); "
                             f"state left at t_s={t0!r}") from None
        if m_nodes is not None:
            m = self._torquer.total_dipole_B()
        self._t, self._q, self._w, self._m, self._now = t0 + dt, q, w, m, rows[-1]

    def _acting_dipole(self, m, n: int, dt: float):
        """(dipole over the step, its values at the RK4 nodes or None, the torquers' state before the step or None).

        Ideal torquers: m itself. Non-ideal ones (magnetorquer.py) are stepped here; the caller restores the
        returned state when the step fails.
        """
        if self._torquer is None:
            return m, None, None
        torquer_state = self._torquer.get_state()
        acting = self._torquer.step(m, n, dt)
        if type(acting) is tuple:
            return acting, None, torquer_state
        return m, acting, torquer_state

    def _kernel_step(self, dt: float, m, n: int, h: float, t0: float) -> bool:
        """do_step's rows and RK4 in one compiled call (plant_kernel.py: the same floats); False: not taken.

        The grid chunks of the nodes come from Python. False (do_step's Python path then takes the
        step, with its own fallback and errors) when SGP4 fails in one of them, and when the kernel
        meets a non-finite value (the torquers' state is restored first).
        """
        step, c = self._env_step, ENV_GRID_CHUNK
        j0 = math.floor((t0 + 0.5 * (dt / n)) / step) // c
        j1 = math.floor((t0 + dt) / step) // c
        try:
            chunks = [self._chunk_address(j) for j in range(j0, j1 + 1)]
        except ValueError:
            return False
        m, m_nodes, torquer_state = self._acting_dipole(m, n, dt)
        out = self._kernel.step(self._q, self._w, self._now, m, n, h, t0, dt, chunks, j0, c, step, m_nodes)
        if out is None:
            if torquer_state is not None:
                self._torquer.set_state(torquer_state)
            return False
        if m_nodes is not None:
            m = self._torquer.total_dipole_B()
        self._t, self._q, self._w, self._m = t0 + dt, out[0], out[1], m
        self._now = out[2]
        return True

    def _chunk_address(self, j: int):
        """(grid chunk j, the address of its data) for the kernel; the chunk as _grid_chunk gives it."""
        ch = self._grid_chunk(j)
        hit = self._chunk_addr.get(j)
        if hit is None or hit[0] is not ch:
            hit = (ch, ch.ctypes.data)
            if len(self._chunk_addr) >= 8:
                self._chunk_addr.clear()
            self._chunk_addr[j] = hit
        return hit

    # ---------------------------------------------------------------- outputs
    def _torques(self, q, row, m):
        """Torques (mag, gg, aero, srp) and b_B in B for attitude q and an environment row."""
        d00, d01, d02, d10, d11, d12, d20, d21, d22 = quaternion.dcm_scalar(*q)

        def rot(i):
            x, y, z = row[i], row[i + 1], row[i + 2]
            return (d00 * x + d01 * y + d02 * z, d10 * x + d11 * y + d12 * z, d20 * x + d21 * y + d22 * z)
        zero = (0.0, 0.0, 0.0)
        b_B = rot(_B)
        t_mag = torques.magnetic(m, b_B)
        t_gg = torques.gravity_gradient(rot(_R), self._inertia) if self._gg else zero
        t_aero = (torques.aerodynamic(rot(_VREL), self._rho, self._cd, self._area, self._cp)
                  if self._aero else zero)
        t_srp = torques.solar_pressure(rot(_SUN), row[_LIT], self._area, self._cp) if self._solar else zero
        return t_mag, t_gg, t_aero, t_srp, b_B

    #: order of outputs_flat(): (key, size) — q_BN, ω, b, r, v, the four torques, lat, lon, alt
    FLAT_OUTPUTS = (("q_BN", 4), ("omega_BN_B", 3), ("b_B_T", 3), ("r_N_m", 3), ("v_N_mps", 3),
                    ("tau_mag_B", 3), ("tau_gg_B", 3), ("tau_aero_B", 3), ("tau_srp_B", 3),
                    ("lat_deg", 1), ("lon_deg", 1), ("alt_m", 1),
                    ("m_B_Am2", 3), ("power_B_W", 3), ("energy_J", 1), ("peak_power_W", 1))

    def outputs_flat(self) -> tuple:
        """The outputs as one tuple of floats in FLAT_OUTPUTS order (the FMU wrapper's fast path)."""
        e = self._now
        tq = self._torquer
        power = (0.0, 0.0, 0.0, 0.0, 0.0) if tq is None else (*tq.power_B_W, tq.energy_J, tq.peak_power_W)
        c = None if self._kernel is None else self._kernel.outputs(self._q, e, self._m)
        if c is not None:     # the compiled _torques and lat/lon/alt below (plant_kernel.py; the same floats)
            return (*self._q, *self._w, *c[0:3], *e[_R:_R + 3], *e[_V:_V + 3], *c[3:18], *self._m, *power)
        t_mag, t_gg, t_aero, t_srp, b_B = self._torques(self._q, e, self._m)
        x, y, z = e[_RE], e[_RE + 1], e[_RE + 2]
        r = math.sqrt(x * x + y * y + z * z)
        return (*self._q, *self._w, *b_B, *e[_R:_R + 3], *e[_V:_V + 3], *t_mag, *t_gg, *t_aero, *t_srp,
                math.degrees(math.asin(z / r)), math.degrees(math.atan2(y, x)), r - R_EARTH_M,
                *self._m, *power)

    def outputs(self) -> dict:
        """Outputs at the current time (names of docs/architecture.md, no component suffix)."""
        flat = self.outputs_flat()
        out, i = {}, 0
        for key, n in self.FLAT_OUTPUTS:
            out[key] = float(flat[i]) if n == 1 else np.array(flat[i:i + n])
            i += n
        return out
