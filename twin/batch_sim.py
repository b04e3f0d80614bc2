"""Many closed-loop runs at once: ``mujoco.batch`` for the physics, numpy for the controller.

:func:`simulate_batch` is :func:`twin.experiments.simulate` for ``nsim`` simulations: each has
its own compiled model (a rig from :func:`twin.rig.load_rig`, so that the MJCF stays the one
home of every parameter; ``Batch.set_models`` runs simulation ``i`` on ``models[i]``), its own
initial pose and its own piecewise-constant disturbance; the controller is a
:class:`controllers.batch.BatchHeliController`. The loop per control period is the scalar
twin's (:class:`twin.sim.Twin`): read the encoders at ``t_k`` (quantised exactly as
:mod:`twin.calibration`), compute the voltages, clip them to the rig's limits, apply them and
the disturbance torques for ``substeps`` physics steps.

``mujoco.batch`` is bit-identical to one ``MjData`` per simulation at any thread count, and the
numpy controller is bit-identical to the scalar one (see :mod:`controllers.batch`), so a
simulation of a batch gives the doubles of ``Twin`` + ``HeliController``, whatever the number
of threads and whichever other simulations share its batch.

Threads: ``nthread`` lanes, each a contiguous share of the simulations with a one-thread
``Batch`` and a controller of its own, in Python threads. ``Batch.step`` releases the GIL, so a
lane's numpy runs while the others step; one ``Batch`` with MuJoCo's threads would leave the
controller between two steps serial (a tenth of a step at 1024 simulations), and 2 threads
would give 1.4-1.5x instead of the machine's ~1.8x (``helitwin bench --only batch``).

Metrics are accumulated as the run goes, in blocks of :data:`BLOCK_STEPS` control periods, with
the definitions of :func:`twin.metrics.axis_metrics` (a test checks them against it), so a
batch needs memory for its state only, not for ``nsim x steps`` samples.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from controllers.batch import BatchHeliController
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
        Threads, each running the closed loops of a contiguous share of the simulations on a
        ``Batch`` and a controller of its own (results do not depend on it). With more than
        one, ``controller`` gives the configurations and keeps its own state.
    record : bool, default False
        Keep every sample in :attr:`BatchRun.trajectories` (memory ``6 nsim n`` doubles).
    steady_window : float, default 5.0
        Seconds at the end for the steady-state metrics, s.
    progress : callable, optional
        Called with the fraction done.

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


def _run_lane(
    sims: _Sims,
    controller: BatchHeliController,
    loop: _Loop,
    progress: Callable[[float], None] | None,
    stop: threading.Event,
) -> BatchRun:
    """The closed loops of ``sims`` on one ``Batch`` (one thread): see :func:`simulate_batch`."""
    models = sims.models
    nsim = len(models)
    n, dt, pitch_ref, yaw_ref = loop.n, loop.dt, loop.pitch_ref, loop.yaw_ref
    pitch_min, pitch_max = sims.pitch_min, sims.pitch_max
    vmax_p, vmax_y = sims.vmax_p, sims.vmax_y
    cpr_p, cpr_y, sign_p, sign_y = sims.cpr_p, sims.cpr_y, sims.sign_p, sims.sign_y
    start_p, start_y = sims.start_p, sims.start_y
    zero_y = np.zeros(nsim)
    res_p, res_y = 2.0 * math.pi / cpr_p, 2.0 * math.pi / cpr_y  # rad per count
    disturbance = None
    if sims.values is not None and loop.times is not None:
        disturbance = BatchDisturbance(loop.times, sims.values)

    m0 = models[0]
    qa_p, qa_y = _address(m0, "pitch", "jnt_qposadr"), _address(m0, "yaw", "jnt_qposadr")
    va_p, va_y = _address(m0, "pitch", "jnt_dofadr"), _address(m0, "yaw", "jnt_dofadr")
    act_p, act_y = m0.actuator("pitch_motor").id, m0.actuator("yaw_motor").id
    b = mjbatch.Batch(m0, nsim, 1)
    b.set_models(models)
    b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
    qpos, ctrl = b.bind("qpos"), b.bind("ctrl")
    qfrc, sim_time = b.bind("qfrc_applied"), b.bind("time")
    if qa_p is not None:
        qpos[:, qa_p] = start_p
    if qa_y is not None:
        qpos[:, qa_y] = start_y
    b.forward()  # as Twin.reset: mj_forward at the initial pose

    def true_angles() -> tuple[np.ndarray, np.ndarray]:
        th = qpos[:, qa_p].copy() if qa_p is not None else np.zeros(nsim)
        ps = qpos[:, qa_y].copy() if qa_y is not None else np.zeros(nsim)
        return th, ps

    def measured(th: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            _encoder(th, cpr_p, sign_p, pitch_min, res_p),
            _encoder(ps, cpr_y, sign_y, zero_y, res_y),
        )

    th, ps = true_angles()
    controller.reset(*measured(th, ps))
    t_last = (n - 1) * dt
    acc_p = _AxisAccumulator(start_p, pitch_ref, vmax_p, t_last, loop.steady_window)
    acc_y = _AxisAccumulator(start_y, yaw_ref, vmax_y, t_last, loop.steady_window)
    finite = np.ones(nsim, dtype=bool)
    left = np.zeros(nsim, dtype=bool)  # has been clear of both stops
    hit = np.zeros(nsim, dtype=bool)
    names = ("pitch", "yaw", "v_pitch", "v_yaw", "pitch_true", "yaw_true")
    rec = {k: np.empty((nsim, n)) for k in names} if loop.record else None
    block = min(BLOCK_STEPS, n)
    # Step-major blocks (one contiguous row per period): the loop writes a row, and the
    # accumulators reduce along the steps over a block that stays in the cache.
    buf = {k: np.empty((block, nsim)) for k in ("pitch", "yaw", "v_pitch", "v_yaw", "th")}
    b_mp, b_my, b_vp, b_vy, b_th = (buf[k] for k in ("pitch", "yaw", "v_pitch", "v_yaw", "th"))
    lo, hi = pitch_min + STOP_MARGIN_RAD, pitch_max - STOP_MARGIN_RAD
    times = np.arange(n) * dt  # t_k = k dt, as twin.experiments.simulate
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
            finite &= ~nan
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
        if rec is not None:
            for key, value in zip(names, (mp, my, row_vp, row_vy, th, ps), strict=True):
                rec[key][:, k] = value
        if i == block - 1 or k == n - 1:
            m = i + 1
            tb = times[k0 : k + 1]
            acc_p.feed(k0, tb, b_mp[:m], b_vp[:m])
            acc_y.feed(k0, tb, b_my[:m], b_vy[:m])
            for key in ("pitch", "yaw", "v_pitch", "v_yaw"):
                finite &= np.isfinite(buf[key][:m]).all(axis=0)
            # A stop is hit at step k when the pitch is not clear of the stops after it was
            # clear at some step before k (the run starting on the lower stop does not count).
            clear = (b_th[:m] > lo) & (b_th[:m] < hi)
            was_clear = np.logical_or.accumulate(clear, axis=0)
            was_clear[1:] = was_clear[:-1].copy()
            was_clear[0] = False
            was_clear |= left
            hit |= (was_clear & ~clear).any(axis=0)
            left |= clear.any(axis=0)
            k0 = k + 1
            if stop.is_set():
                raise _Stopped
        if progress is not None and k % every == 0:
            progress(k / n)
    warnings = b.warning[:, :, 1].sum(axis=1).astype(int)  # (lastinfo, number)
    trajectories = None
    if rec is not None:
        trajectories = {"t": times, **rec}
    return BatchRun(
        pitch=acc_p.result(dt),
        yaw=acc_y.result(dt),
        finite=finite,
        hit_stop=hit,
        warnings=warnings,
        trajectories=trajectories,
    )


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
