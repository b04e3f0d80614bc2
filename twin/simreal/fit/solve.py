"""The fit itself: :func:`fit_rig` from logs to fitted parameters and a fitted rig.

The method (chunks, variable projection, the input delay on the physics-step grid) is
described in :mod:`twin.simreal.fit`; this module puts its parts in order: the logs on the
control-period grid and in chunks, the starting parameters within their bounds, a first
round with the chunks' states held, projected rounds until they converge, the delay on whole
physics steps, and the confidence intervals.
"""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mujoco import sysid

from twin.errors import UserError
from twin.logs import Log, read_log
from twin.rig import PARAMETERS, Rig, RigParams, load_rig
from twin.simreal.fit.chunk_states import refine_states
from twin.simreal.fit.chunks import CHUNK_S, uniform_series
from twin.simreal.fit.params import FITTABLE, check_param_names
from twin.simreal.fit.problem import Problem
from twin.simreal.fit.residual import model_sequences, quiet_sysid, residual_fn
from twin.simreal.fit.stages import ROUND_ITERS, Stage, converged, delay_on_grid, optimize

__all__ = ["FitResult", "fit_rig"]


@dataclass
class FitResult:
    """What a fit found, and what it needs to write its outputs."""

    names: list[str]
    initial: dict[str, float]
    fitted: dict[str, float]
    interval95: dict[str, float]
    written: dict[str, float]
    rig: Rig
    start_rig: Rig
    fit_percent_before: dict[str, float]
    fit_percent_after: dict[str, float]
    chunks: int
    chunk_s: float
    seconds: float
    evaluations: int
    logs: list[Path]
    #: The values before the input delay was fitted on whole physics steps (s, SI units).
    continuous: dict[str, float] = field(default_factory=dict)
    _sysid: dict[str, Any] = field(default_factory=dict, repr=False)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``fit.json``)."""

        def clean(d: Mapping[str, float]) -> dict[str, float | None]:
            return {k: (float(v) if math.isfinite(v) else None) for k, v in d.items()}

        return {
            "logs": [str(p) for p in self.logs],
            "parameters": {
                n: {
                    "unit": PARAMETERS[n].unit,
                    "initial": self.initial[n],
                    "fitted": self.fitted[n],
                    "written": self.written[n],
                    "ci95_half_width": clean(self.interval95)[n],
                }
                for n in self.names
            },
            "fit_percent_chunked": {
                "before": clean(self.fit_percent_before),
                "after": clean(self.fit_percent_after),
            },
            "continuous": dict(self.continuous),
            "chunks": self.chunks,
            "chunk_s": self.chunk_s,
            "seconds": self.seconds,
            "residual_evaluations": self.evaluations,
        }


def _written(name: str, value: float, p: RigParams) -> float:
    """The value that goes into the config: the fitted value, the delay on its physics step.

    The fitted delay is already a whole number of physics steps
    (:func:`twin.simreal.fit.stages.delay_on_grid`); rounding only removes the float error
    of ``steps * timestep``.
    """
    if name == "input_delay":
        return round(value / p.timestep) * p.timestep
    return value


def _start_params(prob: Problem, rig: Rig) -> sysid.ParameterDict:
    """The fitted parameters at the rig's values, within their bounds (:data:`FITTABLE`)."""
    start_values = {n: float(prob.fixed[n]) for n in prob.names}
    params = sysid.ParameterDict()
    for n in prob.names:
        lo, hi = FITTABLE[n](start_values[n], rig.params)
        v = min(max(start_values[n], lo), hi)
        params.add(sysid.Parameter(n, nominal=v, min_value=lo, max_value=hi))
    params.move_off_bounds()
    return params


def _rounds(
    prob: Problem,
    params: sysid.ParameterDict,
    fn: Callable[..., Any],
    max_iters: int,
    rounds: int,
    trace: io.StringIO,
) -> tuple[Stage, Stage]:
    """The continuous fit in rounds, then the delay on the grid: (continuous, final) stages."""
    # The first round holds the local state estimates fixed: far from the optimum the
    # projection lets the states follow a parameter into a wrong basin (a 47 ms delay
    # from the reference's start on a log with damping -30 %). It only brings the
    # parameters near; the projected rounds after it converge.
    stage = optimize(prob, params, fn, max_iters, trace)
    for _ in range(rounds - 1):
        previous = stage.params
        iters = min(max_iters, ROUND_ITERS)
        stage = optimize(prob, stage.params, fn, iters, trace)
        if converged(prob, previous, stage.params):
            break
    continuous = stage
    if "input_delay" in prob.names:
        stage = delay_on_grid(prob, stage, fn, max_iters, trace)
    return continuous, stage


@dataclass
class _Run:
    """What the optimisation gave: sequences, residual, predictions, stages, intervals."""

    seqs: list[sysid.ModelSequences]
    fn: Callable[..., Any]
    preds_before: list[Any]
    preds_after: list[Any]
    continuous: Stage
    opt_params: sysid.ParameterDict
    report_params: sysid.ParameterDict
    intervals: Any


