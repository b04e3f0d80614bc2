"""Many closed-loop runs at once on ``mujoco.batch``, with the controller inside the steps.

:func:`simulate_batch` is :func:`twin.experiments.simulate` for ``nsim`` simulations: each has
its own compiled model (a rig from :func:`twin.rig.load_rig`, so that the MJCF stays the one
home of every parameter; ``Batch.set_models`` runs simulation ``i`` on ``models[i]``), its own
initial pose and its own piecewise-constant disturbance, and its own controller configuration
(from a :class:`controllers.batch.BatchHeliController`). The loop per control period is the
scalar twin's (:class:`twin.sim.Twin`): read the encoders at ``t_k`` (quantised exactly as
:mod:`twin.calibration`), compute the voltages, clip them to the rig's limits, apply them and
the disturbance torques for ``substeps`` physics steps.

Two engines give the same doubles (tested against each other and against the scalar twin):

- ``"compiled"`` (the default): the period's work runs inside MuJoCo's ``mj_step`` as a
  compiled ``mjcb_control`` callback (:mod:`twin.batch_control`), calling the controller's
  one compiled law (:func:`controllers.heli_kernel.heli_update`, what a rig runs). One
  ``Batch`` on ``nthread`` of MuJoCo's threads then steps a whole block of periods per call,
  each simulation's data hot in the cache, with no Python and no GIL between periods.
- ``"numpy"``: the loop in Python per period, with the controller vectorised over the batch
  in numpy (:class:`controllers.batch.BatchHeliController`), one lane (a contiguous share of
  the simulations, a one-thread ``Batch`` and a controller of its own) per Python thread;
  ``Batch.step`` releases the GIL, so a lane's numpy runs while the others step.

``mujoco.batch`` is bit-identical to one ``MjData`` per simulation at any thread count, and
both controllers are bit-identical to the scalar one, so a simulation of a batch gives the
doubles of ``Twin`` + ``HeliController``, whatever the engine, the number of threads and
whichever other simulations share its batch. ``helitwin bench --only batch`` measures the
compiled engine against the serial closed loop and from 1 to 2 threads.

Metrics are accumulated as the run goes, in blocks of :data:`BLOCK_STEPS` control periods, with
the definitions of :func:`twin.metrics.axis_metrics` (a test checks them against it), so a
batch needs memory for its state only, not for ``nsim x steps`` samples.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from controllers.batch import BatchHeliController
from controllers.helicopter import HeliController
from twin import batch_control
from twin.batch_control import CHANNELS
from twin.disturbance import PiecewiseConstant
from twin.errors import UserError
from twin.rig import RigParams

__all__ = [
    "AXIS_METRICS",
    "BLOCK_STEPS",
    "STOP_MARGIN_RAD",
    "BatchDisturbance",
    "BatchRun",
    "simulate_batch",
]

BLOCK_STEPS = 500  # control periods per block of the metric accumulators
STOP_MARGIN_RAD = math.radians(0.5)  # within this of a pitch stop counts as on it, rad
_EDGE_TOL = 1e-9  # twin.calibration's edge tolerance of the quadrature count, steps
_SAT_RTOL = 1e-9  # twin.metrics: |v| >= v_max (1 - 1e-9) counts as saturated
AXIS_METRICS = (
    "step",
    "overshoot_percent",
    "rise_time",
    "settling_time",
    "steady_state_error",
    "max_abs_error_last",
    "peak_voltage",
    "saturated_fraction",
)


@dataclass(frozen=True)
class BatchDisturbance:
    """Piecewise-constant external torques of ``nsim`` simulations on shared switching times.

    Parameters
    ----------
    times : ndarray, (m,)
        Switching times, s, increasing (the same for every simulation).
    values : ndarray, (nsim, m, 2)
        ``(tau_pitch, tau_yaw)``, N m, held from ``times[j]`` to ``times[j + 1]``; zero before
        ``times[0]`` (as :class:`twin.disturbance.PiecewiseConstant`).
    """

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if times.ndim != 1 or values.ndim != 3 or values.shape[1:] != (times.size, 2):
            raise ValueError(
                f"disturbance: expected times (m,) and values (nsim, m, 2), got {times.shape}"
                f" and {values.shape}"
            )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def case(self, i: int) -> PiecewiseConstant:
        """Simulation ``i``'s disturbance as the scalar twin takes it."""
        return PiecewiseConstant(
            tuple(float(t) for t in self.times),
            tuple((float(a), float(b)) for a, b in self.values[i]),
        )

    def subset(self, ids: Sequence[int] | np.ndarray) -> BatchDisturbance:
        """The disturbances of some simulations."""
        return BatchDisturbance(self.times, self.values[np.asarray(ids, dtype=int)])


