"""The compiled twin of ``CubeSatPlant._rk4`` (fmus/native/kernels/plant_rk4.c, docs/kernels.md).

``PlantKernel.rk4`` takes the same arguments as the Python method and returns the same floats (the C
code repeats its operations in the same order; tests/test_plant_kernel.py compares with ==), or None
when a stage produced a non-finite value: the plant then runs its Python path for that step, which
raises the error it always raised. The Python path stays the reference; this module holds no physics,
only the parameter block and the packing of the environment rows and dipoles into C arrays.
"""
from __future__ import annotations

import ctypes
import struct
from itertools import chain

from ..common.ckernels import bind
from .constants import C_LIGHT_MPS, MU_E_M3PS2, R_EARTH_M, SOLAR_FLUX_WPM2

__all__ = ["PlantKernel", "euler_coefficients"]

_NCOL = 20          # plant.py's environment row length
_dbl = ctypes.c_double


def euler_coefficients(inertia_B_kgm2) -> tuple:
    """((I_y − I_z)/I_x, (I_z − I_x)/I_y, (I_x − I_y)/I_z), (1/I_x, 1/I_y, 1/I_z): eq 2.17 as the stages use it."""
    ix, iy, iz = inertia_B_kgm2
    return ((iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz), (1.0 / ix, 1.0 / iy, 1.0 / iz)


class _Params(ctypes.Structure):
    """ck_plant_params of plant_rk4.h."""

    _fields_ = [("c", _dbl * 3), ("j", _dbl * 3), ("rho", _dbl), ("cd", _dbl), ("area", _dbl * 3),
                ("cp", _dbl * 3), ("srp_k", _dbl), ("inertia", _dbl * 3), ("mu", _dbl), ("r_earth", _dbl),
                ("gg", ctypes.c_int), ("aero", ctypes.c_int),
                ("solar", ctypes.c_int)]


class _EnvGrid(ctypes.Structure):
    """ck_env_grid of plant_rk4.h."""

    _fields_ = [("chunks", ctypes.c_void_p), ("j0", ctypes.c_long), ("n_chunks", ctypes.c_long),
                ("chunk", ctypes.c_long), ("step", _dbl), ("mu", _dbl), ("r_earth2", _dbl), ("solar", ctypes.c_int)]


class PlantKernel:
    """One plant's parameter block and work buffer for ``ck_plant_rk4`` (not shared between plants).

    The inputs go to C in one buffer (state, rows, dipoles: plant_rk4.h), packed with one
    ``struct.pack_into``: ctypes' per-element conversions would cost more than the RK4 step itself.
    """

    def __init__(self, lib, inertia, gg, aero, solar, rho, cd, area, cp):
        c, j = euler_coefficients(inertia)
        # torques.solar_pressure: k = -2.0 * flux / C_LIGHT_MPS * lit, the part before "* lit"
        self._p = _Params((_dbl * 3)(*c), (_dbl * 3)(*j), rho, cd, (_dbl * 3)(*area), (_dbl * 3)(*cp),
                          -2.0 * SOLAR_FLUX_WPM2 / C_LIGHT_MPS, (_dbl * 3)(*inertia), MU_E_M3PS2, R_EARTH_M,
                          int(gg), int(aero), int(solar))
        self._fn = bind(lib, "ck_plant_rk4", ctypes.c_long,
                        (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, _dbl, ctypes.c_int))
        self._out_fn = bind(lib, "ck_plant_outputs", ctypes.c_int, (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p))
        self._out_buf = bytearray(8 * 18)
        self._out_view = (ctypes.c_char * len(self._out_buf)).from_buffer(self._out_buf)
        self._out_addr = ctypes.addressof(self._out_view)
        self._pp = ctypes.addressof(self._p)
        self._buf = self._view = self._tmp = self._tmp_view = None
        self._addr = 0
        self._grow(_size(1, False))
        self._step_fn = bind(lib, "ck_plant_step", ctypes.c_long,
                             (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, _dbl, ctypes.c_int, _dbl, _dbl,
                              ctypes.c_void_p))
        self._grid = _EnvGrid(None, 0, 0, 0, 0.0, MU_E_M3PS2, R_EARTH_M ** 2, int(solar))   # torques.sunlit_fraction
        self._grid_addr = ctypes.addressof(self._grid)
        self._chunk_ptrs = (ctypes.c_void_p * 8)()
        self._out_call = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(self._out_fn, ctypes.c_void_p).value)
        self._out_args = (ctypes.c_void_p(self._pp), ctypes.c_void_p(), ctypes.c_void_p(self._out_addr))
        self._grid_set = None         # (chunk pointer array address, chunk, env_step) last written into _grid
        # ck_plant_step called on ctypes objects whose values step() updates: ctypes' argtypes conversion of eight
        # arguments per call costs more than the Python around it (the same C call, the same arguments)
        self._step_call = ctypes.CFUNCTYPE(ctypes.c_long)(ctypes.cast(self._step_fn, ctypes.c_void_p).value)
        self._step_args = (ctypes.c_void_p(self._pp), ctypes.c_void_p(), ctypes.c_long(), _dbl(), ctypes.c_int(),
                           _dbl(), _dbl(), ctypes.c_void_p(self._grid_addr))

    def _buffer(self, n_doubles: int) -> bytearray:
        """The io buffer for n_doubles: the kept one, grown as needed up to KEEP_DOUBLES; above, one for this call."""
        if 8 * n_doubles <= len(self._buf):
            return self._buf
        if n_doubles <= KEEP_DOUBLES:
            self._grow(n_doubles)
            return self._buf
        self._tmp = bytearray(8 * n_doubles)          # a spun-up body's long step: not kept after the call
        self._tmp_view = (ctypes.c_char * len(self._tmp)).from_buffer(self._tmp)
        return self._tmp

    def _address(self, buf) -> int:
        return self._addr if buf is self._buf else ctypes.addressof(self._tmp_view)

    def _release(self, buf) -> None:
        if buf is not self._buf:
            self._tmp_view = None
            self._tmp = None

    def _grow(self, n_doubles: int) -> None:
        self._view = None                         # release the export before replacing the bytearray
        self._buf = bytearray(8 * n_doubles)
        self._view = (ctypes.c_char * len(self._buf)).from_buffer(self._buf)
        self._addr = ctypes.addressof(self._view)

    def rk4(self, q, w, rows, m, n: int, h: float, m_nodes=None):
        """``CubeSatPlant._rk4(rows, m, n, h, …)`` from state (q, w): ((q), (w)) as tuples, or None (see module)."""
        per = m_nodes is not None
        layout = _layout(n, per)
        buf = self._buffer(layout.size // 8)
        if n == 1 and not per:
            r0, r1, r2 = rows
            layout.pack_into(buf, 0, *q, *w, *r0, *r1, *r2, *m)
        elif per:
            layout.pack_into(buf, 0, *q, *w, *chain.from_iterable(rows),
                             *chain.from_iterable(chain.from_iterable(m_nodes)))
        else:
            layout.pack_into(buf, 0, *q, *w, *chain.from_iterable(rows), *m)
        failed = self._fn(self._pp, self._address(buf), n, h, per)
        qw, qx, qy, qz, wx, wy, wz = _STATE.unpack_from(buf)
        self._release(buf)
        return None if failed else ((qw, qx, qy, qz), (wx, wy, wz))


    def step(self, q, w, now, m, n: int, h: float, t0: float, dt: float, chunks, j0: int, chunk: int,
             env_step: float, m_nodes=None):
        """``CubeSatPlant.do_step``'s rows (from the grid chunks j0 …, as ``(chunk, address)`` pairs) and RK4 in
        one call: ((q), (w), row at t0 + dt), or None (a node outside the chunks, a non-finite stage)."""
        per = m_nodes is not None
        layout = _layout(n, per)
        buf = self._buffer(layout.size // 8)
        _HEAD.pack_into(buf, 0, *q, *w, *now)
        off = 8 * (7 + (2 * n + 1) * _NCOL)
        if per:
            struct.pack_into(f"{9 * n}d", buf, off, *chain.from_iterable(chain.from_iterable(m_nodes)))
        else:
            _M.pack_into(buf, off, *m)
        ptrs = self._chunk_ptrs
        if len(chunks) > len(ptrs):
            ptrs = self._chunk_ptrs = (ctypes.c_void_p * len(chunks))()
        for i, (_, addr) in enumerate(chunks):
            ptrs[i] = addr
        g = self._grid
        g.j0, g.n_chunks = j0, len(chunks)
        if self._grid_set is None or self._grid_set[0] is not ptrs or self._grid_set[1:] != (chunk, env_step):
            g.chunks, g.chunk, g.step = ctypes.addressof(ptrs), chunk, env_step
            self._grid_set = (ptrs, chunk, env_step)
        a = self._step_args            # (params, io buffer, n, h, per, t0, dt, grid)
        a[1].value, a[2].value, a[3].value, a[4].value, a[5].value, a[6].value = \
            self._address(buf), n, h, per, t0, dt
        failed = self._step_call(*a)
        qw, qx, qy, qz, wx, wy, wz = _STATE.unpack_from(buf)
        end = _ROW.unpack_from(buf, off - 8 * _NCOL)
        self._release(buf)
        return None if failed else ((qw, qx, qy, qz), (wx, wy, wz), list(end))

    def outputs(self, q, row, m):
        """``CubeSatPlant._torques(q, row, m)`` and lat/lon/alt as one tuple (b_B, τ_mag, τ_gg, τ_aero, τ_srp,
        lat_deg, lon_deg, alt_m), or None when one is not finite (the Python path then decides)."""
        buf = self._buf
        _OUT_IN.pack_into(buf, 0, *q, *row, *m)
        a = self._out_args
        a[1].value = self._addr
        if self._out_call(*a):
            return None
        return _OUT.unpack_from(self._out_buf)


#: doubles of the io buffer a kernel keeps between steps (8 MiB: steps of up to ~26 000 substeps)
KEEP_DOUBLES = 1 << 20
_STATE = struct.Struct("7d")
_HEAD = struct.Struct(f"{7 + _NCOL}d")
_ROW = struct.Struct(f"{_NCOL}d")
_M = struct.Struct("3d")
_OUT_IN = struct.Struct(f"{4 + _NCOL + 3}d")
_OUT = struct.Struct("18d")
_LAYOUTS: dict = {}


def _size(n: int, per: bool) -> int:
    """Doubles in the io buffer of n substeps: state, 2n + 1 rows, the dipole(s)."""
    return 7 + (2 * n + 1) * _NCOL + (9 * n if per else 3)


def _layout(n: int, per: bool) -> struct.Struct:
    key = (n, per)
    s = _LAYOUTS.get(key)
    if s is None:
        s = struct.Struct(f"{_size(n, per)}d")
        if n <= 64:                               # the usual substep counts; a spun-up body's long steps are not kept
            _LAYOUTS[key] = s
    return s
