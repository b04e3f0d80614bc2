"""System identification: fit rig parameters to logs with ``mujoco.sysid``.

The logged voltages are replayed through the twin in chunks (default 3 s), each chunk
starting from the logged state, so that a drifting yaw or an error early in the log does not
spoil the whole fit. The angles and rates at a chunk's start are first estimated locally (a
quadratic fit of the measured angles, +-25 ms, refined by the model over the chunk's first
0.3 s) and then fitted together with the parameters (variable projection, below).
``mujoco.sysid`` does the rest: the parameters are a :class:`mujoco.sysid.ParameterDict`,
the residual is its :func:`model_residual` over all chunks at once (one batched,
multi-threaded ``mujoco.rollout`` per candidate, so the finite difference Jacobian of n
parameters costs n + 1 batched rollouts), the optimiser is :func:`mujoco.sysid.optimize`
(MuJoCo's bounded Levenberg-Marquardt), the confidence intervals come from
:func:`mujoco.sysid.calculate_intervals` and the HTML report from
:func:`mujoco.sysid.default_report`.

The residual is ``(measured - predicted) / s`` per angle, sample by sample, with ``s`` the
spread of that angle about its chunk means over all chunks (the denominator of MATLAB's fit
percent), so the cost weighs pitch and yaw by how well each is fitted.

What ``mujoco.sysid`` cannot express directly, and how it is handled:

- **Chunk states.** Each chunk's initial angles and rates are nuisance parameters: fixed
  while the parameters are fitted, they hold the parameters at the values they were
  estimated with (alternating states and parameters moved the delay only about 40 % of the
  way to its optimum per round, and left it 0.7 ms off after two rounds on exact data).
  Instead each chunk's residual is projected off its sensitivity to the chunk's state
  (variable projection, linearised in the state: Golub and Pereyra, 1973), so every
  candidate is judged with its own best states; between rounds the states take a
  Gauss-Newton step over the whole chunk and the basis is renewed. The first round still
  holds the states fixed: from a distant start the projection can follow the states into a
  wrong basin.
- **Input delay.** MuJoCo's actuator delay keeps a history buffer in the state, whose size
  depends on the delay, so a chunk's initial state would need the voltages from before the
  chunk and the state size would change with the parameter. Instead the fit model has no
  actuator delay and a custom rollout (sysid's ``custom_rollout`` hook) shifts the logged
  voltages by the candidate delay on the physics-step grid (:func:`shift_voltages`; the
  voltages before a chunk come from the log, 0 V before the log starts, as in the twin). A
  fractional shift blends neighbouring physics steps linearly, which is exactly the mean
  over a step of a zero-order-held signal delayed by that fraction, so the residual is
  continuous in the delay. MuJoCo holds a delayed control on whole physics steps, and a
  shift by a whole number of steps is exactly MuJoCo's delay (``tests/twin/test_fit.py``);
  so after the continuous fit the delay is fitted on the grid of physics steps (the nearer
  step, or both neighbours when the estimate is near their middle, the other parameters
  re-fitted for each) and the config holds the fitted value. The continuous estimate is
  kept in :attr:`FitResult.continuous`.
- **Motor lag.** The first-order filter state at a chunk's start is computed from the
  (shifted) voltages before the chunk with the candidate time constant, in the same custom
  rollout; with ``motor_lag`` fitted its lower bound is 0.1 ms so that the model keeps its
  filter state (MuJoCo removes it at 0).

Parameters that can be fitted: :data:`FITTABLE`. Their product with one another is not
always identifiable from one log (all torques and inertias scaled together give the same
motion); fit subsets, e.g. damping and thrust constants with the inertias known.
"""

from __future__ import annotations

import io
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from mujoco import sysid
from scipy.signal import lfilter

from twin.compare import fit_percent
from twin.errors import UserError
from twin.logs import Log, read_log
from twin.rig import PARAMETERS, Rig, RigParams, load_rig, rig_to_toml

__all__ = [
    "FITTABLE",
    "Chunk",
    "FitResult",
    "fit_rig",
    "make_chunks",
    "parse_param_names",
    "shift_voltages",
    "write_fit_outputs",
]

CHUNK_S = 3.0  # default chunk length, seconds
STATE_WINDOW_S = 0.025  # half-width of the local fit that first estimates a chunk's state, s
STATE_WINDOW_FIT_S = 0.3  # s of each chunk whose angles refine its initial state
MAX_DELAY_S = 0.05  # upper bound of a fitted input delay, s
MIN_LAG_S = 1e-4  # lower bound of a fitted motor lag, s (keeps the filter state)
LM_XTOL = 1e-6  # Levenberg-Marquardt stops at a step below this, relative to |x| (mujoco.minimize)
ROUND_ITERS = 3  # optimiser iterations per projected round (the basis is renewed after each)
CONVERGED_REL = 1e-3  # a round that changes no parameter by more than this ends the fit
NEAR_MIDDLE = (0.25, 0.75)  # fractions of a physics step where both neighbouring delays are tried