@dataclass
class BatchRun:
    """What a batch of runs did, per simulation (arrays of shape ``(nsim,)``).

    Attributes
    ----------
    pitch, yaw : dict of str to ndarray
        :data:`AXIS_METRICS` of each axis in :func:`twin.metrics.axis_metrics`' definitions
        (rad, s, V, percent; NaN where undefined, ``inf`` settling when not settled).
    finite : ndarray of bool
        No NaN or infinity in the angles and voltages.
    hit_stop : ndarray of bool
        The pitch came within :data:`STOP_MARGIN_RAD` of a stop after it had left both
        (the run starting on the lower stop does not count).
    warnings : ndarray of int
        MuJoCo warnings raised in the simulation.
    trajectories : dict of str to ndarray, optional
        With ``record=True``: ``t`` (n,) and ``pitch, yaw`` (measured), ``v_pitch, v_yaw``
        (applied), ``pitch_true, yaw_true``, each (nsim, n).
    """

    pitch: dict[str, np.ndarray]
    yaw: dict[str, np.ndarray]
    finite: np.ndarray
    hit_stop: np.ndarray
    warnings: np.ndarray
    trajectories: dict[str, np.ndarray] | None = field(default=None)


class _AxisAccumulator:
    """:func:`twin.metrics.axis_metrics` of ``nsim`` responses, fed block by block.

    The step is from ``y0`` (the initial pose) to ``ref``; the run's samples are at
    ``t_k = k dt``, ``k = 0 .. n-1``, and the steady-state window is ``t >= t_{n-1} - window``.
    """

    def __init__(
        self,
        y0: np.ndarray,
        ref: float,
        v_max: np.ndarray,
        t_last: float,
        window: float,
        band: float = 0.02,
    ) -> None:
        n = y0.size
        self.y0 = y0
        self.ref = ref
        self.step = ref - y0
        self.has_step = np.abs(self.step) >= 1e-12
        self.safe_step = np.where(self.has_step, self.step, 1.0)
        self.v_lim = v_max * (1 - _SAT_RTOL)
        self.tail_from = t_last - window
        self.band = band
        self.xmax = np.full(n, -np.inf)
        self.cross = {0.1: np.full(n, np.nan), 0.9: np.full(n, np.nan)}
        self.prev_x = np.zeros(n)
        self.prev_t = 0.0
        self.started = False
        self.last_out = np.full(n, -1, dtype=np.int64)  # index of the last sample outside band
        self.tail_sum = np.zeros(n)
        self.tail_n = 0
        self.tail_max = np.zeros(n)
        self.peak = np.zeros(n)
        self.nsat = np.zeros(n, dtype=np.int64)
        self.count = 0

    def feed(self, k0: int, t: np.ndarray, y: np.ndarray, v: np.ndarray) -> None:
        """Samples ``k0 .. k0 + B - 1``: times ``t`` (B,), angles ``y`` and voltages ``v``.

        ``y`` and ``v`` are step-major, ``(B, nsim)``: a block that fits in the cache, whose
        rows the loop writes one per period.
        """
        x = y - self.y0
        x /= self.safe_step
        np.maximum(self.xmax, x.max(axis=0), out=self.xmax)
        for level, first in self.cross.items():
            pending = np.flatnonzero(np.isnan(first))  # not yet crossed: shrinks to nothing
            if not pending.size:
                continue
            xp = x if pending.size == x.shape[1] else x[:, pending]
            above = xp >= level
            hit = above.any(axis=0)
            if not hit.any():
                continue
            cols = np.flatnonzero(hit)
            rows = pending[cols]
            j = above[:, cols].argmax(axis=0)  # first sample at or above the level
            x1 = xp[j, cols]
            prev = j > 0
            x0 = np.where(prev, xp[np.maximum(j - 1, 0), cols], self.prev_x[rows])
            t1 = t[j]
            t0 = np.where(prev, t[np.maximum(j - 1, 0)], self.prev_t)
            with np.errstate(invalid="ignore", divide="ignore"):
                interp = t0 + (level - x0) / (x1 - x0) * (t1 - t0)
            at_start = (j == 0) & (not self.started)
            first[rows] = np.where(at_start, t[0], interp)
        dev = x - 1.0
        np.abs(dev, out=dev)
        outside = dev > self.band
        has = outside.any(axis=0)
        last = outside.shape[0] - 1 - outside[::-1].argmax(axis=0)
        self.last_out = np.where(has, k0 + last, self.last_out)
        tail = t >= self.tail_from
        if tail.any():
            err = y[tail] - self.ref
            np.abs(err, out=err)
            # Sample after sample, not numpy's pairwise sum, whose grouping could depend on
            # the batch's size or its blocks.
            total = self.tail_sum
            for row in err:
                total += row
            self.tail_n += len(err)
            np.maximum(self.tail_max, err.max(axis=0), out=self.tail_max)
        av = np.abs(v)
        np.maximum(self.peak, av.max(axis=0), out=self.peak)
        self.nsat += (av >= self.v_lim).sum(axis=0)
        self.count += y.shape[0]
        self.prev_x = x[-1].copy()
        self.prev_t = float(t[-1])
        self.started = True

    def result(self, dt: float) -> dict[str, np.ndarray]:
        """The metrics, as :class:`twin.metrics.AxisMetrics` fields (NaN for no step)."""
        n = self.count
        nan = np.nan
        overshoot = 100.0 * np.maximum(0.0, self.xmax - 1.0)
        rise = self.cross[0.9] - self.cross[0.1]
        settling = np.where(
            self.last_out < 0,
            0.0,
            np.where(self.last_out == n - 1, np.inf, (self.last_out + 1) * dt),
        )
        return {
            "step": self.step,
            "overshoot_percent": np.where(self.has_step, overshoot, nan),
            "rise_time": np.where(self.has_step, rise, nan),
            "settling_time": np.where(self.has_step, settling, nan),
            "steady_state_error": self.tail_sum / max(self.tail_n, 1),
            "max_abs_error_last": self.tail_max,
            "peak_voltage": self.peak,
            "saturated_fraction": self.nsat / max(n, 1),
        }


