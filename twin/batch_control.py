"""The controller inside ``mujoco.batch``: a compiled ``mjcb_control`` callback.

MuJoCo calls ``mjcb_control(m, d)`` in every ``mj_forward``, after the position and velocity
stages and before the actuation: at that point ``qpos`` is the state at ``t_k``, and the
``ctrl`` and ``qfrc_applied`` written there drive the step that follows. That is where
:meth:`twin.sim.Twin.sense` reads the encoders and :meth:`twin.sim.Twin.step` applies the
voltages and the disturbance, so a callback that does the same reproduces the twin's closed
loop. :func:`control` is that callback, compiled by numba (a C function without the GIL):
per control period it reads the encoders, steps :func:`controllers.heli_kernel.heli_update`
(the code ``HeliController.update`` runs on a rig), clips the voltages, evaluates the
disturbance at the simulation time, and writes the period's samples into a block buffer.
With it, ``Batch.step(nstep=B)`` runs ``B`` whole closed-loop periods of every simulation on
the batch's threads, with no Python between periods (:func:`twin.batch_sim.simulate_batch`).

Which simulation a call is for: each simulation's ``userdata`` (:data:`USERDATA`, sized
in the MJCF) holds :data:`MAGIC`, the address of the run's header (:data:`HEADER`) and the
simulation's row in the run's tables. A model without those slots, or whose slots do not
hold :data:`MAGIC` (every other ``MjData`` of the process: they start at zero), is left
alone, so a ``Twin`` stepped meanwhile in another thread runs as if no callback were there.
The callback is installed only while a batch steps (:func:`installed`), with a count so
that batches in several threads share it.

State and data go through MuJoCo's public ``mj_getState``/``mj_setState`` (no struct
offsets), whose C symbols numba's linker is given, as :mod:`twin.closed_loop` does.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import llvmlite.ir as ir
import mujoco
import numba
from numba.core import cgutils, types
from numba.extending import intrinsic

from controllers.heli_kernel import PARAMS, STATE, clamp, heli_update
from twin.closed_loop import _torques, encoder_angle, export_symbols
from twin.errors import UserError

__all__ = [
    "CHANNELS",
    "HEADER",
    "MAGIC",
    "ROW_DOUBLES",
    "SIM_COLUMNS",
    "USERDATA",
    "control",
    "installed",
]

USERDATA = 3
"""``nuserdata`` the batch needs in the model: :data:`MAGIC`, header address, row."""

MAGIC = 7.0368744177664e13 + 0.25  # an unlikely double, exact: marks a batch's simulation

HEADER: tuple[str, ...] = (
    "sims",  # address of the (nsim, ROW_DOUBLES) float64 table, 64-byte aligned
    "block",  # address of the (nsim, block_len, len(CHANNELS)) float64 buffer
    "block_len",  # periods per block
    "nsim",
    "dist_times",  # address of the (m,) switching times, s
    "dist_values",  # address of the (nsim, m, 2) torques, N m
    "dist_m",  # m, 0 for no disturbance
    "substeps",  # physics steps per control period
    "qpos_p", "qpos_y",  # qpos addresses of pitch and yaw, -1 for a locked axis
    "dof_p", "dof_y",  # their dof addresses
    "act_p", "act_y",  # actuator ids of the motors
    "nq", "nv",  # sizes of the models' qpos and qvel
)  # fmt: skip
"""Entries of the run's header array (float64; addresses and counts as exact doubles)."""

_NP, _NS = len(PARAMS), len(STATE)
SIM_COLUMNS: tuple[str, ...] = (
    *(f"p.{name}" for name in PARAMS),  # controllers.heli_kernel params
    *(f"s.{name}" for name in STATE),  # controllers.heli_kernel state, advanced in place
    "sign_p", "cpr_p", "zero_p", "res_p",  # pitch encoder (as Twin.loop_layout)
    "sign_y", "cpr_y", "zero_y", "res_y",  # yaw encoder
    "vmax_p", "vmax_y",  # the twin's voltage clip, V
    "ref_p", "ref_y",  # set-points, rad
    "step",  # physics steps since the block started
    "nan",  # 1.0 once the controller's voltages were NaN (then 0 V, as the numpy loop)
)  # fmt: skip
"""Columns of the per-simulation table, float64 (rows padded to :data:`ROW_DOUBLES`)."""

CHANNELS: tuple[str, ...] = ("pitch", "yaw", "v_pitch", "v_yaw", "pitch_true", "yaw_true")
"""Samples per period in the block buffer: measured angles (rad, at ``t_k``), applied
voltages (V), true angles (rad, at ``t_k``)."""

