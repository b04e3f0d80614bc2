"""Closed-loop experiments in the twin: the paper's experiment, steps and disturbances.

An experiment is a :class:`Scenario` (initial pose, set-points, duration, disturbance) run with
a controller from :mod:`controllers` whose rig numbers come from the rig's compiled model.
:func:`run_experiment` writes the log and sidecar, the paper-style figures and
``metrics.json``.

The loop, per control period ``k`` (1 ms): read the encoders at ``t_k``, compute the voltages,
apply them for one period. Row ``k`` of the log holds the angles read at ``t_k`` and the
voltages applied from ``t_k`` on.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from controllers import (
    PAPER_TABLE_GAINS,
    AxisSpec,
    HeliController,
    HeliControllerConfig,
    HeliGains,
    helicopter_gains,
)
from twin.closed_loop import ROW_WIDTH, CompiledLoop
from twin.disturbance import PiecewiseConstant
from twin.logs import SIM_COLUMNS, LogWriter, PackedRows, read_log
from twin.metrics import axis_metrics
from twin.rig import Rig, RigParams, load_rig
from twin.sim import Twin

__all__ = [
    "CONTROL_COLUMNS",
    "RUN_EXTRA_COLUMNS",
    "RunResult",
    "Scenario",
    "controller_metadata",
    "design_gains",
    "disturbance_scenario",
    "make_controller",
    "paper_scenario",
    "run_experiment",
    "run_metrics",
    "simulate",
    "step_scenario",
    "write_figures",
]

CONTROL_COLUMNS = (
    "torque_pitch",  # N m, controller's pitch torque before saturation
    "torque_yaw",  # N m
    "rate_pitch",  # rad/s, filtered derivative of the measured pitch
    "rate_yaw",  # rad/s
    "tau_dist_pitch",  # N m, external disturbance torque
    "tau_dist_yaw",  # N m
)
RUN_EXTRA_COLUMNS = (*SIM_COLUMNS, *CONTROL_COLUMNS)
"""The columns :func:`simulate` logs after :data:`twin.logs.BASE_COLUMNS`."""


@dataclass(frozen=True)
class Scenario:
    """What an experiment does (angles in rad, times in s)."""

    name: str
    pitch_ref: float
    yaw_ref: float
    duration: float
    pitch0: float | None = None  # None: the rest pose on the lower stop
    yaw0: float = 0.0
    disturbance: PiecewiseConstant | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for the sidecar."""
        out = asdict(self)
        out["disturbance"] = self.disturbance.as_dict() if self.disturbance else None
        return out


def paper_scenario(duration: float = 30.0) -> Scenario:
    """Section "Results": from the rest pose (-40.5 deg, 0) to pitch 0, yaw 10 deg, 30 s."""
    return Scenario("paper", pitch_ref=0.0, yaw_ref=math.radians(10.0), duration=duration)


def step_scenario(
    pitch_ref: float, yaw_ref: float, duration: float, pitch0: float | None, yaw0: float
) -> Scenario:
    """A set-point step from any pose (rad)."""
    return Scenario("step", pitch_ref, yaw_ref, duration, pitch0, yaw0)


def disturbance_scenario(duration: float = 40.0) -> Scenario:
    """Hold level at yaw 0 from the paper's start and hit both axes with torque steps.

    Steps (N m) of a size the rig's propellers feel (a few volts' worth): at 12 s +0.3 pitch,
    -0.1 yaw; at 20 s -0.2 pitch, +0.15 yaw; at 28 s they stay on. The integrator must drive
    both errors back to zero with the disturbance still acting.
    """
    steps = ((12.0, 0.3, -0.1), (20.0, -0.2, 0.15))
    return Scenario(
        "disturbance",
        pitch_ref=0.0,
        yaw_ref=0.0,
        duration=duration,
        disturbance=PiecewiseConstant.from_steps(steps),
    )


def design_gains(params: RigParams, pitch: AxisSpec, yaw: AxisSpec | None = None) -> HeliGains:
    """k1..k6 for a rig from specifications, using its inertias and damping."""
    return helicopter_gains(
        params.pitch_inertia, params.B_p, params.yaw_inertia, params.B_y, pitch, yaw
    )


def make_controller(params: RigParams, gains: HeliGains, **options: Any) -> HeliController:
    """The paper's controller configured with a rig's numbers (from its compiled model).

    ``options`` are :class:`controllers.HeliControllerConfig` fields (setpoint_weight,
    reset_time, gravity_bias, prefilter time constants, compensate_tilt, ...).
    """
    config = HeliControllerConfig(
        gains=gains,
        dt=params.control_period,
        torque_matrix=params.torque_matrix.tolist(),
        v_pitch_max=params.v_pitch_max,
        v_yaw_max=params.v_yaw_max,
        gravity_torque=params.gravity_torque,
        **options,
    )
    return HeliController(config)


@dataclass
class RunResult:
    """Where a run wrote its files, and its metrics."""

    log: Path
    metrics: dict[str, Any]
    figures: list[Path] = field(default_factory=list)