def _address(model: mujoco.MjModel, joint: str, table: str) -> int | None:
    try:
        return int(getattr(model, table)[model.joint(joint).id])
    except KeyError:  # the axis is locked: its joint was removed
        return None


def _encoder(
    angle: np.ndarray, cpr: np.ndarray, sign: np.ndarray, zero: np.ndarray, resolution: np.ndarray
) -> np.ndarray:
    """Measured angle, rad: :func:`twin.calibration.angle_to_counts` then ``counts_to_angle``.

    ``sign (angle - zero) cpr / 2 pi`` counts, floored, times ``sign`` and ``resolution``
    (``2 pi / cpr``, rad per count), plus ``zero``: the same double operations in the same
    order as the scalar functions, vectorised and in place.
    """
    steps = angle - zero
    np.multiply(sign, steps, out=steps)
    steps *= cpr
    steps /= 2.0 * math.pi
    steps += _EDGE_TOL
    counts = np.floor(steps, out=steps)
    np.multiply(sign, counts, out=counts)
    counts *= resolution
    counts += zero
    return counts


def simulate_batch(
    models: Sequence[mujoco.MjModel],
    controller: BatchHeliController,
    pitch_ref: float,
    yaw_ref: float,
    duration: float,
    pitch0: np.ndarray | Sequence[float | None] | None = None,
    yaw0: np.ndarray | Sequence[float] | None = None,
    disturbance: BatchDisturbance | None = None,
    *,
    nthread: int = 1,
    record: bool = False,
    steady_window: float = 5.0,
    progress: Callable[[float], None] | None = None,
    engine: str = "compiled",
) -> BatchRun:
    """Run ``len(models)`` closed loops for ``duration`` s on one :class:`mujoco.batch.Batch`.

    Parameters
    ----------
    models : sequence of mujoco.MjModel
        One compiled rig model per simulation (:attr:`twin.rig.Rig.model`), all from the
        helitwin MJCF with the same structure, timestep and control rate.
    controller : BatchHeliController
        ``len(models)`` controllers; its period must be the rigs' control period, s.
    pitch_ref, yaw_ref : float
        Set-points, rad (as :class:`twin.experiments.Scenario`).
    duration : float
        Simulated time, s; ``round(duration / dt)`` control periods.
    pitch0, yaw0 : array_like (nsim,), optional
        Initial poses, rad; a pitch of None or NaN (or ``pitch0=None``) is the rest pose on the
        lower stop, a missing yaw is 0.
    disturbance : BatchDisturbance, optional
        External torques, evaluated at the simulation time before each period (as ``Twin``).
    nthread : int, default 1
        Threads: MuJoCo's threads of the ``Batch`` (compiled engine), or Python threads each
        running a contiguous share of the simulations on a ``Batch`` and a controller of its
        own (numpy engine). Results do not depend on it. The compiled engine, or the numpy
        engine with more than one thread, takes the configurations from ``controller`` and
        leaves its state alone.
    record : bool, default False
        Keep every sample in :attr:`BatchRun.trajectories` (memory ``6 nsim n`` doubles).
    steady_window : float, default 5.0
        Seconds at the end for the steady-state metrics, s.
    progress : callable, optional
        Called with the fraction done.
    engine : {"compiled", "numpy"}, default "compiled"
        ``"compiled"``: the controller runs inside MuJoCo's steps as a compiled
        ``mjcb_control`` callback (:mod:`twin.batch_control`), one ``Batch`` on ``nthread``
        of MuJoCo's threads steps whole blocks of periods, and no Python runs between
        periods; it needs the MJCF's ``userdata`` slots (models without them run on
        ``"numpy"``). ``"numpy"``: the loop above in Python, with ``controller`` vectorised in
        numpy, one lane per thread. Both give the same doubles.

    Returns
    -------
    BatchRun
        Metrics per simulation (and the samples with ``record``).

    Raises
    ------
    UserError
        If the models disagree in timing or the controller does not fit them.
    """
    models = list(models)
    nsim = len(models)
    if nsim == 0:
        raise UserError("batch simulation: need at least one model")
    if controller.nsim != nsim:
        raise UserError(f"batch simulation: {controller.nsim} controllers for {nsim} models")
    by_id: dict[int, RigParams] = {}  # a model shared by many simulations is read once
    for m in models:
        if id(m) not in by_id:
            by_id[id(m)] = RigParams.from_model(m)
    params = [by_id[id(m)] for m in models]
    p0 = params[0]
    for i, p in enumerate(params):
        if (p.timestep, p.substeps, p.control_period) != (
            p0.timestep,
            p0.substeps,
            p0.control_period,
        ):
            raise UserError(
                f"batch simulation: model {i} has another timestep or control rate than model 0"
            )
    dt = p0.control_period
    if abs(controller.dt - dt) > 1e-12 * dt:
        raise UserError(
            f"batch simulation: controller period {controller.dt} s, rig control period {dt} s"
        )
    if nthread < 1:
        raise UserError(f"batch simulation: nthread must be >= 1, got {nthread}")
    n = round(duration / dt)
    if n < 1:
        raise UserError(f"batch simulation: duration {duration} s is shorter than one period")

    def column(name: str) -> np.ndarray:
        return np.array([getattr(p, name) for p in params], dtype=float)

    pitch_min, pitch_max = column("pitch_min"), column("pitch_max")
    if pitch0 is None:
        start_p = pitch_min.copy()
    else:
        start_p = np.array([np.nan if v is None else v for v in pitch0], dtype=float)
        start_p = np.where(np.isnan(start_p), pitch_min, start_p)
    start_y = np.zeros(nsim) if yaw0 is None else np.asarray(yaw0, dtype=float).copy()
    if start_p.shape != (nsim,) or start_y.shape != (nsim,):
        raise UserError(f"batch simulation: expected {nsim} initial poses")
    bad = np.flatnonzero((start_p < pitch_min - 1e-9) | (start_p > pitch_max + 1e-9))
    if bad.size:
        i = int(bad[0])
        raise UserError(
            f"simulation {i}: initial pitch {math.degrees(start_p[i]):.2f} deg is outside the "
            f"stops [{math.degrees(pitch_min[i]):.2f}, {math.degrees(pitch_max[i]):.2f}] deg"
        )
    if disturbance is not None and disturbance.values.shape[0] != nsim:
        raise UserError(f"batch simulation: disturbance for {disturbance.values.shape[0]} sims")
    sims = _Sims(
        models=models,
        start_p=start_p,
        start_y=start_y,
        pitch_min=pitch_min,
        pitch_max=pitch_max,
        vmax_p=column("v_pitch_max"),
        vmax_y=column("v_yaw_max"),
        cpr_p=column("pitch_cpr"),
        cpr_y=column("yaw_cpr"),
        sign_p=column("pitch_sign"),
        sign_y=column("yaw_sign"),
        values=None if disturbance is None else disturbance.values,
    )
    loop = _Loop(
        pitch_ref=pitch_ref,
        yaw_ref=yaw_ref,
        n=n,
        dt=dt,
        substeps=p0.substeps,
        times=None if disturbance is None else disturbance.times,
        record=record,
        steady_window=steady_window,
    )
    if engine not in ("compiled", "numpy"):
        raise UserError(f"batch simulation: engine must be 'compiled' or 'numpy', got {engine!r}")
    if engine == "compiled" and all(m.nuserdata == batch_control.USERDATA for m in models):
        return _run_compiled(sims, controller, loop, progress, nthread)
    lanes = min(nthread, nsim)
    if lanes == 1:
        return _run_lane(sims, controller, loop, progress, threading.Event())
    # One lane per thread: a contiguous share of the simulations on a Batch and a controller
    # of its own. Batch.step releases the GIL, so the lanes' numpy (a tenth of a step) runs
    # while the other lanes step, which MuJoCo's threads within one Batch cannot give: the
    # controller between two steps would be serial.
    bounds = np.linspace(0, nsim, lanes + 1).round().astype(int)
    parts = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
    configs = controller.configs
    stop = threading.Event()
    results: list[BatchRun | BaseException | None] = [None] * lanes

    def work(j: int) -> None:
        try:
            results[j] = _run_lane(
                sims.subset(parts[j]),
                BatchHeliController(configs[parts[j]]),
                loop,
                progress if j == 0 else None,
                stop,
            )
        except BaseException as exc:  # handed to the caller's thread
            stop.set()
            results[j] = exc

    threads = [threading.Thread(target=work, args=(j,), daemon=True) for j in range(1, lanes)]
    for t in threads:
        t.start()
    try:
        work(0)
    finally:
        if not isinstance(results[0], BatchRun):
            stop.set()  # Ctrl-C or an error in this lane: the others stop at their next block
        for t in threads:
            t.join()
    errors = [r for r in results if isinstance(r, BaseException)]
    if errors:  # the lane's own error, not the others' _Stopped
        raise next((e for e in errors if not isinstance(e, _Stopped)), errors[0])
    return _concat([r for r in results if isinstance(r, BatchRun)])


