"""Identification experiments on a device (the twin behind the driver interface): the
schedule is applied per rig tick, logged, and every end -- complete or fault -- is 0 V."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drivers.device import DeviceFault
from drivers.factory import open_device
from drivers.run import run_on_device
from drivers.serial_device import SerialDevice
from twin.errors import UserError
from twin.ident.plan import IdentSpec, ident_scenario
from twin.logs import read_log


def test_a_prbs_run_on_a_rig_logs_its_excitation_and_ends_at_zero_volts(tmp_path, rig):
    scenario = ident_scenario(
        IdentSpec("prbs", settle=1.0, duration=2.0), rig.params.control_period
    )
    with open_device({"kind": "twin"}, rig) as interface:
        result = run_on_device(scenario, interface, rig, tmp_path / "rig", figures=False,
                               compare=False)  # fmt: skip
        assert interface.twin.applied == (0.0, 0.0)
    log = read_log(result.log)
    assert log.metadata["status"] == "complete" and log.metadata["motors_disabled"]
    assert log.metadata["experiment"]["schedule"]["type"] == "prbs"
    exc = log["v_exc_pitch"]
    assert np.all(exc[log.t < 0.999] == 0.0)
    assert set(np.unique(exc[(log.t >= 1.0) & (log.t < 2.99)])) == {-1.0, 1.0}
    assert np.all(log["v_exc_yaw"] == 0.0)


def test_a_fault_during_an_ident_run_ends_at_zero_volts(tmp_path, rig):
    """+20 V on top of the law drives pitch into the soft limit below the upper stop."""
    spec = IdentSpec("steps", settle=1.0, duration=4.0, steps=(20.0,), hold=4.0)
    scenario = ident_scenario(spec, rig.params.control_period)
    with open_device({"kind": "twin"}, rig) as interface:
        with pytest.raises(DeviceFault, match=r"soft limits.*0 V"):
            run_on_device(scenario, interface, rig, tmp_path / "rig", figures=False,
                          compare=False)  # fmt: skip
        assert interface.twin.applied == (0.0, 0.0)
    log = read_log(tmp_path / "rig" / "log.csv")
    assert log.metadata["status"].startswith("fault") and log.metadata["motors_disabled"]
    assert math.degrees(log["pitch"].max()) > math.degrees(rig.params.pitch_max) - 4.0


def test_an_ident_run_through_the_serial_emulator_ends_at_zero_volts(tmp_path, emulator, rig):
    """The whole path: serial protocol, emulated firmware; the schedule per rig tick. The
    stale limit and the watchdog are 200 ms, as in test_run.py: a shared 2-core machine
    stalls processes for tens of ms."""
    emu = emulator("--transport", "serial", "--watchdog", "200")
    spec = IdentSpec("steps", settle=1.0, duration=1.0, steps=(2.0, -2.0), hold=0.5)
    scenario = ident_scenario(spec, rig.params.control_period, rest=rig.params.pitch_min)
    with SerialDevice(emu.device, rig.params) as interface:
        result = run_on_device(scenario, interface, rig, tmp_path / "run", figures=False,
                               compare=False, stale_after_s=0.2)  # fmt: skip
    log = read_log(result.log)
    assert log.metadata["status"] == "complete" and log.metadata["motors_disabled"]
    exc = log["v_exc_pitch"]
    starts = np.r_[0, np.flatnonzero(np.diff(exc)) + 1]
    runs = exc[starts]  # each run's value, in order
    assert runs[:3].tolist() == [0.0, 2.0, -2.0]
    # On a loaded machine the schedule has once ended before the log did (a trailing 0 V run,
    # seen once in a fresh-clone CI, its length not recorded): allowed up to 0.1 s of rows
    if len(runs) > 3:
        assert runs[3:].tolist() == [0.0] and len(exc) - starts[3] <= 100


def test_a_staircase_on_a_rig_logs_its_set_points_and_gives_a_curve(tmp_path, capsys):
    """The rig's log holds the set-points the schedule gave (the tick's), so the staircase
    analysis finds the levels; the twin behind the interface has linear propellers."""
    from helitwin.cli import main

    out = tmp_path / "stair"
    argv = ["run", "ident", "--signal", "staircase", "--levels-deg=-20,0,-20", "--settle", "6",
            "--hold", "6", "--rig", "twin", "--out", str(out), "--quiet", "--json"]  # fmt: skip
    assert main(argv) == 0
    curves = json.loads(capsys.readouterr().out)["curves"]
    assert [round(lv["ref_deg"]) for lv in curves["levels"]] == [-20, 0, -20]
    scale = curves["fits"]["pitch"]["curve_scale_p"]
    assert abs(scale["value"] - 1.0) <= max(scale["ci95"], 0.005), scale
    assert (out / "curve.toml").read_text().startswith("[propellers]")


def test_an_ident_run_is_refused_on_rig_before_anything_is_enabled(tmp_path, rig):
    """The protocol streams set-points and offsets, not schedule rows: one line, no run."""
    scenario = ident_scenario(
        IdentSpec("prbs", settle=1.0, duration=2.0), rig.params.control_period
    )
    with open_device({"kind": "twin"}, rig) as interface:
        with pytest.raises(UserError, match="run ident --on-rig"):
            run_on_device(scenario, interface, rig, tmp_path / "rig", on_rig=True)
        assert interface.twin.applied == (0.0, 0.0)
    assert not (tmp_path / "rig" / "log.csv").exists()
