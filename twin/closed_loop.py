"""The twin's closed loop compiled: encoders, controller and ``mj_step`` with no Python per step.

:func:`run_periods` runs control periods ``k0 .. k0 + count - 1`` of
:func:`twin.experiments.simulate` in one call: per period it reads the encoders as
:meth:`twin.sim.Twin.sense` does, steps the controller with
:func:`controllers.heli_kernel.heli_update` (the code ``HeliController.update`` runs on a
rig), clips and applies the voltages and the disturbance as :meth:`twin.sim.Twin.step` does,
calls MuJoCo's C ``mj_step`` and writes the period's log row. It is compiled by numba
(cached on disk, ``nogil``, no fast-math), and ``mj_step`` and ``mj_getState`` are called
straight from the compiled code through their C symbols, on the same ``mjModel``/``mjData``
the Python bindings hold. ``tests/twin/test_closed_loop.py`` holds it to the Python loop
built from the twin's public methods, bit for bit.

Why: MuJoCo's ``mj_step`` takes a few microseconds for this model, and the same step from
a Python loop (``sense``, ``update``, ``step``, packing a row) costs about as much again
(``helitwin bench``: 3.0 times raw ``mj_step`` without the log, 2026-12-16); compiled, the
loop costs little more than MuJoCo itself.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import llvmlite.binding as llvm
import llvmlite.ir as ir
import mujoco
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

from controllers import HeliController
from controllers.heli_kernel import STATE, clamp, heli_update
from twin.calibration import _EDGE_TOL
from twin.disturbance import PiecewiseConstant
from twin.sim import Twin

__all__ = [
    "ROW_WIDTH",
    "STATUS",
    "CompiledLoop",
    "encoder_angle",
    "export_symbols",
    "library_path",
    "run_periods",
]

ROW_WIDTH = 17
"""Columns of a row: ``twin.logs.BASE_COLUMNS`` + ``twin.experiments.RUN_EXTRA_COLUMNS``."""

STATUS = ("rows", "nan_at", "clipped")
"""Entries of the int64 ``status`` array :func:`run_periods` fills: periods done in the call,
the period whose voltages were NaN (-1 for none), and 1 if the last period's voltages were
clipped to the rig's limits."""

_TWO_PI = 2.0 * math.pi
_MJ_STATE_TIME = 1  # mjtState.mjSTATE_TIME: mj_getState copies d->time alone
_S_TORQUE_P, _S_TORQUE_Y = STATE.index("torque_p"), STATE.index("torque_y")
_S_RATE_P, _S_RATE_Y = STATE.index("rate_p"), STATE.index("rate_y")


def library_path() -> Path:
    """MuJoCo's shared library inside the ``mujoco`` package (the one its bindings use)."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return found[0]
    raise ImportError(f"MuJoCo's shared library is not in {folder}")


def export_symbols(*names: str) -> None:
    """Tell numba's JIT linker where MuJoCo's C functions ``names`` are in this process.

    ``ctypes.CDLL`` of the path the bindings loaded returns the library already mapped, so
    the addresses are those of the functions the bindings call.
    """
    lib = ctypes.CDLL(str(library_path()))
    for name in names:
        llvm.add_symbol(name, ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)


export_symbols("mj_step", "mj_getState")

_VOID_P = ir.IntType(8).as_pointer()


@intrinsic
def _mj_step(typingctx, m, d):  # pragma: no cover - compiled
    """``mj_step(m, d)`` of MuJoCo's C API, with ``m``, ``d`` the structs' addresses."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _VOID_P])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "mj_step")
        builder.call(fn, [builder.inttoptr(a, _VOID_P) for a in args])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp), codegen