@dataclass(frozen=True)
class _Sims:
    """The per-simulation inputs of :func:`simulate_batch`, arrays of shape ``(nsim,)``."""

    models: list[mujoco.MjModel]
    start_p: np.ndarray
    start_y: np.ndarray
    pitch_min: np.ndarray
    pitch_max: np.ndarray
    vmax_p: np.ndarray
    vmax_y: np.ndarray
    cpr_p: np.ndarray
    cpr_y: np.ndarray
    sign_p: np.ndarray
    sign_y: np.ndarray
    values: np.ndarray | None  # disturbance values (nsim, m, 2), N m

    def subset(self, part: slice) -> _Sims:
        """The simulations ``part`` of these."""
        arrays = {
            name: value[part]
            for name, value in vars(self).items()
            if isinstance(value, np.ndarray) and name != "values"
        }
        values = None if self.values is None else self.values[part]
        return _Sims(models=self.models[part], values=values, **arrays)


@dataclass(frozen=True)
class _Loop:
    """What every lane of :func:`simulate_batch` shares."""

    pitch_ref: float
    yaw_ref: float
    n: int  # control periods
    dt: float  # control period, s
    substeps: int
    times: np.ndarray | None  # disturbance switching times, s
    record: bool
    steady_window: float


class _Stopped(Exception):
    """Another lane failed or was interrupted."""