_H = {name: i for i, name in enumerate(HEADER)}
_C = {name: i for i, name in enumerate(SIM_COLUMNS)}
_H_SIMS, _H_BLOCK, _H_BLOCK_LEN, _H_NSIM = _H["sims"], _H["block"], _H["block_len"], _H["nsim"]
_H_DT, _H_DV, _H_DM, _H_SUB = _H["dist_times"], _H["dist_values"], _H["dist_m"], _H["substeps"]
_H_QP, _H_QY, _H_VP, _H_VY = _H["qpos_p"], _H["qpos_y"], _H["dof_p"], _H["dof_y"]
_H_AP, _H_AY, _H_NQ, _H_NV = _H["act_p"], _H["act_y"], _H["nq"], _H["nv"]
_C_S0, _C_ENC, _C_STEP, _C_NAN = _NP, _NP + _NS, _C["step"], _C["nan"]
ROW_DOUBLES = -(-len(SIM_COLUMNS) // 8) * 8
"""Doubles per row of the per-simulation table: :data:`SIM_COLUMNS` padded to whole 64-byte
cache lines, so that two threads stepping neighbouring simulations never write one line."""
_W = ROW_DOUBLES
_NCH = len(CHANNELS)

# mjtState bits (mujoco.mjtState), as compile-time constants.
_TIME = int(mujoco.mjtState.mjSTATE_TIME)
_QPOS = int(mujoco.mjtState.mjSTATE_QPOS)
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
_QFRC = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)
_USER = int(mujoco.mjtState.mjSTATE_USERDATA)
_READ = _TIME | _QPOS | _CTRL | _USER
_SCRATCH = 16  # doubles of stack scratch: time, qpos, ctrl and userdata of this rig (8)


export_symbols("mj_getState", "mj_setState", "mj_stateSize")

_VOID_P = ir.IntType(8).as_pointer()
_F64_P = ir.DoubleType().as_pointer()


def _state_call(symbol: str) -> object:
    """An intrinsic calling ``symbol(m, d, buffer, sig)`` (``mj_getState``/``mj_setState``)."""

    @intrinsic
    def call(typingctx, m, d, buffer, sig):  # pragma: no cover - compiled
        def codegen(context, builder, signature, args):
            fnty = ir.FunctionType(ir.VoidType(), [_VOID_P, _VOID_P, _F64_P, ir.IntType(32)])
            fn = cgutils.get_or_insert_function(builder.module, fnty, symbol)
            m_, d_, buffer_, sig_ = args
            builder.call(fn, [m_, d_, buffer_, builder.trunc(sig_, ir.IntType(32))])
            return context.get_dummy_value()

        doubles = types.CPointer(types.float64)
        return types.void(types.voidptr, types.voidptr, doubles, types.int64), codegen

    return call


_get_state = _state_call("mj_getState")
_set_state = _state_call("mj_setState")


@intrinsic
def _state_size(typingctx, m, sig):  # pragma: no cover - compiled
    """``mj_stateSize(m, sig)``."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [_VOID_P, ir.IntType(32)])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "mj_stateSize")
        m_, sig_ = args
        size = builder.call(fn, [m_, builder.trunc(sig_, ir.IntType(32))])
        return builder.sext(size, ir.IntType(64))

    return types.int64(types.voidptr, types.int64), codegen


@intrinsic
def _scratch(typingctx, n):  # pragma: no cover - compiled
    """A stack buffer of ``n`` doubles (``n`` a literal) in the calling function's frame."""
    if not isinstance(n, types.IntegerLiteral):
        return None

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, ir.DoubleType(), size=n.literal_value)

    return types.CPointer(types.float64)(n), codegen


@intrinsic
def _doubles(typingctx, address):  # pragma: no cover - compiled
    """The address (an exact double) as a pointer to doubles."""

    def codegen(context, builder, signature, args):
        as_int = builder.fptoui(args[0], ir.IntType(64))
        return builder.inttoptr(as_int, _F64_P)

    return types.CPointer(types.float64)(types.float64), codegen


@intrinsic
def _offset(typingctx, ptr, n):  # pragma: no cover - compiled
    """``ptr + n`` (doubles)."""

    def codegen(context, builder, signature, args):
        return builder.gep(args[0], [args[1]])

    return types.CPointer(types.float64)(types.CPointer(types.float64), types.intp), codegen


