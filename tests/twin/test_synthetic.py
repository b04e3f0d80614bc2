"""Synthetic rig logs: the truth is the perturbed rig, the log looks like a rig's."""

import pytest

from twin.logs import BASE_COLUMNS, read_log
from twin.rig import load_rig
from twin.synthetic import DEFAULT_PERTURBATION, perturbed_rig, synthetic_log


def test_perturbed_rig_scales_parameters(rig):
    truth = perturbed_rig(rig)
    for name, factor in DEFAULT_PERTURBATION.items():
        assert getattr(truth.params, name) == pytest.approx(getattr(rig.params, name) * factor)
    assert truth.params.input_delay == pytest.approx(0.005)
    assert truth.params.J_eq_p == rig.params.J_eq_p


def test_synthetic_log_looks_like_a_rig_log(tmp_path):
    path = synthetic_log(tmp_path / "run.csv", "paper", duration=2.0)
    log = read_log(path)
    assert list(log.columns) == list(BASE_COLUMNS)
    assert log.metadata["source"] == "synthetic"
    assert log.metadata["rig"]["params"]["B_p"] == load_rig().params.B_p
    assert log.metadata["synthetic"]["truth"]["B_p"] == pytest.approx(1.3 * 0.8)
    assert log.metadata["experiment"]["name"] == "paper"
    assert len(log.metadata["controller"]["gains"]) == 6