def simulate(
    twin: Twin,
    controller: HeliController,
    scenario: Scenario,
    log: PackedRows | None,
    progress: Callable[[float], None] | None = None,
    *,
    compiled: bool = True,
) -> None:
    """Run ``scenario`` in ``twin`` with ``controller``, appending every period to ``log``.

    ``log`` is a :class:`twin.logs.LogWriter` or a :class:`twin.logs.RowBuffer` with
    :data:`RUN_EXTRA_COLUMNS` as its extra columns; with ``log=None`` nothing is recorded
    (for sweeps that only need the final state). ``progress`` is called with ``k / n``
    before period ``k``, at least every hundredth of the run. An interrupted run (Ctrl-C, an
    exception from ``progress``, a NaN voltage) has given ``log`` every period it made.

    Parameters
    ----------
    compiled : bool, default True
        Run the periods in :mod:`twin.closed_loop` (compiled, blocks of periods per call);
        False runs the same loop in Python from the twin's public methods, one call of
        ``sense``, ``update`` and ``step`` per period. Both give the same log, bit for bit
        (``tests/twin/test_closed_loop.py``).

    Raises
    ------
    FloatingPointError
        If the controller's voltages are NaN (nothing NaN reaches the motors).
    """
    twin.disturbance = scenario.disturbance
    twin.reset(pitch=scenario.pitch0, yaw=scenario.yaw0)
    pitch, yaw = twin.measured()
    controller.reset(pitch, yaw)
    n = round(scenario.duration / twin.dt)
    if compiled:
        _simulate_compiled(twin, controller, scenario, n, log, progress)
    else:
        _simulate_stepwise(twin, controller, scenario, n, log, progress)


_UNLOGGED_BLOCK = 10_000  # periods per compiled call without a log: Ctrl-C within ~0.1 s