@numba.cfunc(types.void(types.voidptr, types.voidptr), cache=True)
def control(m, d):  # pragma: no cover - compiled; tests/twin/test_batch_sim.py runs it
    """``mjcb_control``: one control period of a batch's simulation (see the module)."""
    # One read of time, qpos, ctrl and userdata (mj_getState's order); the userdata are last.
    size = _state_size(m, _READ)
    if size < USERDATA or size > _SCRATCH:
        return
    buf = _scratch(_SCRATCH)
    _get_state(m, d, buf, _READ)
    ud = size - USERDATA
    if buf[ud] != MAGIC:
        return
    head = numba.carray(_doubles(buf[ud + 1]), len(HEADER))
    row = int(buf[ud + 2])
    nsim = int(head[_H_NSIM])
    sims = numba.carray(_doubles(head[_H_SIMS]), (nsim, _W))
    sim = sims[row]
    step = int(sim[_C_STEP])
    sim[_C_STEP] = step + 1.0
    substeps = int(head[_H_SUB])
    if step % substeps != 0:  # within a period: ctrl and qfrc_applied hold (state rows)
        return
    period = step // substeps
    block_len = int(head[_H_BLOCK_LEN])
    if period >= block_len:  # more steps than the block has room for: not ours to log
        return
    # Twin.sense: the encoders' reading of the state at t_k.
    now = buf[0]
    ip, iy = int(head[_H_QP]), int(head[_H_QY])
    th = buf[1 + ip] if ip >= 0 else 0.0
    ps = buf[1 + iy] if iy >= 0 else 0.0
    e = _C_ENC
    sp, cp, zp, rp = sim[e], sim[e + 1], sim[e + 2], sim[e + 3]
    sy, cy, zy, ry = sim[e + 4], sim[e + 5], sim[e + 6], sim[e + 7]
    vp_max, vy_max, r_p, r_y = sim[e + 8], sim[e + 9], sim[e + 10], sim[e + 11]
    pitch = encoder_angle(th, sp, cp, zp, rp)
    yaw = encoder_angle(ps, sy, cy, zy, ry)
    vp, vy = heli_update(sim[:_NP], sim[_C_S0:_C_ENC], pitch, yaw, r_p, r_y)
    if vp != vp or vy != vy:  # the numpy loop's rule: the simulation fails and gets 0 V
        sim[_C_NAN] = 1.0
        vp = 0.0
        vy = 0.0
    # Twin.step: clip, apply, disturb.
    vp_c = clamp(vp, vp_max)
    vy_c = clamp(vy, vy_max)
    nq = int(head[_H_NQ])
    ctrl = _offset(buf, 1 + nq)  # the ctrl segment of the read, written back as it is
    ctrl[int(head[_H_AP])] = vp_c
    ctrl[int(head[_H_AY])] = vy_c
    _set_state(m, d, ctrl, _CTRL)
    dist_m = int(head[_H_DM])
    if dist_m > 0:
        times = numba.carray(_doubles(head[_H_DT]), dist_m)
        values = numba.carray(_doubles(head[_H_DV]), (nsim, dist_m, 2))
        tau_p, tau_y = _torques(times, values[row], now)
        nv = int(head[_H_NV])  # <= nq, so within the scratch, as the read was
        f = _scratch(_SCRATCH)  # qfrc_applied: the disturbance on its dofs, 0 elsewhere
        for j in range(nv):
            f[j] = 0.0
        vp_adr, vy_adr = int(head[_H_VP]), int(head[_H_VY])
        if vp_adr >= 0:
            f[vp_adr] = tau_p
        if vy_adr >= 0:
            f[vy_adr] = tau_y
        _set_state(m, d, f, _QFRC)
    # Simulation-major: a simulation's periods are one run of memory, written in order.
    out = numba.carray(_doubles(head[_H_BLOCK]), (nsim, block_len, _NCH))[row, period]
    out[0] = pitch
    out[1] = yaw
    out[2] = vp_c
    out[3] = vy_c
    out[4] = th
    out[5] = ps


_ADDRESS = control.address
assert _ADDRESS is not None  # compiled above
_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(_ADDRESS)
_lock = threading.Lock()
_users = 0


@contextmanager
def installed() -> Iterator[None]:
    """:func:`control` as MuJoCo's ``mjcb_control`` for the duration of the block.

    Nested and concurrent uses share one installation; the last to leave removes it.

    Raises
    ------
    UserError
        If another ``mjcb_control`` is installed (the callback is global in MuJoCo).
    """
    global _users
    with _lock:
        if _users == 0:
            current = mujoco.get_mjcb_control()
            if current is not None and current is not _CALLBACK:
                raise UserError(
                    "batch simulation: another mjcb_control callback is installed; "
                    "the compiled batch controller needs MuJoCo's control callback"
                )
            mujoco.set_mjcb_control(_CALLBACK)
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                mujoco.set_mjcb_control(None)
