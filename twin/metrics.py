"""Step-response metrics of a run, per axis, in the conventions of python-control's step_info.

For a step from ``y0`` to the reference ``r`` (both rad), with ``A = r - y0``:

- overshoot: ``100 max(0, max((y - r) / A))`` percent (how far past the reference, as a share
  of the step; python-control: ``(peak - final) / final``, the same for ``y0 = 0``);
- rise time: from the first time ``(y - y0)/A`` reaches 0.1 to the first time it reaches 0.9;
- settling time: the last time ``|y - r|`` is outside ``0.02 |A|`` (2 % band), measured from
  the start of the step;
- steady-state error: mean of ``|y - r|`` over the last ``steady_window`` seconds (rad);
- peak voltage: ``max |v|`` (V), fraction of time saturated: share of samples at the limit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["AxisMetrics", "axis_metrics"]


@dataclass(frozen=True)
class AxisMetrics:
    """Metrics of one axis (angles in rad, times in s, voltages in V)."""

    step: float
    overshoot_percent: float
    rise_time: float
    settling_time: float
    steady_state_error: float
    max_abs_error_last: float
    peak_voltage: float
    saturated_fraction: float

    def as_dict(self) -> dict[str, float]:
        """JSON-ready (NaN where a metric is undefined, e.g. rise time of a zero step)."""
        return asdict(self)


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    idx = np.flatnonzero(x >= level)
    if idx.size == 0:
        return float("nan")
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    # Linear interpolation between the samples around the crossing.
    x0, x1 = x[k - 1], x[k]
    return float(t[k - 1] + (level - x0) / (x1 - x0) * (t[k] - t[k - 1]))


def axis_metrics(
    t: np.ndarray,
    y: np.ndarray,
    ref: float,
    v: np.ndarray,
    v_max: float,
    y0: float | None = None,
    t_step: float | None = None,
    steady_window: float = 5.0,
    band: float = 0.02,
) -> AxisMetrics:
    """Metrics of the response ``y(t)`` to a step of the reference to ``ref``.

    Parameters
    ----------
    t, y
        Times (s) and measured angle (rad).
    ref
        The reference after the step (rad).
    v, v_max
        The axis voltage (V) and its limit (V).
    y0
        The value before the step (default: ``y[0]``).
    t_step
        When the step happens (default: ``t[0]``).
    steady_window
        Seconds at the end over which the steady-state error is averaged.
    band
        Settling band as a fraction of the step (0.02: the 2 % rule).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    t_step = float(t[0]) if t_step is None else t_step
    after = t >= t_step - 1e-12
    ts, ys = t[after], y[after]
    y0 = float(ys[0]) if y0 is None else y0
    step = ref - y0
    tail = t >= t[-1] - steady_window
    err = np.abs(y - ref)
    sse = float(np.mean(err[tail]))
    max_tail = float(np.max(err[tail]))
    v = np.asarray(v, dtype=float)
    peak = float(np.max(np.abs(v))) if v.size else 0.0
    sat = float(np.mean(np.abs(v) >= v_max * (1 - 1e-9))) if v.size else 0.0
    if abs(step) < 1e-12:
        nan = float("nan")
        return AxisMetrics(step, nan, nan, nan, sse, max_tail, peak, sat)
    x = (ys - y0) / step  # normalised response: 0 -> 1
    overshoot = 100.0 * max(0.0, float(np.max(x)) - 1.0)
    rise = _first_crossing(ts, x, 0.9) - _first_crossing(ts, x, 0.1)
    outside = np.flatnonzero(np.abs(x - 1.0) > band)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(x) - 1:
        settling = float("inf")  # not settled by the end of the run
    else:
        settling = float(ts[outside[-1] + 1] - t_step)
    return AxisMetrics(step, overshoot, rise, settling, sse, max_tail, peak, sat)