_SKIPPED_STAGES = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

# Fittable parameters: (lower, upper) bounds as functions of the starting value and the rig.
_Bounds = Callable[[float, RigParams], tuple[float, float]]


def _scaled(lo: float, hi: float) -> _Bounds:
    return lambda v, p: (v * lo, v * hi)


FITTABLE: dict[str, _Bounds] = {
    "J_eq_p": lambda v, p: (v / 3.0, min(3.0 * v, 0.95 * p.J_eq_y)),
    "J_eq_y": lambda v, p: (max(v / 3.0, 1.05 * p.J_eq_p), 3.0 * v),
    "m_heli": _scaled(0.5, 2.0),
    "l_cm": lambda v, p: (v - 0.5 * abs(v) - 0.01, v + 0.5 * abs(v) + 0.01),
    "h_cm": lambda v, p: (v - 0.05, v + 0.05),
    "B_p": lambda v, p: (0.0, 3.0 * v + 0.01),
    "B_y": lambda v, p: (0.0, 3.0 * v + 0.01),
    "K_pp": _scaled(1 / 3, 3.0),
    "K_yy": _scaled(1 / 3, 3.0),
    "K_py": lambda v, p: (0.0, 3.0 * v + 0.01),
    "K_yp": lambda v, p: (0.0, 3.0 * v + 0.01),
    "motor_lag": lambda v, p: (MIN_LAG_S, 0.2),
    "input_delay": lambda v, p: (0.0, MAX_DELAY_S),
}


def parse_param_names(text: str | Sequence[str]) -> list[str]:
    """Parameter names from ``"B_p,K_pp"`` (or a list), checked against :data:`FITTABLE`.

    Raises
    ------
    UserError
        An empty list, a duplicate, or a name that is not a fittable rig parameter.
    """
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    if not names:
        raise UserError("--params: name at least one parameter, e.g. --params B_p,K_pp")
    for n in names:
        if n not in FITTABLE:
            what = "is a rig parameter but cannot be fitted" if n in PARAMETERS else "is unknown"
            raise UserError(f"--params: {n!r} {what}; fittable: " + ", ".join(FITTABLE))
    if len(set(names)) != len(names):
        raise UserError(f"--params: a parameter is named twice in {','.join(names)}")
    return names


# -- data ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Chunk:
    """One window of a log, replayed from its logged state.

    ``k0`` indexes the log's uniform samples; ``qpos``/``qvel`` are the estimated state at
    ``k0`` (rad, rad/s) of the model's joints; ``measured`` holds samples ``k0+1 ..
    k0+n-1`` of those joints' angles (what the rollout predicts after each control period).
    """

    log_index: int
    k0: int
    n: int
    t0: float
    qpos: np.ndarray
    qvel: np.ndarray
    measured: np.ndarray


@dataclass
class _Series:
    """A log on a uniform grid at the control period: voltages (n, 2) and angles."""

    path: Path
    t: np.ndarray
    volts: np.ndarray
    angles: dict[str, np.ndarray]


def _uniform(log: Log, p: RigParams) -> _Series:
    dt = p.control_period
    t = log.t
    n = math.floor((float(t[-1]) - float(t[0])) / dt + 1e-9) + 1
    grid = float(t[0]) + dt * np.arange(n)
    idx = np.clip(np.searchsorted(t, grid + 1e-12, side="right") - 1, 0, len(t) - 1)
    volts = np.column_stack(
        [
            np.clip(log["v_pitch"][idx], -p.v_pitch_max, p.v_pitch_max),
            np.clip(log["v_yaw"][idx], -p.v_yaw_max, p.v_yaw_max),
        ]
    )
    # Encoders count edges: a reading is the floor of the angle in counts, on average half a
    # count low (twin/calibration.py). The fit compares with true angles, so add it back.
    half = {
        "pitch": p.pitch_sign * math.pi / p.pitch_cpr,
        "yaw": p.yaw_sign * math.pi / p.yaw_cpr,
    }
    angles = {a: np.interp(grid, t, log[a]) + half[a] for a in ("pitch", "yaw")}
    return _Series(log.path, grid, volts, angles)


def _local_state(y: np.ndarray, k: int, h: int, dt: float) -> tuple[float, float]:
    """Value and slope at sample k of a quadratic fitted to y[k-h .. k+h] (clipped)."""
    lo, hi = max(0, k - h), min(len(y), k + h + 1)
    x = (np.arange(lo, hi) - k) * dt
    c = np.polyfit(x, y[lo:hi], 2)
    return float(c[2]), float(c[1])