class _Encoders:
    """The encoders' reading of ``nsim`` true angles, as :meth:`twin.sim.Twin.sense`'s."""

    def __init__(self, sims: _Sims) -> None:
        self.sims = sims
        self.zero_y = np.zeros(len(sims.models))
        self.res_p = 2.0 * math.pi / sims.cpr_p  # rad per count
        self.res_y = 2.0 * math.pi / sims.cpr_y

    def read(self, th: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured pitch and yaw (rad) for true ``th``, ``ps`` (rad; overwritten)."""
        s = self.sims
        return (
            _encoder(th, s.cpr_p, s.sign_p, s.pitch_min, self.res_p),
            _encoder(ps, s.cpr_y, s.sign_y, self.zero_y, self.res_y),
        )


class _Start:
    """A ``Batch`` of ``sims`` on ``nthread`` threads at their initial poses, as
    ``Twin.reset`` leaves a twin (``mj_forward`` done), and where its axes are."""

    def __init__(self, sims: _Sims, nthread: int) -> None:
        m0 = sims.models[0]
        qa_p, qa_y = _address(m0, "pitch", "jnt_qposadr"), _address(m0, "yaw", "jnt_qposadr")
        va_p, va_y = _address(m0, "pitch", "jnt_dofadr"), _address(m0, "yaw", "jnt_dofadr")
        act_p, act_y = m0.actuator("pitch_motor").id, m0.actuator("yaw_motor").id
        self.layout = (qa_p, qa_y, va_p, va_y, act_p, act_y)
        """qpos addresses of pitch and yaw, their dof addresses (None: locked), actuator ids."""
        b = self.batch = mjbatch.Batch(m0, len(sims.models), nthread)
        b.set_models(sims.models)
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        self.qpos = b.bind("qpos")
        if qa_p is not None:
            self.qpos[:, qa_p] = sims.start_p
        if qa_y is not None:
            self.qpos[:, qa_y] = sims.start_y
        b.forward()
        self.encoders = _Encoders(sims)

    def true_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Pitch and yaw now (rad, copies; 0 for a locked axis)."""
        qa_p, qa_y = self.layout[0], self.layout[1]
        nsim = self.qpos.shape[0]
        th = self.qpos[:, qa_p].copy() if qa_p is not None else np.zeros(nsim)
        ps = self.qpos[:, qa_y].copy() if qa_y is not None else np.zeros(nsim)
        return th, ps


def _run_lane(
    sims: _Sims,
    controller: BatchHeliController,
    loop: _Loop,
    progress: Callable[[float], None] | None,
    stop: threading.Event,
) -> BatchRun:
    """The closed loops of ``sims`` on one ``Batch`` (one thread): see :func:`simulate_batch`."""
    nsim = len(sims.models)
    n, pitch_ref, yaw_ref = loop.n, loop.pitch_ref, loop.yaw_ref
    vmax_p, vmax_y = sims.vmax_p, sims.vmax_y
    disturbance = None
    if sims.values is not None and loop.times is not None:
        disturbance = BatchDisturbance(loop.times, sims.values)
    start = _Start(sims, 1)
    b, measured, true_angles = start.batch, start.encoders.read, start.true_angles
    _, _, va_p, va_y, act_p, act_y = start.layout
    ctrl, qfrc, sim_time = b.bind("ctrl"), b.bind("qfrc_applied"), b.bind("time")
    th, ps = true_angles()
    controller.reset(*measured(th, ps))
    metrics = _Metrics(sims, loop)
    rec = _Recorder(nsim, n) if loop.record else None
    block = min(BLOCK_STEPS, n)
    # Step-major blocks (one contiguous row per period): the loop writes a row, and the
    # accumulators reduce along the steps over a block that stays in the cache.
    buf = np.empty((len(CHANNELS), block, nsim))
    b_mp, b_my, b_vp, b_vy, b_th, b_ps = buf
    every = max(1, n // 100)
    substeps = loop.substeps
    update, step = controller.update, b.step
    k0 = 0
    for k in range(n):
        th, ps = true_angles()
        mp, my = measured(th, ps)
        vp, vy = update(mp, my, pitch_ref, yaw_ref)
        nan = np.isnan(vp)
        nan |= np.isnan(vy)
        if nan.any():  # Twin.step refuses NaN; here the simulation fails and gets 0 V
            metrics.finite &= ~nan
            vp = np.where(nan, 0.0, vp)
            vy = np.where(nan, 0.0, vy)
        i = k - k0
        row_vp, row_vy = b_vp[i], b_vy[i]
        np.minimum(np.maximum(vp, -vmax_p), vmax_p, out=row_vp)  # Twin.step's clip
        np.minimum(np.maximum(vy, -vmax_y), vmax_y, out=row_vy)
        ctrl[:, act_p] = row_vp
        ctrl[:, act_y] = row_vy
        if disturbance is not None:
            j = np.searchsorted(disturbance.times, sim_time, side="right") - 1
            tau = np.where(
                (j >= 0)[:, None], disturbance.values[np.arange(nsim), np.maximum(j, 0)], 0.0
            )
            if va_p is not None:
                qfrc[:, va_p] = tau[:, 0]
            if va_y is not None:
                qfrc[:, va_y] = tau[:, 1]
        step(nstep=substeps)
        b_mp[i] = mp
        b_my[i] = my
        b_th[i] = th
        b_ps[i] = ps
        if i == block - 1 or k == n - 1:
            metrics.feed(k0, buf[:, : i + 1])
            if rec is not None:
                rec.store(k0, buf[:, : i + 1])
            k0 = k + 1
            if stop.is_set():
                raise _Stopped
        if progress is not None and k % every == 0:
            progress(k / n)
    warnings = b.warning[:, :, 1].sum(axis=1).astype(int)  # (lastinfo, number)
    return metrics.result(warnings, None if rec is None else rec.trajectories(loop.dt))


def _run_compiled(
    sims: _Sims,
    controller: BatchHeliController,
    loop: _Loop,
    progress: Callable[[float], None] | None,
    nthread: int,
) -> BatchRun:
    """The closed loops of ``sims`` with the controller inside ``Batch.step``.

    Each simulation's controller is a ``HeliController`` of its configuration, reset on the
    encoders' first reading as the numpy loop resets its controller; its kernel arrays are
    rows of a table that :func:`twin.batch_control.control` advances per period. A block of
    :data:`BLOCK_STEPS` periods is one ``Batch.step`` call; its samples come back in the
    block buffer and feed the metrics as the numpy loop's blocks do.
    """
    from controllers.heli_kernel import PARAMS, STATE

    bc = batch_control
    nsim = len(sims.models)
    n = loop.n
    start = _Start(sims, max(1, min(nthread, nsim)))  # userdata 0 so far: no control yet
    b, enc = start.batch, start.encoders
    qa_p, qa_y, va_p, va_y, act_p, act_y = start.layout
    userdata = b.bind("userdata")
    mp0, my0 = enc.read(*start.true_angles())

    col = {name: i for i, name in enumerate(bc.SIM_COLUMNS)}
    table = _aligned_zeros(nsim, bc.ROW_DOUBLES)
    np_, ns_ = len(PARAMS), len(STATE)
    scalar: dict[int, HeliController] = {}  # one controller per distinct configuration
    for i, config in enumerate(controller.configs):
        ctl = scalar.get(id(config))
        if ctl is None:
            ctl = scalar[id(config)] = HeliController(config)
        ctl.reset(float(mp0[i]), float(my0[i]))
        p, s_ = ctl.kernel_arrays
        table[i, :np_] = p
        table[i, np_ : np_ + ns_] = s_
    encoder: dict[str, np.ndarray | float] = {
        "sign_p": sims.sign_p, "cpr_p": sims.cpr_p, "zero_p": sims.pitch_min, "res_p": enc.res_p,
        "sign_y": sims.sign_y, "cpr_y": sims.cpr_y, "zero_y": enc.zero_y, "res_y": enc.res_y,
        "vmax_p": sims.vmax_p, "vmax_y": sims.vmax_y,
        "ref_p": loop.pitch_ref, "ref_y": loop.yaw_ref,
    }  # fmt: skip
    for name, value in encoder.items():
        table[:, col[name]] = value
    block = min(BLOCK_STEPS, n)
    # Two block buffers: the metrics of one block are reduced (numpy, another Python thread)
    # while MuJoCo's threads step the next into the other, so no core waits for them.
    bufs = [np.full((nsim, block, len(CHANNELS)), np.nan) for _ in range(2)]
    if sims.values is not None and loop.times is not None:
        dist_times = np.ascontiguousarray(loop.times, dtype=np.float64)
        dist_values = np.ascontiguousarray(sims.values, dtype=np.float64)
        dist_m = dist_times.size
    else:
        dist_times, dist_values, dist_m = np.zeros(1), np.zeros((nsim, 1, 2)), 0

    def adr(a: int | None) -> float:
        return -1.0 if a is None else float(a)

    header = np.array(
        [
            table.ctypes.data, bufs[0].ctypes.data, block, nsim,
            dist_times.ctypes.data, dist_values.ctypes.data, dist_m, loop.substeps,
            adr(qa_p), adr(qa_y), adr(va_p), adr(va_y), act_p, act_y, b.model.nq, b.model.nv,
        ],
        dtype=np.float64,
    )  # fmt: skip
    assert header.size == len(bc.HEADER)
    userdata[:, 0] = bc.MAGIC
    userdata[:, 1] = float(header.ctypes.data)
    userdata[:, 2] = np.arange(nsim, dtype=np.float64)
    metrics = _Metrics(sims, loop)
    rec = _Recorder(nsim, n) if loop.record else None
    step_col, nan_col = col["step"], col["nan"]
    block_slot = bc.HEADER.index("block")

    def reduce(k0: int, part: np.ndarray, ok: np.ndarray) -> None:
        metrics.finite &= ok
        samples = part.transpose(2, 1, 0)  # step-major views: channels x periods x sims
        metrics.feed(k0, samples)
        if rec is not None:
            rec.store(k0, samples)

    pending: Future[None] | None = None
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="batch-metrics") as pool:
        try:
            with bc.installed():
                for j, k0 in enumerate(range(0, n, block)):
                    count = min(block, n - k0)
                    buf = bufs[j % 2]
                    header[block_slot] = buf.ctypes.data
                    table[:, step_col] = 0.0
                    b.step(nstep=count * loop.substeps)
                    # A simulation MuJoCo reset (a warning) lost its userdata: it stopped
                    # being controlled, so its samples are not the closed loop's: failed.
                    ok = (table[:, step_col] == count * loop.substeps) & (table[:, nan_col] == 0)
                    if pending is not None:
                        pending.result()  # the other buffer is free again, and errors surface
                    pending = pool.submit(reduce, k0, buf[:, :count], ok)
                    if progress is not None:
                        progress((k0 + count) / n)
                if pending is not None:
                    pending.result()
        finally:
            userdata[:, 0] = 0.0  # no stale address survives the run (Batch.get_data, say)
    # the tables must outlive every call that read them
    del header, table, bufs, dist_times, dist_values
    warnings = b.warning[:, :, 1].sum(axis=1).astype(int)  # (lastinfo, number)
    return metrics.result(warnings, None if rec is None else rec.trajectories(loop.dt))


def _aligned_zeros(rows: int, cols: int) -> np.ndarray:
    """A C-contiguous float64 ``(rows, cols)`` array of zeros starting on a 64-byte line."""
    raw = np.zeros(rows * cols + 8)
    skip = (-raw.ctypes.data % 64) // 8
    return raw[skip : skip + rows * cols].reshape(rows, cols)


class _Metrics:
    """The per-simulation metrics of a run, fed a block of samples at a time."""

    def __init__(self, sims: _Sims, loop: _Loop) -> None:
        nsim = len(sims.models)
        self.dt = loop.dt
        self.times = np.arange(loop.n) * loop.dt  # t_k = k dt, as twin.experiments.simulate
        t_last = (loop.n - 1) * loop.dt
        window = loop.steady_window
        self.acc_p = _AxisAccumulator(sims.start_p, loop.pitch_ref, sims.vmax_p, t_last, window)
        self.acc_y = _AxisAccumulator(sims.start_y, loop.yaw_ref, sims.vmax_y, t_last, window)
        self.finite = np.ones(nsim, dtype=bool)
        self.left = np.zeros(nsim, dtype=bool)  # has been clear of both stops
        self.hit = np.zeros(nsim, dtype=bool)
        self.lo = sims.pitch_min + STOP_MARGIN_RAD
        self.hi = sims.pitch_max - STOP_MARGIN_RAD

    def feed(self, k0: int, block: np.ndarray) -> None:
        """Periods ``k0 ..`` of ``block``: :data:`CHANNELS` x periods x simulations."""
        b_mp, b_my, b_vp, b_vy, b_th = block[0], block[1], block[2], block[3], block[4]
        tb = self.times[k0 : k0 + block.shape[1]]
        self.acc_p.feed(k0, tb, b_mp, b_vp)
        self.acc_y.feed(k0, tb, b_my, b_vy)
        for channel in (b_mp, b_my, b_vp, b_vy):
            self.finite &= np.isfinite(channel).all(axis=0)
        # A stop is hit at step k when the pitch is not clear of the stops after it was
        # clear at some step before k (the run starting on the lower stop does not count).
        clear = (b_th > self.lo) & (b_th < self.hi)
        was_clear = np.logical_or.accumulate(clear, axis=0)
        was_clear[1:] = was_clear[:-1].copy()
        was_clear[0] = False
        was_clear |= self.left
        self.hit |= (was_clear & ~clear).any(axis=0)
        self.left |= clear.any(axis=0)

    def result(self, warnings: np.ndarray, trajectories: dict[str, np.ndarray] | None) -> BatchRun:
        return BatchRun(
            pitch=self.acc_p.result(self.dt),
            yaw=self.acc_y.result(self.dt),
            finite=self.finite,
            hit_stop=self.hit,
            warnings=warnings,
            trajectories=trajectories,
        )


class _Recorder:
    """Every sample of a run (``record=True``), simulation-major."""

    def __init__(self, nsim: int, n: int) -> None:
        self.rec = {k: np.empty((nsim, n)) for k in CHANNELS}

    def store(self, k0: int, block: np.ndarray) -> None:
        for key, channel in zip(CHANNELS, block, strict=True):
            self.rec[key][:, k0 : k0 + block.shape[1]] = channel.T

    def trajectories(self, dt: float) -> dict[str, np.ndarray]:
        n = next(iter(self.rec.values())).shape[1]
        return {"t": np.arange(n) * dt, **self.rec}


def _concat(runs: list[BatchRun]) -> BatchRun:
    """The lanes' results as one, in simulation order."""
    trajectories = None
    if runs[0].trajectories is not None:
        names = runs[0].trajectories.keys() - {"t"}
        trajectories = {"t": runs[0].trajectories["t"]}
        for key in names:
            trajectories[key] = np.concatenate([r.trajectories[key] for r in runs])  # type: ignore[index]
    return BatchRun(
        pitch={k: np.concatenate([r.pitch[k] for r in runs]) for k in AXIS_METRICS},
        yaw={k: np.concatenate([r.yaw[k] for r in runs]) for k in AXIS_METRICS},
        finite=np.concatenate([r.finite for r in runs]),
        hit_stop=np.concatenate([r.hit_stop for r in runs]),
        warnings=np.concatenate([r.warnings for r in runs]),
        trajectories=trajectories,
    )
