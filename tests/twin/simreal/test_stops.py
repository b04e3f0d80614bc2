"""twin.simreal.stops: a logged pitch past the rig config's stops is named, in degrees."""

import math
from pathlib import Path

import numpy as np

from twin.logs import Log
from twin.rig import load_rig
from twin.simreal.stops import beyond_stops

RIG = load_rig(None)  # the reference: stops at -40.5 deg and +35 deg


def _log(*pitch_deg: float) -> Log:
    pitch = np.radians(np.array(pitch_deg, dtype=float))
    return Log(Path("run.csv"), {"t": np.arange(len(pitch)) * 0.001, "pitch": pitch})


def test_a_pitch_past_the_upper_stop_is_named_with_the_config_key():
    (line,) = beyond_stops(_log(-40.5, 10.0, 42.2, 20.0), RIG)
    assert "run.csv" in line and "42.2 deg" in line and "upper stop at 35.0 deg" in line
    assert "[limits] pitch_max" in line


def test_the_lower_stop_and_the_margin():
    (line,) = beyond_stops(_log(-43.0, 0.0), RIG)
    assert "lower stop at -40.5 deg" in line and "pitch_min" in line
    assert beyond_stops(_log(-41.2, 35.8), RIG) == []  # within a degree: an encoder's offset
    assert beyond_stops(_log(-40.5, 30.0), RIG) == []


def test_a_rig_with_the_pitch_locked_or_wider_stops_has_nothing_to_say():
    log = _log(-40.5, 60.0)
    assert beyond_stops(log, load_rig(None, locked_axis="pitch")) == []
    assert beyond_stops(log, load_rig(None, pitch_max=math.radians(70.0))) == []