def make_chunks(
    series: Sequence[_Series], joints: Sequence[str], n: int, p: RigParams
) -> list[Chunk]:
    """Equal chunks of ``n`` samples from every log (the remainder of each log is dropped)."""
    h = max(2, round(STATE_WINDOW_S / p.control_period))
    chunks = []
    for i, s in enumerate(series):
        for k0 in range(0, len(s.t) - n + 1, n):
            qpos, qvel = [], []
            for j in joints:
                q, v = _local_state(s.angles[j], k0, h, p.control_period)
                if j == "pitch":
                    q = min(max(q, p.pitch_min), p.pitch_max)
                qpos.append(q)
                qvel.append(v)
            meas = np.column_stack([s.angles[j][k0 + 1 : k0 + n] for j in joints])
            chunks.append(Chunk(i, k0, n, float(s.t[k0]), np.array(qpos), np.array(qvel), meas))
    return chunks


def shift_voltages(
    volts: np.ndarray, k0: int, n: int, delay_steps: float, substeps: int = 1
) -> np.ndarray:
    """Voltages ``v(t - d)`` on the physics steps of control periods ``k0 .. k0+n-1``.

    Parameters
    ----------
    volts
        One row per control period (V), zero-order held over its ``substeps`` physics steps.
    k0, n
        First control period and number of control periods.
    delay_steps
        The delay ``d`` in physics steps (>= 0; negative is taken as 0).
    substeps
        Physics steps per control period.

    Returns
    -------
    numpy.ndarray
        ``(n * substeps, volts.shape[1])`` voltages (V), one row per physics step; 0 V before
        the log.

    Notes
    -----
    The integrator holds a control over a physics step, so what a step feels of a delayed
    signal is its mean over the step. For a zero-order-held signal delayed by ``w + f``
    steps (whole ``w``, fraction ``f``) that mean is ``(1 - f) v[j - w] + f v[j - w - 1]``
    with ``v`` sampled per physics step: linear interpolation on the physics-step grid is
    the exact fractional shift of a held signal (not an approximation of a smooth one), and
    it is continuous in the delay. A whole number of steps is exactly MuJoCo's actuator
    delay of that many steps (``tests/twin/test_fit.py``).
    """
    sub = int(substeps)
    s = max(0.0, float(delay_steps))
    whole = math.floor(s)
    frac = s - whole
    src = np.arange(k0 * sub, (k0 + n) * sub) - whole  # physics step whose sample arrives
    padded = np.vstack([np.zeros((1, volts.shape[1])), volts])

    def sample(h: np.ndarray) -> np.ndarray:
        return padded[np.where(h >= 0, h // sub + 1, 0)]

    a = sample(src)
    if frac == 0.0:
        return a
    return (1.0 - frac) * a + frac * sample(src - 1)


# -- the fit ---------------------------------------------------------------------------------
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


class _Problem:
    """The residual pipeline of one fit: chunks, the model builder and the custom rollout.

    The chunks' initial states are nuisance parameters fitted jointly with the rig's
    (variable projection): :meth:`linearize_states` takes a Gauss-Newton step of every
    chunk's state over the whole chunk and stores an orthonormal basis of the residual's
    sensitivity to that state, and :meth:`residual_fn` removes that component from each
    chunk's residual. The optimiser then sees the residual left after the states are
    re-fitted (to first order) for every candidate, so a parameter cannot be pulled towards
    the value the states were estimated with.
    """

    def __init__(self, series: list[_Series], start: Rig, names: list[str], chunk_s: float):
        self.series = series
        self.start = start
        self.names = names
        p = start.params
        self.dt = p.control_period
        self.ts = p.timestep
        self.substeps = p.substeps
        self.fixed = p.as_dict()
        self.fixed.pop("g")
        self.fit_lag = "motor_lag" in names
        if self.fit_lag and self.fixed["motor_lag"] < MIN_LAG_S:
            self.fixed["motor_lag"] = 0.02  # a starting value inside the bounds
        self.fixed_delay = float(self.fixed["input_delay"])
        model = self._rig({}).model
        self.joints = [j for j in ("pitch", "yaw") if _has_joint(model, j)]
        shortest = min(len(s.t) for s in series)
        self.n = min(max(2, round(chunk_s / self.dt)), shortest)
        if self.n < round(0.2 / self.dt):
            raise UserError(
                f"{series[0].path}: logs must hold at least 0.2 s to fit, the shortest has "
                f"{shortest} samples"
            )
        self.chunks = make_chunks(series, self.joints, self.n, p)
        self.scale = self._scales()
        self.qpos_cols = [1 + int(model.jnt_qposadr[model.joint(j).id]) for j in self.joints]
        self.bases: np.ndarray | None = None  # (chunks, residuals per chunk, 2 joints)
        self.evaluations = 0

    def _scales(self) -> np.ndarray:
        """Spread of each angle about its chunk means, over all chunks (rad)."""
        out = []
        for c in range(len(self.joints)):
            dev = np.concatenate(
                [ch.measured[:, c] - ch.measured[:, c].mean() for ch in self.chunks]
            )
            out.append(max(float(np.sqrt(np.mean(dev * dev))), 1e-6))
        return np.array(out)

    # -- models
    def _rig(self, values: Mapping[str, float]) -> Rig:
        v = dict(self.fixed)
        v.update(values)
        v["input_delay"] = 0.0  # applied by shifting the voltages (see the module docstring)
        rig = load_rig(None, **v)
        # The fit reads the state, not the sensors, and no geom collides (contype 0): skip
        # both stages of mj_step (15 % of a step of this model).
        rig.model.opt.disableflags |= _SKIPPED_STAGES
        return rig

    def values_of(self, params: sysid.ParameterDict) -> dict[str, float]:
        return {n: float(params[n].value[0]) for n in self.names}

    def build_model(self, params: sysid.ParameterDict, spec: mujoco.MjSpec) -> mujoco.MjModel:
        del spec  # the rig's MJCF is edited through load_rig, the one home of parameters
        values = {k: v for k, v in self.values_of(params).items() if k != "input_delay"}
        return self._rig(values).model

    def delay_lag(self, values: Mapping[str, float]) -> tuple[float, float]:
        delay = values.get("input_delay", self.fixed_delay)
        lag = values.get("motor_lag", float(self.fixed["motor_lag"]))
        return float(delay), float(lag)

    # -- the chunks as sysid sees them
    def initial_state(self, model: mujoco.MjModel, ch: Chunk, act: np.ndarray | None) -> np.ndarray:
        qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
        for c, j in enumerate(self.joints):  # qpos is in tree order: yaw before pitch
            jid = model.joint(j).id
            qpos[model.jnt_qposadr[jid]] = ch.qpos[c]
            qvel[model.jnt_dofadr[jid]] = ch.qvel[c]
        return sysid.create_initial_state(model, qpos, qvel, act if model.na else None)

    def controls(self, ch: Chunk, delay: float, lag: float) -> tuple[np.ndarray, np.ndarray]:
        """Shifted voltages of a chunk's physics steps, and the motor filter state at k0.

        Returns ``(n - 1) * substeps`` rows of voltages (V) for the chunk's ``n - 1`` control
        periods, and the two filter states (V).
        """
        volts = self.series[ch.log_index].volts
        steps = delay / self.ts
        u = shift_voltages(volts, ch.k0, ch.n - 1, steps, self.substeps)
        act = np.zeros(2)
        if lag > 0:
            back = min(ch.k0, math.ceil(10 * lag / self.dt) + 1)
            if back > 0:
                hist = shift_voltages(volts, ch.k0 - back, back, steps, self.substeps)
                # MuJoCo's exact filter per physics step: a[j+1] = a[j] + alpha (u[j] - a[j]),
                # from a = u at the window start.
                alpha = 1.0 - math.exp(-self.ts / lag)
                zi = (1.0 - alpha) * hist[0]
                for c in range(2):
                    y, _ = lfilter([alpha], [1.0, alpha - 1.0], hist[:, c], zi=[zi[c]])
                    act[c] = y[-1]
            else:
                act = u[0].copy()
        return u, act

    def model_sequences(self, model: mujoco.MjModel) -> list[sysid.ModelSequences]:
        delay, lag = self.delay_lag({})
        by_log: dict[int, list[Chunk]] = {}
        for ch in self.chunks:
            by_log.setdefault(ch.log_index, []).append(ch)
        spec = self._spec()
        out = []
        mapping = {
            f"{j}_angle": (sysid.SignalType.MjSensor, np.array([c]))
            for c, j in enumerate(self.joints)
        }
        for i, chunks in by_log.items():
            names, states, controls, sensors = [], [], [], []
            for ch in chunks:
                u, act = self.controls(ch, delay, lag)
                tt = np.arange(ch.n) * self.dt
                names.append(f"t={ch.t0:.1f}s")
                states.append(self.initial_state(model, ch, act))
                controls.append(sysid.TimeSeries(np.arange(len(u)) * self.ts, u))
                sensors.append(sysid.TimeSeries(tt[1:], ch.measured, mapping))
            out.append(
                sysid.ModelSequences(
                    self.series[i].path.stem, spec, names, states, controls, sensors,
                    allow_missing_sensors=True,
                )
            )  # fmt: skip
        return out

    def _spec(self) -> mujoco.MjSpec:
        # sysid keeps a spec per model group (it compiles it once to check the data's shapes).
        # The rig's spec is built the way load_rig builds it.
        from twin.rig import rig_spec

        values = dict(self.fixed)
        values["input_delay"] = 0.0
        return rig_spec(values)

    def custom_rollout(
        self,
        models: Sequence[mujoco.MjModel],
        datas: Sequence[mujoco.MjData],
        control_signal: Sequence[Any],
        initial_states: Sequence[np.ndarray],
        param_dicts: Sequence[sysid.ParameterDict],
        rollout_signal_mapping: Any,
        rollout_state_mapping: Any,
        ctrl_mapping: Any,
    ) -> Sequence[sysid.SystemTrajectory]:
        """Roll out every (candidate, chunk) pair with shifted voltages, in one batch."""
        del control_signal, initial_states
        nc = len(self.chunks)
        states, ctrls = [], []
        for j, pd in enumerate(param_dicts):
            delay, lag = self.delay_lag(self.values_of(pd))
            model = models[j * nc]
            for ch in self.chunks:
                u, act = self.controls(ch, delay, lag)
                states.append(self.initial_state(model, ch, act))
                ctrls.append(u)
        control = np.stack(ctrls)
        init = np.stack(states)
        self.evaluations += len(param_dicts)
        state, sensordata = mj_rollout.rollout(list(models), list(datas), init, control)
        times = np.tile(np.arange(control.shape[1]) * self.ts, (len(models), 1))
        return [
            sysid.SystemTrajectory(
                model=models[b],
                control=sysid.TimeSeries(times[b], control[b], ctrl_mapping),
                sensordata=sysid.TimeSeries(state[b][:, 0], sensordata[b], rollout_signal_mapping),
                initial_state=init[b],
                state=sysid.TimeSeries(state[b][:, 0], state[b], rollout_state_mapping),
            )
            for b in range(len(models))
        ]

    def modify_residual(
        self,
        params: sysid.ParameterDict,
        pred: Any,
        measured: Any,
        model: mujoco.MjModel,
        return_pred_all: bool,
        state: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Any, Any]:
        """(measured - predicted) / spread, per angle, at the control periods."""
        del params, model, return_pred_all
        # The state after each physics step (column 0 is time, then qpos): MuJoCo's
        # sensordata after mj_step is computed before the integration, one step behind.
        assert state is not None
        data = state[self.substeps - 1 :: self.substeps][:, self.qpos_cols]
        pred_ts = sysid.TimeSeries(measured.times, data, measured.signal_mapping)
        res = (measured.data - data) / self.scale
        return res, pred_ts, measured

    def project(self, res: np.ndarray) -> np.ndarray:
        """Remove from each chunk's residual what a change of its initial state explains.

        ``res`` is one residual vector (chunks stacked, each ``(n - 1) * joints`` values in
        sample-major order) or one column per candidate; returned in the same shape.
        """
        if self.bases is None:
            return res
        nc = len(self.chunks)
        r = res.reshape(nc, self.bases.shape[1], -1)
        r = r - np.einsum("cik,ckf->cif", self.bases, np.einsum("cik,cif->ckf", self.bases, r))
        return r.reshape(res.shape)

    def residual_fn(self, model_sequences: list[sysid.ModelSequences]) -> Callable[..., Any]:
        """A residual in the shape sysid.optimize and default_report expect (projected)."""
        trajs = [t for ms in model_sequences for t in ms.measured_rollout]
        nc = len(trajs)

        def fn(
            x: np.ndarray, params: sysid.ParameterDict, return_pred_all: bool = False, **_: Any
        ) -> tuple[list[np.ndarray], list[Any], list[Any]]:
            res, preds, recs = sysid.model_residual(
                x, params, lambda p: self.build_model(p, None),
                trajs, modify_residual=self.modify_residual,
                custom_rollout=self.custom_rollout, n_threads=_threads(),
                return_pred_all=return_pred_all, resample_true=False,
            )  # fmt: skip
            if np.ndim(x) > 1:
                # model_residual puts one column per (candidate, chunk), candidate-major;
                # optimize wants one column per candidate, chunks stacked as for a 1-D x.
                n_fd = np.shape(x)[1]
                res = res.T.reshape(n_fd, -1).T
            return [self.project(res)], [[p] for p in preds[:nc]], [[r] for r in recs[:nc]]

        return fn

    def _state_sensitivity(
        self, values: Mapping[str, float], m: int
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Residuals of every chunk's first ``m`` samples and their Jacobian in its state.

        One batched rollout of every chunk and its finite differences in the angles
        (1e-5 rad) and rates (1e-4 rad/s). Returns per chunk the scaled residual
        ``(m * joints,)`` and ``d prediction / d state`` scaled alike, ``(m * joints, 2 joints)``.
        """
        model = self._rig({k: v for k, v in values.items() if k != "input_delay"}).model
        delay, lag = self.delay_lag(values)
        nj = len(self.joints)
        eps = np.array([1e-5] * nj + [1e-4] * nj)
        ncol = 2 * nj + 1
        datas = [mujoco.MjData(model) for _ in range(_threads())]
        inits, ctrls = [], []
        for ch in self.chunks:
            u, act = self.controls(ch, delay, lag)
            u = u[: m * self.substeps]
            z0 = np.concatenate([ch.qpos, ch.qvel])
            for col in range(ncol):
                z = z0.copy()
                if col:
                    z[col - 1] += eps[col - 1]
                probe = replace(ch, qpos=z[:nj], qvel=z[nj:])
                inits.append(self.initial_state(model, probe, act))
                ctrls.append(u)
        nb = len(inits)
        state, _ = mj_rollout.rollout([model] * nb, datas, np.stack(inits), np.stack(ctrls))
        pred = state[:, self.substeps - 1 :: self.substeps][:, :, self.qpos_cols]
        res, jacs = [], []
        for i, ch in enumerate(self.chunks):
            block = pred[i * ncol : (i + 1) * ncol]
            res.append(((ch.measured[:m] - block[0]) / self.scale).ravel())
            d = (block[1:] - block[0]) / eps[:, None, None] / self.scale
            jacs.append(d.reshape(ncol - 1, -1).T)
        return res, jacs

    def _step_states(self, res: Sequence[np.ndarray], jacs: Sequence[np.ndarray]) -> None:
        """Gauss-Newton step of every chunk's initial state (pitch kept within its stops)."""
        nj = len(self.joints)
        p = self.start.params
        chunks = []
        for ch, r, jac in zip(self.chunks, res, jacs, strict=True):
            dz = np.linalg.lstsq(jac, r, rcond=None)[0]
            z = np.concatenate([ch.qpos, ch.qvel]) + dz
            if "pitch" in self.joints:
                c = self.joints.index("pitch")
                z[c] = min(max(z[c], p.pitch_min), p.pitch_max)
            chunks.append(replace(ch, qpos=z[:nj], qvel=z[nj:]))
        self.chunks = chunks

    def refine_states(self, values: Mapping[str, float], iters: int = 3) -> None:
        """Estimate every chunk's initial state from its first samples (Gauss-Newton).

        The angles and rates at a chunk's start are chosen to fit its first
        :data:`STATE_WINDOW_FIT_S` of measured angles with the model of ``values``. Encoder
        quantisation (1.5 mrad on pitch) makes rates from differences alone too coarse: a
        pitch-rate error of 0.05 rad/s costs more fit than a 30 % damping error. The short
        window keeps the estimate local while the parameters are still far off; the joint
        fit then refines the states over whole chunks (:meth:`linearize_states`).
        """
        m = min(self.n - 1, round(STATE_WINDOW_FIT_S / self.dt))
        for _ in range(iters):
            self._step_states(*self._state_sensitivity(values, m))

    def linearize_states(self, values: Mapping[str, float]) -> None:
        """Fit the chunks' states over whole chunks and store the projection basis.

        One Gauss-Newton step of every chunk's state for the parameters ``values`` (fitted
        ones by name, SI units), then an orthonormal basis of each chunk's residual
        sensitivity to its state (scaled like the residual) for :meth:`project`.
        """
        res, jacs = self._state_sensitivity(values, self.n - 1)
        self._step_states(res, jacs)
        self.bases = np.stack([np.linalg.qr(j)[0] for j in jacs])

    def chunk_fit_percent(self, preds: Sequence[Any]) -> dict[str, float]:
        """Fit percent per angle over all chunks (each chunk about its own mean)."""
        out = {}
        for c, j in enumerate(self.joints):
            y = np.concatenate([ch.measured[:, c] - ch.measured[:, c].mean() for ch in self.chunks])
            yh = np.concatenate(
                [p[0].data[:, c] - ch.measured[:, c].mean() for p, ch in zip(preds, self.chunks,
                                                                                strict=True)]
            )  # fmt: skip
            out[j] = fit_percent(y, yh)
        return out


def _has_joint(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0


def _threads() -> int:
    import os

    return max(1, min(4, os.cpu_count() or 1))


def _written(name: str, value: float, p: RigParams) -> float:
    """The value that goes into the config: the fitted value, the delay on its physics step.

    The fitted delay is already a whole number of physics steps (:func:`_delay_on_grid`);
    rounding only removes the float error of ``steps * timestep``.
    """
    if name == "input_delay":
        return round(value / p.timestep) * p.timestep
    return value


@dataclass
class _Stage:
    """One optimisation: its parameters, sysid's result and the chunk states it ended with."""

    params: sysid.ParameterDict
    result: Any
    chunks: list[Chunk]
    bases: np.ndarray | None
    cost: float = math.nan


def _optimize(
    prob: _Problem,
    params: sysid.ParameterDict,
    residual_fn: Callable[..., Any],
    max_iters: int,
    trace: io.StringIO,
) -> _Stage:
    """Levenberg-Marquardt (sysid) from ``params``, then the chunk states for its result.

    Without a projection basis yet (the first round) the states were held fixed, so they
    are first re-estimated locally (:meth:`_Problem.refine_states`) for the new parameters.
    """
    result = None
    if params.size:
        params, result = sysid.optimize(
            params, residual_fn, optimizer="mujoco", verbose=False,
            max_iters=max_iters, x_scale="jac", output=trace, xtol=LM_XTOL,
        )  # fmt: skip
    values = prob.values_of(params)
    if prob.bases is None:
        prob.refine_states(values)
    prob.linearize_states(values)
    return _Stage(params, result, prob.chunks, prob.bases)


def _converged(prob: _Problem, before: sysid.ParameterDict, after: sysid.ParameterDict) -> bool:
    """Whether a round changed every parameter by less than :data:`CONVERGED_REL`.

    Relative to the parameter's value, the delay relative to a physics step.
    """
    a, b = prob.values_of(before), prob.values_of(after)
    for n in prob.names:
        unit = prob.ts if n == "input_delay" else max(abs(a[n]), 1e-12)
        if abs(b[n] - a[n]) > CONVERGED_REL * unit:
            return False
    return True


def _delay_on_grid(
    prob: _Problem,
    stage: _Stage,
    residual_fn: Callable[..., Any],
    max_iters: int,
    trace: io.StringIO,
) -> _Stage:
    """The best input delay on whole physics steps, the other parameters re-fitted for it.

    MuJoCo holds a delayed control on physics steps, so the twin can only have a delay of
    whole steps. The continuous estimate ``d`` (from the fit with shifted voltages) lies on
    the segment between two steps; the residual is linear in the delay along it, so the
    profile cost (the other parameters and the states re-fitted) is close to a parabola
    about ``d`` and the nearer step wins. When ``d`` lies near the segment's middle both are
    fitted (the delay frozen, the others from the continuous fit) and the lower cost wins.
    At a whole step the shifted voltages are exactly MuJoCo's actuator delay, so the
    winner's fit is the fit of the twin that the config describes.
    """
    ts = prob.ts
    d = float(stage.params["input_delay"].value[0]) / ts
    lo, hi = (float(b[0]) / ts for b in stage.params["input_delay"].get_bounds())
    below = math.floor(d)
    steps = [below, below + 1] if NEAR_MIDDLE[0] < d - below < NEAR_MIDDLE[1] else [round(d)]
    steps = [k for k in steps if lo - 1e-9 <= k <= hi + 1e-9] or [round(min(max(d, lo), hi))]
    best: _Stage | None = None
    for k in steps:
        prob.chunks, prob.bases = stage.chunks, stage.bases
        params = stage.params.copy()
        params["input_delay"].value = np.array([k * ts])
        params["input_delay"].frozen = True
        cand = _optimize(prob, params, residual_fn, max_iters, trace)
        res, _, _ = residual_fn(cand.params.as_vector(), cand.params)
        cand.cost = float(res[0] @ res[0])
        if best is None or cand.cost < best.cost:
            best = cand
    assert best is not None
    prob.chunks, prob.bases = best.chunks, best.bases
    return best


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
    :class:`_Problem`); fitting them in turn instead lets the states, estimated with the
    previous parameters, hold every parameter back (the delay most: it moves 40 % of the
    way per round). The input delay is fitted continuously, then on whole physics steps
    (:func:`_delay_on_grid`), so that ``fitted`` is what the written config holds.
    """
    start_time = time.perf_counter()
    names = parse_param_names(list(names))
    rig = rig if rig is not None else load_rig()
    read = [lg if isinstance(lg, Log) else read_log(lg) for lg in logs]
    if not read:
        raise UserError("fit: name at least one log")
    if rounds < 1:
        raise UserError(f"fit: rounds must be at least 1, got {rounds}")
    series = [_uniform(lg, rig.params) for lg in read]
    prob = _Problem(series, rig, names, chunk_s)
    base = prob._rig({})
    start_values = {n: float(prob.fixed[n]) for n in names}
    params = sysid.ParameterDict()
    for n in names:
        lo, hi = FITTABLE[n](start_values[n], rig.params)
        v = min(max(start_values[n], lo), hi)
        params.add(sysid.Parameter(n, nominal=v, min_value=lo, max_value=hi))
    params.move_off_bounds()
    initial = {n: float(params[n].value[0]) for n in names}
    trace = io.StringIO()  # the optimiser's iteration log (kept for the report)
    absl = logging.getLogger("absl")
    level = absl.level
    absl.setLevel(logging.ERROR)  # sysid warns that the logs have fewer sensors than the model
    try:
        seqs = prob.model_sequences(base.model)
        residual_fn = prob.residual_fn(seqs)
        prob.refine_states(initial)  # local estimates, for the starting parameters
        _, preds0, _ = residual_fn(params.as_vector(), params, return_pred_all=True)
        # The first round holds the local state estimates fixed: far from the optimum the
        # projection lets the states follow a parameter into a wrong basin (a 47 ms delay
        # from the reference's start on a log with damping -30 %). It only brings the
        # parameters near; the projected rounds after it converge.
        stage = _optimize(prob, params, residual_fn, max_iters, trace)
        for _ in range(rounds - 1):
            previous = stage.params
            iters = min(max_iters, ROUND_ITERS)
            stage = _optimize(prob, stage.params, residual_fn, iters, trace)
            if _converged(prob, previous, stage.params):
                break
        continuous = stage
        if "input_delay" in names:
            stage = _delay_on_grid(prob, stage, residual_fn, max_iters, trace)
        opt_params = stage.params
        res_star, preds1, _ = residual_fn(opt_params.as_vector(), opt_params, return_pred_all=True)
        # Intervals from the continuous fit's Jacobian: they include the delay's uncertainty
        # (the grid stage freezes it), and sysid's report wants all parameters alike.
        assert continuous.result is not None
        _, intervals = sysid.calculate_intervals(res_star, continuous.result.jac)
        report_params = opt_params.copy()
        for _, p in report_params.items():
            p.frozen = False
    finally:
        absl.setLevel(level)
    fitted = prob.values_of(opt_params)
    written = {n: _written(n, v, rig.params) for n, v in fitted.items()}
    values = dict(prob.fixed)
    values.update(written)
    values["name"] = f"{rig.params.name} (fitted)"
    fitted_rig = load_rig(None, **values)
    return FitResult(
        names=names,
        initial=initial,
        fitted=fitted,
        interval95={n: float(w) for n, w in zip(names, intervals, strict=True)},
        written=written,
        rig=fitted_rig,
        start_rig=rig,
        fit_percent_before=prob.chunk_fit_percent(preds0),
        fit_percent_after=prob.chunk_fit_percent(preds1),
        chunks=len(prob.chunks),
        chunk_s=prob.n * prob.dt,
        seconds=time.perf_counter() - start_time,
        evaluations=prob.evaluations,
        logs=[lg.path for lg in read],
        continuous={n: float(continuous.params[n].value[0]) for n in names},
        _sysid={
            "seqs": seqs,
            "initial_params": params,
            "opt_params": report_params,
            "opt_result": continuous.result,
            "residual_fn": residual_fn,
            "build_model": prob.build_model,
            "read": read,
        },
    )


def write_fit_outputs(
    result: FitResult, config: str | Path, report_dir: str | Path | None = None
) -> dict[str, Path]:
    """Write the fitted rig config, sysid's HTML report, the before/after comparison, fit.json.

    Parameters
    ----------
    result
        From :func:`fit_rig`.
    config
        The fitted rig config to write (TOML, :func:`twin.rig.rig_to_toml`).
    report_dir
        Folder for the reports; ``<config stem>_fit`` beside the config if None.

    Returns
    -------
    dict
        Paths by kind: ``config``, ``sysid_report``, ``comparison``, ``json``.
    """
    import json

    from twin.compare import compare_logs
    from twin.replay import ReplayInput, replay
    from twin.report import write_report

    config = Path(config)
    out = Path(report_dir) if report_dir is not None else config.with_name(config.stem + "_fit")
    out.mkdir(parents=True, exist_ok=True)
    config.parent.mkdir(parents=True, exist_ok=True)
    header = (
        "# fitted by `helitwin fit` to " + ", ".join(str(p) for p in result.logs) + "\n"
        "# parameters: " + ", ".join(f"{n} = {result.written[n]:.6g}" for n in result.names) + "\n"
    )
    config.write_text(header + rig_to_toml(result.rig.params))
    paths = {"config": config}
    s = result._sysid
    absl = logging.getLogger("absl")
    level = absl.level
    absl.setLevel(logging.ERROR)
    try:
        sysid.default_report(
            s["seqs"], s["initial_params"], s["opt_params"], s["residual_fn"], s["opt_result"],
            title="helitwin fit (mujoco.sysid)", save_path=out,
            build_model=s["build_model"], generate_videos=False,
        )  # fmt: skip
    finally:
        absl.setLevel(level)
    paths["sysid_report"] = out / "report.html"
    sysid_html = out / "sysid_report.html"
    paths["sysid_report"].replace(sysid_html)
    paths["sysid_report"] = sysid_html
    comps = []
    for i, log in enumerate(s["read"]):
        inp = ReplayInput(
            t=log.t, v_pitch=log["v_pitch"], v_yaw=log["v_yaw"],
            pitch0=float(np.clip(log["pitch"][0], result.rig.params.pitch_min,
                                 result.rig.params.pitch_max)),
            yaw0=float(log["yaw"][0]), source=str(log.path),
        )  # fmt: skip
        for label, rig in (("before fit", result.start_rig), ("after fit", result.rig)):
            sim = replay(inp, out / f"replay_{i}_{label.replace(' ', '_')}.csv", rig)
            comps.append(compare_logs(log, sim.out, label=f"{log.path.name}: {label}"))
    rep = write_report(comps, out / "comparison", title="helitwin fit: log vs twin, open loop")
    paths["comparison"] = rep["html"]
    summary = result.as_dict()
    summary["open_loop_fit_percent"] = {
        c.label: {k: g.fit_percent for k, g in c.channels.items() if k in ("pitch", "yaw")}
        for c in comps
    }
    summary["config"] = str(config)
    paths["json"] = out / "fit.json"
    text = json.dumps(summary, indent=2, default=lambda o: None)
    paths["json"].write_text(text.replace("NaN", "null") + "\n")
    return paths