def _solve(
    prob: Problem,
    params: sysid.ParameterDict,
    initial: Mapping[str, float],
    max_iters: int,
    rounds: int,
) -> _Run:
    """Local chunk states, the rounds and the delay on the grid, then the intervals."""
    trace = io.StringIO()  # the optimiser's iteration log (kept for the report)
    with quiet_sysid():
        seqs = model_sequences(prob, prob.rig({}).model)
        fn = residual_fn(prob, seqs)
        refine_states(prob, initial)  # local estimates, for the starting parameters
        _, preds0, _ = fn(params.as_vector(), params, return_pred_all=True)
        continuous, stage = _rounds(prob, params, fn, max_iters, rounds, trace)
        opt_params = stage.params
        res_star, preds1, _ = fn(opt_params.as_vector(), opt_params, return_pred_all=True)
        # Intervals from the continuous fit's Jacobian: they include the delay's uncertainty
        # (the grid stage freezes it), and sysid's report wants all parameters alike.
        assert continuous.result is not None
        _, intervals = sysid.calculate_intervals(res_star, continuous.result.jac)
        report_params = opt_params.copy()
        for _, p in report_params.items():
            p.frozen = False
    return _Run(seqs, fn, preds0, preds1, continuous, opt_params, report_params, intervals)


def _fitted_rig(prob: Problem, written: Mapping[str, float]) -> Rig:
    """The starting rig with the written values (SI units), named as fitted."""
    values = prob.rig_values(written)
    values["name"] = f"{prob.start.params.name} (fitted)"
    return load_rig(None, **values)


def _report_inputs(
    prob: Problem, run: _Run, initial: sysid.ParameterDict, read: list[Log]
) -> dict[str, Any]:
    """What :func:`mujoco.sysid.default_report` and the before/after comparison need."""
    return {
        "seqs": run.seqs,
        "initial_params": initial,
        "opt_params": run.report_params,
        "opt_result": run.continuous.result,
        "residual_fn": run.fn,
        "build_model": prob.build_model,
        "read": read,
    }


def fit_rig(
    logs: Sequence[Log | str | Path],
    names: Sequence[str],
    rig: Rig | None = None,
    *,
    chunk_s: float = CHUNK_S,
    max_iters: int = 50,
    rounds: int = 10,
) -> FitResult:
    """Fit rig parameters to logs.

    Parameters
    ----------
    logs
        One or more logs (or CSV paths) with ``t, pitch, yaw, v_pitch, v_yaw``.
    names
        Parameters to fit (see :data:`FITTABLE`); the others keep ``rig``'s values.
    rig
        The starting rig (its values are the initial guess); the reference if None. A
        ``locked_axis = "yaw"`` rig fits pitch only.
    chunk_s
        Chunk length (s); each chunk is replayed from its logged state.
    max_iters
        Iterations of the optimiser in the first round (and per delay candidate).
    rounds
        Most rounds. The first fits the parameters with the chunks' states held at their
        local estimates; each later one renews the states and their projection basis, then
        fits the parameters and states jointly for at most :data:`ROUND_ITERS` iterations,
        until a round changes no parameter by more than :data:`CONVERGED_REL`. A fitted
        input delay then gets one more fit on whole physics steps.

    Returns
    -------
    FitResult
        Initial and fitted values, 95 % confidence half-widths, the fitted rig, and the fit
        percent of the chunked prediction before and after.

    Notes
    -----
    Parameters and chunk states are fitted jointly by variable projection (see
    :mod:`twin.simreal.fit.chunk_states`); fitting them in turn instead lets the states, estimated
    with the previous parameters, hold every parameter back (the delay most: it moves 40 %
    of the way per round). The input delay is fitted continuously, then on whole physics
    steps (:func:`twin.simreal.fit.stages.delay_on_grid`), so that ``fitted`` is what the
    written config holds.
    """
    start_time = time.perf_counter()
    names = check_param_names(list(names))
    rig = rig if rig is not None else load_rig()
    read = [lg if isinstance(lg, Log) else read_log(lg) for lg in logs]
    if not read:
        raise UserError("fit: name at least one log")
    if rounds < 1:
        raise UserError(f"fit: rounds must be at least 1, got {rounds}")
    prob = Problem([uniform_series(lg, rig.params) for lg in read], rig, names, chunk_s)
    params = _start_params(prob, rig)
    initial = {n: float(params[n].value[0]) for n in names}
    run = _solve(prob, params, initial, max_iters, rounds)
    continuous = run.continuous
    fitted = prob.values_of(run.opt_params)
    written = {n: _written(n, v, rig.params) for n, v in fitted.items()}
    return FitResult(
        names=names,
        initial=initial,
        fitted=fitted,
        interval95={n: float(w) for n, w in zip(names, run.intervals, strict=True)},
        written=written,
        rig=_fitted_rig(prob, written),
        start_rig=rig,
        fit_percent_before=prob.chunk_fit_percent(run.preds_before),
        fit_percent_after=prob.chunk_fit_percent(run.preds_after),
        chunks=len(prob.chunks),
        chunk_s=prob.n * prob.dt,
        seconds=time.perf_counter() - start_time,
        evaluations=prob.evaluations,
        logs=[lg.path for lg in read],
        continuous={n: float(continuous.params[n].value[0]) for n in names},
        _sysid=_report_inputs(prob, run, params, read),
    )