def _simulate_compiled(
    twin: Twin,
    controller: HeliController,
    scenario: Scenario,
    n: int,
    log: PackedRows | None,
    progress: Callable[[float], None] | None,
) -> None:
    """:func:`simulate` in blocks of periods through :class:`twin.closed_loop.CompiledLoop`."""
    loop = CompiledLoop(
        twin, controller, scenario.pitch_ref, scenario.yaw_ref, scenario.disturbance
    )
    block = log.block_rows if log is not None else _UNLOGGED_BLOCK
    if progress is not None:
        block = min(block, max(1, n // 100))
    rows = np.empty((block if log is not None else 0, ROW_WIDTH))
    done = loop.status  # done[0]: rows of the last block not yet given to the log
    try:
        for k0 in range(0, n, block):
            if progress is not None:
                progress(k0 / n)
            loop.run(k0, min(block, n - k0), rows)
            if log is not None:
                log.append_packed(rows[: done[0]].data)
                done[0] = 0
    finally:  # an interrupted run keeps every row it made
        if log is not None and done[0]:
            log.append_packed(rows[: done[0]].data)


def _simulate_stepwise(
    twin: Twin,
    controller: HeliController,
    scenario: Scenario,
    n: int,
    log: PackedRows | None,
    progress: Callable[[float], None] | None,
) -> None:
    """:func:`simulate` one Python call of ``sense``, ``update`` and ``step`` per period."""
    r_p, r_y = scenario.pitch_ref, scenario.yaw_ref
    dist = scenario.disturbance
    dt = twin.dt
    every = max(1, n // 100)
    sense, update, step = twin.sense, controller.update, twin.step
    if log is not None:
        pack, row_bytes = log.row_struct.pack_into, log.row_struct.size
        buffer = bytearray(row_bytes * log.block_rows)
    else:
        pack, row_bytes, buffer = None, 0, bytearray()
    full = len(buffer)
    offset = 0
    d_p = d_y = 0.0  # disturbance torques (N m), logged
    try:
        for k in range(n):
            if progress is not None and k % every == 0:
                progress(k / n)
            th, ps, thd, psd, pitch, yaw = sense()
            vp, vy = update(pitch, yaw, r_p, r_y)
            if vp != vp or vy != vy:
                raise FloatingPointError(f"controller produced NaN at t = {k * dt:.3f} s")
            vp, vy = step(vp, vy)
            if pack is None:
                continue
            t = k * dt
            if dist is not None:
                d_p, d_y = dist(t)
            pack(
                buffer, offset,
                t, pitch, yaw, r_p, r_y, vp, vy, th, ps, thd, psd,
                controller.pitch_torque, controller.yaw_torque,
                controller.pitch_rate, controller.yaw_rate, d_p, d_y,
            )  # fmt: skip
            offset += row_bytes
            if offset == full:
                assert log is not None
                log.append_packed(buffer)
                offset = 0
    finally:  # an interrupted run keeps every row it made
        if log is not None and offset:
            log.append_packed(memoryview(buffer)[:offset])


def run_metrics(path: Path, params: RigParams, scenario: Scenario) -> dict[str, Any]:
    """Per-axis step metrics of a run's log (see :mod:`twin.metrics`), JSON-ready."""
    log = read_log(path)
    t = log.t
    out: dict[str, Any] = {"scenario": scenario.name, "duration_s": float(t[-1] - t[0])}
    pitch0 = params.pitch_min if scenario.pitch0 is None else scenario.pitch0
    for axis, ref, y0, vmax in (
        ("pitch", scenario.pitch_ref, pitch0, params.v_pitch_max),
        ("yaw", scenario.yaw_ref, scenario.yaw0, params.v_yaw_max),
    ):
        # The step is from the initial pose (not its first, quantised, reading): an axis held
        # where it starts has no step metrics (NaN), only errors and voltages.
        m = axis_metrics(t, log[axis], ref, log[f"v_{axis}"], vmax, y0=y0, steady_window=5.0)
        d = m.as_dict()
        d["steady_state_error_deg"] = math.degrees(m.steady_state_error)
        d["max_abs_error_last_deg"] = math.degrees(m.max_abs_error_last)
        out[axis] = {k: (v if math.isfinite(v) else None) for k, v in d.items()}
    finite = all(
        math.isfinite(x) for name in ("pitch", "yaw", "v_pitch", "v_yaw") for x in log[name]
    )
    out["finite"] = finite
    return out


def run_experiment(
    scenario: Scenario,
    out_dir: str | Path,
    rig: Rig | None = None,
    gains: HeliGains | None = None,
    controller_options: dict[str, Any] | None = None,
    *,
    encoder_noise: float = 0.0,
    seed: int = 0,
    figures: bool = True,
    progress: Callable[[float], None] | None = None,
    controller_rig: Rig | None = None,
) -> RunResult:
    """Run a scenario in the twin; write ``log.csv`` (+ ``log.json``), figures, ``metrics.json``.

    Parameters
    ----------
    scenario
        What to run.
    out_dir
        Folder for the outputs (created).
    rig
        The rig; the Quanser reference if None.
    gains
        Controller gains; the paper's table if None.
    controller_options
        Extra :class:`controllers.HeliControllerConfig` fields.
    encoder_noise, seed
        Encoder noise (rad, standard deviation) and its seed.
    figures
        Write the PNG figures.
    progress
        Called with the fraction done.
    controller_rig
        The rig whose numbers configure the controller (decoupling matrix, gravity bias,
        limits), when it is not the simulated one: a controller designed for the nominal
        rig running on a different real one, as in ``helitwin montecarlo``.
    """
    rig = rig if rig is not None else load_rig()
    gains = gains if gains is not None else PAPER_TABLE_GAINS
    options = dict(controller_options or {})
    configured = controller_rig if controller_rig is not None else rig
    controller = make_controller(configured.params, gains, **options)
    twin = Twin(rig, encoder_noise=encoder_noise, seed=seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "log.csv"
    meta = {
        "source": "sim",
        "experiment": scenario.describe(),
        "rig": rig.metadata(),
        "controller": {
            **controller_metadata(controller, options),
            "configured_from": configured.source,
        },
        "sample_rate": rig.params.control_rate,
        "encoder_noise_rad": encoder_noise,
        "seed": seed,
    }
    with LogWriter(log_path, RUN_EXTRA_COLUMNS, meta, background="auto") as log:
        simulate(twin, controller, scenario, log, progress)
        warnings = twin.warnings()
        log.update(mujoco_warnings=warnings)
    metrics = run_metrics(log_path, rig.params, scenario)
    metrics["mujoco_warnings"] = warnings
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    result = RunResult(log=log_path, metrics=metrics)
    if figures:
        result.figures = write_figures(log_path, out, rig.params)
    return result


def controller_metadata(controller: HeliController, options: dict[str, Any]) -> dict[str, Any]:
    """The sidecar's ``controller`` entry: the law, gains, options and settings.

    The sidecar writer (:func:`twin.logs.jsonable`) turns an infinite reset time into null.
    """
    config = controller.config
    return {
        "law": "Jacob & Khaneja general controller (PID for n = 2), shared/paper.tex",
        "gains": config.gains.as_list(),
        "options": dict(options),
        "config": {k: v for k, v in asdict(config).items() if k != "gains"},
    }


def write_figures(log_path: Path, out: Path, params: RigParams) -> list[Path]:
    """The paper-style figures of a run: pitch, yaw (reference vs actual) and voltages."""
    from twin.plots import plot_axis, plot_voltages

    log = read_log(log_path)
    return [
        plot_axis(log, "pitch", out / "pitch.png", "pitch: reference vs actual"),
        plot_axis(log, "yaw", out / "yaw.png", "yaw: reference vs actual"),
        plot_voltages(log, out / "voltages.png", (params.v_pitch_max, params.v_yaw_max)),
    ]


def with_duration(scenario: Scenario, duration: float | None) -> Scenario:
    """The scenario with another duration (s), or unchanged for None."""
    return scenario if duration is None else replace(scenario, duration=duration)