@intrinsic
def _mj_get_state(typingctx, m, d, out, sig):  # pragma: no cover - compiled
    """``mj_getState(m, d, out, sig)`` of MuJoCo's C API (``out`` the address of doubles)."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _VOID_P, _VOID_P, ir.IntType(32)])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "mj_getState")
        m_, d_, out_, sig_ = args
        ptrs = [builder.inttoptr(a, _VOID_P) for a in (m_, d_, out_)]
        builder.call(fn, [*ptrs, builder.trunc(sig_, ir.IntType(32))])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp, types.uintp, types.int64), codegen


@numba.njit(cache=True, nogil=True)
def _torques(times: np.ndarray, values: np.ndarray, t: float) -> tuple[float, float]:
    """``twin.disturbance.PiecewiseConstant(times, values)(t)``: ``bisect_right`` then hold."""
    lo, hi = 0, times.size
    while lo < hi:  # bisect.bisect_right
        mid = (lo + hi) // 2
        if t < times[mid]:
            hi = mid
        else:
            lo = mid + 1
    if lo == 0:
        return 0.0, 0.0
    return values[lo - 1, 0], values[lo - 1, 1]


@numba.njit(cache=True, nogil=True)
def encoder_angle(angle: float, sign: float, cpr: float, zero: float, resolution: float) -> float:
    """What :meth:`twin.sim.Twin.sense` reads for ``angle`` (rad): whole counts from ``zero``."""
    return zero + sign * math.floor(sign * (angle - zero) * cpr / _TWO_PI + _EDGE_TOL) * resolution


@numba.njit(cache=True, nogil=True)
def run_periods(
    model: int,
    data: int,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    qfrc: np.ndarray,
    index: np.ndarray,
    rig: np.ndarray,
    noise: np.ndarray,
    dist_times: np.ndarray,
    dist_values: np.ndarray,
    ctl_params: np.ndarray,
    ctl_state: np.ndarray,
    k0: int,
    count: int,
    rows: np.ndarray,
    status: np.ndarray,
) -> None:  # pragma: no cover - compiled; tests/twin/test_closed_loop.py runs it
    """Run control periods ``k0 .. k0 + count - 1``; stop early at a NaN voltage.

    Parameters
    ----------
    model, data : int
        Addresses of the ``mjModel`` and ``mjData`` (``MjModel._address``).
    qpos, qvel, ctrl, qfrc : ndarray
        ``data.qpos``, ``data.qvel``, ``data.ctrl`` and ``data.qfrc_applied`` (views).
    index : ndarray, int64, (5,)
        qpos addresses of pitch and yaw, their dof addresses (-1 for a locked axis), and
        the physics steps per control period.
    rig : ndarray, float64, (13,)
        Per encoder (pitch, then yaw) sign, counts per revolution, zero angle (rad) and
        resolution (rad); the voltage limits (V); the control period (s); the pitch and
        yaw references (rad).
    noise : ndarray, (count, 2) or (0, 2)
        Encoder noise (rad) added to the true angles per period, or none.
    dist_times, dist_values : ndarray, (m,) and (m, 2)
        A piecewise-constant disturbance (s; N m), applied at the simulation time before
        each period and logged at ``k dt``; ``m = 0`` for none.
    ctl_params, ctl_state : ndarray
        ``HeliController.kernel_arrays``; the state is advanced in place.
    k0, count : int
        First period and number of periods.
    rows : ndarray, (count, 17) or (0, 17)
        Log rows written per period (columns of ``twin.logs.BASE_COLUMNS`` then
        ``twin.experiments.RUN_EXTRA_COLUMNS``), or no log.
    status : ndarray, int64, (3,)
        Filled as :data:`STATUS` says.
    """
    ip, iy, vp_adr, vy_adr, substeps = index[0], index[1], index[2], index[3], index[4]
    sp, cp, zp, rp = rig[0], rig[1], rig[2], rig[3]
    sy, cy, zy, ry = rig[4], rig[5], rig[6], rig[7]
    vp_max, vy_max, dt, r_p, r_y = rig[8], rig[9], rig[10], rig[11], rig[12]
    noisy = noise.shape[0] > 0
    disturbed = dist_times.size > 0
    logging = rows.shape[0] > 0
    now = np.empty(1)
    now_ptr = now.ctypes.data
    status[0] = 0
    status[1] = -1
    for i in range(count):
        k = k0 + i
        # Twin.sense: true state and the encoders' reading of it.
        th = qpos[ip] if ip >= 0 else 0.0
        ps = qpos[iy] if iy >= 0 else 0.0
        thd = qvel[vp_adr] if ip >= 0 else 0.0
        psd = qvel[vy_adr] if iy >= 0 else 0.0
        if noisy:
            mp = th + noise[i, 0]
            my = ps + noise[i, 1]
        else:
            mp = th
            my = ps
        pitch = encoder_angle(mp, sp, cp, zp, rp)
        yaw = encoder_angle(my, sy, cy, zy, ry)
        vp, vy = heli_update(ctl_params, ctl_state, pitch, yaw, r_p, r_y)
        if vp != vp or vy != vy:
            status[1] = k
            return
        # Twin.step: clip, apply, disturb, step.
        vp_c = clamp(vp, vp_max)
        vy_c = clamp(vy, vy_max)
        status[2] = 1 if (vp_c != vp or vy_c != vy) else 0
        ctrl[0] = vp_c
        ctrl[1] = vy_c
        if disturbed:
            _mj_get_state(model, data, now_ptr, _MJ_STATE_TIME)  # type: ignore[call-arg]
            tau_p, tau_y = _torques(dist_times, dist_values, now[0])
            if vp_adr >= 0:
                qfrc[vp_adr] = tau_p
            if vy_adr >= 0:
                qfrc[vy_adr] = tau_y
        for _ in range(substeps):
            _mj_step(model, data)  # type: ignore[call-arg]
        if logging:
            t = k * dt
            d_p, d_y = _torques(dist_times, dist_values, t) if disturbed else (0.0, 0.0)
            row = rows[i]
            row[0] = t
            row[1] = pitch
            row[2] = yaw
            row[3] = r_p
            row[4] = r_y
            row[5] = vp_c
            row[6] = vy_c
            row[7] = th
            row[8] = ps
            row[9] = thd
            row[10] = psd
            row[11] = ctl_state[_S_TORQUE_P]
            row[12] = ctl_state[_S_TORQUE_Y]
            row[13] = ctl_state[_S_RATE_P]
            row[14] = ctl_state[_S_RATE_Y]
            row[15] = d_p
            row[16] = d_y
        status[0] = i + 1


class CompiledLoop:
    """:func:`run_periods` bound to one twin, controller and scenario.

    Parameters
    ----------
    twin : twin.sim.Twin
        The twin, reset to the run's initial pose; its ``mjData`` is stepped in place.
    controller : controllers.HeliController
        Reset; its state arrays are advanced in place (``kernel_arrays``).
    pitch_ref, yaw_ref : float
        Set-points, rad.
    disturbance : twin.disturbance.PiecewiseConstant or None
        External torques, N m.
    """

    def __init__(
        self,
        twin: Twin,
        controller: HeliController,
        pitch_ref: float,
        yaw_ref: float,
        disturbance: PiecewiseConstant | None,
    ) -> None:
        self._twin = twin
        self._ctl = controller.kernel_arrays
        index, numbers = twin.loop_layout()
        self._index = index
        self._rig = np.concatenate([numbers, [float(pitch_ref), float(yaw_ref)]])
        if disturbance is None:
            self._times, self._values = np.empty(0), np.empty((0, 2))
        else:
            self._times = np.array(disturbance.times, dtype=np.float64)
            self._values = np.array(disturbance.values, dtype=np.float64).reshape(-1, 2)
        self.status = np.zeros(len(STATUS), dtype=np.int64)
        """Filled by each :meth:`run` as :data:`STATUS` says."""

    def run(self, k0: int, count: int, rows: np.ndarray) -> None:
        """Run periods ``k0 .. k0 + count - 1``, logging into ``rows[:count]`` (if not empty).

        Raises
        ------
        FloatingPointError
            If the controller's voltages were NaN; ``status[0]`` periods before it ran.
        """
        if (rows.shape[0] and rows.shape[0] < count) or rows.shape[1:] != (ROW_WIDTH,):
            # the compiled loop writes rows[i, j] without bounds checks
            raise ValueError(f"rows: expected ({count}, {ROW_WIDTH}) or (0, {ROW_WIDTH})")
        tw = self._twin
        d = tw.data
        p, s = self._ctl
        run_periods(
            tw.model._address, d._address, d.qpos, d.qvel, d.ctrl, d.qfrc_applied,
            self._index, self._rig, tw.draw_noise(count), self._times, self._values,
            p, s, k0, count, rows, self.status,
        )  # fmt: skip
        status = self.status
        if status[0]:  # what Twin.step leaves behind
            tw.applied = (float(d.ctrl[0]), float(d.ctrl[1]))
            tw.clipped = bool(status[2])
        if status[1] >= 0:
            raise FloatingPointError(f"controller produced NaN at t = {status[1] * tw.dt:.3f} s")
