"""Open-loop replay: voltages from a file through the twin, logged like any run.

The input is a CSV with columns ``t, v_pitch, v_yaw`` (s, V; each voltage held until the next
row) and, optionally, ``pitch, yaw`` (rad) whose first row is the initial pose (otherwise the
rest pose). Voltages beyond the rig's limits are clipped, and the number of clipped control
periods is reported. The output is a log (:mod:`twin.logs`) of the twin's response.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twin.errors import UserError
from twin.logs import SIM_COLUMNS, LogWriter, read_log
from twin.rig import Rig
from twin.sim import Twin

__all__ = ["ReplayInput", "ReplayResult", "read_replay_input", "replay"]


@dataclass(frozen=True)
class ReplayInput:
    """Voltages to replay (held between ``t`` samples) and the initial pose."""

    t: np.ndarray
    v_pitch: np.ndarray
    v_yaw: np.ndarray
    pitch0: float | None
    yaw0: float
    source: str


@dataclass(frozen=True)
class ReplayResult:
    """What a replay did."""

    out: Path
    rows: int
    clipped_periods: int
    duration: float


def read_replay_input(path: str | Path) -> ReplayInput:
    """Read and check a replay input file (see the module docstring)."""
    log = read_log(path, required=("t", "v_pitch", "v_yaw"), nan_allowed=())
    pitch0 = float(log["pitch"][0]) if "pitch" in log.columns else None
    yaw0 = float(log["yaw"][0]) if "yaw" in log.columns else 0.0
    return ReplayInput(
        t=log.t,
        v_pitch=log["v_pitch"],
        v_yaw=log["v_yaw"],
        pitch0=pitch0,
        yaw0=yaw0,
        source=str(path),
    )


def replay(
    inp: ReplayInput,
    out: str | Path,
    rig: Rig | None = None,
    *,
    encoder_noise: float = 0.0,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    metadata: dict[str, Any] | None = None,
) -> ReplayResult:
    """Replay voltages through the twin and write the log to ``out``.

    Control period k (time ``t0 + k dt``) applies the last input row at or before that time;
    the run ends at the last input time. Angles in row k are read before voltage k is applied.
    """
    twin = Twin(rig, encoder_noise=encoder_noise, seed=seed)
    try:
        twin.reset(pitch=inp.pitch0, yaw=inp.yaw0)
    except UserError as exc:
        raise UserError(f"{inp.source}: first row: {exc}") from None
    dt = twin.dt
    t0 = float(inp.t[0])
    n = math.floor((float(inp.t[-1]) - t0) / dt + 1e-9) + 1
    index = np.searchsorted(inp.t, t0 + np.arange(n) * dt + 1e-12, side="right") - 1
    vp = inp.v_pitch[index]
    vy = inp.v_yaw[index]
    p = twin.params
    clipped = int(np.count_nonzero((np.abs(vp) > p.v_pitch_max) | (np.abs(vy) > p.v_yaw_max)))
    meta = {
        "source": "sim",
        "kind": "open-loop replay",
        "input": inp.source,
        "rig": twin.rig.metadata(),
        "sample_rate": p.control_rate,
        "encoder_noise_rad": encoder_noise,
        "seed": seed,
        "clipped_periods": clipped,
        **(metadata or {}),
    }
    nan = math.nan
    with LogWriter(out, SIM_COLUMNS, meta) as log:
        report_every = max(1, n // 100)
        for k in range(n):
            th, ps, thd, psd = twin.true_state()
            pitch, yaw = twin.measured()
            v = twin.step(float(vp[k]), float(vy[k]))
            log.append((t0 + k * dt, pitch, yaw, nan, nan, v[0], v[1], th, ps, thd, psd))
            if progress is not None and k % report_every == 0:
                progress(k / n)
    return ReplayResult(out=Path(out), rows=n, clipped_periods=clipped, duration=n * dt)
