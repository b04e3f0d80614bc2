"""A log whose pitch goes past the rig config's stops: the twin cannot follow it there.

The twin's pitch joint is limited to ``[limits] pitch_min .. pitch_max`` (the hardware stops:
the reference rig's -40.5 deg and +35 deg). A log of another rig (a pendulum that swings to
42 deg, a rig with other stops) replayed with a config that keeps the reference's stops
meets the stop in the twin and not in the log, and every comparison and fit after it is
wrong without saying why. :func:`beyond_stops` says so, before the numbers do.
"""

from __future__ import annotations

import math

import numpy as np

from twin.logs import Log
from twin.rig import Rig

__all__ = ["STOP_MARGIN_RAD", "beyond_stops"]

STOP_MARGIN_RAD = math.radians(1.0)
"""How far past a stop a logged pitch may be (rad): an encoder zeroed a little off the rest
pose, or a rubber stop compressed, is not a wrong config."""


def beyond_stops(log: Log, rig: Rig) -> list[str]:
    """One sentence per stop that the log's pitch goes past by more than :data:`STOP_MARGIN_RAD`.

    Parameters
    ----------
    log : Log
        A measured log.
    rig : Rig
        The rig config it is replayed, compared or fitted with. A rig whose pitch is locked
        has no pitch to check.

    Returns
    -------
    list of str
        Empty when the logged pitch stays within the stops.
    """
    p = rig.params
    if p.locked_axis == "pitch" or len(log) == 0:
        return []
    pitch = log["pitch"]
    out = []
    for side, angle, stop, key in (
        ("upper", float(np.max(pitch)), p.pitch_max, "pitch_max"),
        ("lower", float(np.min(pitch)), p.pitch_min, "pitch_min"),
    ):
        past = angle - stop if side == "upper" else stop - angle
        if past > STOP_MARGIN_RAD:
            out.append(
                f"{log.path.name}: the logged pitch reaches {math.degrees(angle):.1f} deg, past "
                f"the rig's {side} stop at {math.degrees(stop):.1f} deg ([limits] {key} = "
                f"{stop:.4g} rad), where the twin stops; give the rig config the real rig's stops"
            )
    return out
