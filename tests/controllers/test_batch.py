"""BatchHeliController against the scalar HeliController: the same doubles, element by element."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import controllers.batch
from controllers import PAPER_TABLE_GAINS, HeliController, HeliControllerConfig, HeliGains
from controllers.batch import BatchHeliController

K_RIG = [[0.204, 0.0068], [0.0219, 0.072]]  # N m/V, the Quanser reference's matrix


def _config(**kw: object) -> HeliControllerConfig:
    base: dict[str, object] = dict(
        gains=PAPER_TABLE_GAINS,
        dt=0.001,
        torque_matrix=K_RIG,
        v_pitch_max=24.0,
        v_yaw_max=15.0,
        gravity_torque=2.53,
    )
    base.update(kw)
    return HeliControllerConfig(**base)  # type: ignore[arg-type]


def test_examples_run() -> None:
    assert doctest.testmod(controllers.batch, optionflags=doctest.ELLIPSIS).failed == 0


CONFIGS = [
    _config(),
    _config(setpoint_weight=0.0, pitch_prefilter_tau=0.3, yaw_prefilter_tau=0.5),
    _config(gravity_bias="cos", compensate_tilt=True),
    _config(gravity_bias="none", reset_time=math.inf, v_pitch_max=3.0, v_yaw_max=2.0),
    _config(gains=HeliGains(0.0, 2.4, 0.38, 0.0, 2.5, 0.93), filter_damping=0.6),
    _config(torque_matrix=[[0.18, 0.009], [0.025, 0.08]], reset_time=0.2, v_pitch_max=5.0),
]


def _run_both(
    configs: list[HeliControllerConfig], meas: np.ndarray, refs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Voltages and states of the batch and of one scalar controller per config, (n, k, 6)."""
    batch = BatchHeliController(configs)
    scalars = [HeliController(c) for c in configs]
    batch.reset(meas[:, 0, 0], meas[:, 0, 1])
    for i, c in enumerate(scalars):
        c.reset(meas[i, 0, 0], meas[i, 0, 1])
    nk = meas.shape[1]
    out_b = np.empty((len(configs), nk, 6))
    out_s = np.empty_like(out_b)
    for k in range(nk):
        vp, vy = batch.update(meas[:, k, 0], meas[:, k, 1], refs[k, 0], refs[k, 1])
        out_b[:, k] = np.c_[
            vp, vy, batch.pitch_integral, batch.yaw_integral, batch.pitch_rate, batch.yaw_rate
        ]
        for i, c in enumerate(scalars):
            v = c.update(meas[i, k, 0], meas[i, k, 1], refs[k, 0], refs[k, 1])
            out_s[i, k] = (*v, c.pitch_integral, c.yaw_integral, c.pitch_rate, c.yaw_rate)
    return out_b, out_s


def test_every_option_gives_the_scalar_doubles() -> None:
    rng = np.random.default_rng(3)
    nk = 400
    # Random walks large enough to saturate the limits of the low-limit configs.
    meas = np.cumsum(rng.normal(0.0, 0.02, size=(len(CONFIGS), nk, 2)), axis=1) - 0.5
    refs = np.repeat(np.array([[0.0, 0.17]]), nk, axis=0)
    out_b, out_s = _run_both(CONFIGS, meas, refs)
    np.testing.assert_array_equal(out_b, out_s)
    # The run exercised the clamp (otherwise anti-windup would not have been tested).
    assert np.any(np.abs(out_b[3, :, 0]) == 3.0)


@pytest.mark.parametrize("index", range(len(CONFIGS)))
def test_a_batch_of_one_config_gives_the_scalar_doubles(index: int) -> None:
    """A batch whose simulations share their options takes update()'s shortcuts (no masks
    where every simulation takes the same branch); the doubles must not change."""
    rng = np.random.default_rng(11 + index)
    nk = 300
    meas = np.cumsum(rng.normal(0.0, 0.02, size=(3, nk, 2)), axis=1) - 0.5
    refs = np.repeat(np.array([[0.0, 0.17]]), nk, axis=0)
    out_b, out_s = _run_both([CONFIGS[index]] * 3, meas, refs)
    np.testing.assert_array_equal(out_b, out_s)


@settings(max_examples=25, deadline=None)
@given(
    b=st.floats(0.0, 1.0),
    tau=st.one_of(st.none(), st.floats(0.01, 2.0)),
    bias=st.sampled_from(["paper", "cos", "none"]),
    tilt=st.booleans(),
    vmax=st.floats(0.5, 30.0),
    seed=st.integers(0, 2**16),
)
def test_random_configs_agree_bit_for_bit(
    b: float, tau: float | None, bias: str, tilt: bool, vmax: float, seed: int
) -> None:
    cfg = _config(
        setpoint_weight=b,
        pitch_prefilter_tau=tau,
        gravity_bias=bias,
        compensate_tilt=tilt,
        v_pitch_max=vmax,
    )
    configs = [cfg, CONFIGS[0], cfg]
    rng = np.random.default_rng(seed)
    meas = rng.uniform(-0.7, 0.6, size=(3, 60, 2))
    refs = rng.uniform(-0.3, 0.3, size=(60, 2))
    out_b, out_s = _run_both(configs, meas, refs)
    np.testing.assert_array_equal(out_b, out_s)


def test_a_simulation_does_not_depend_on_its_neighbours() -> None:
    rng = np.random.default_rng(5)
    meas = rng.uniform(-0.5, 0.5, size=(5, 50, 2))
    refs = np.zeros((50, 2))
    alone, _ = _run_both([CONFIGS[2]], meas[2:3], refs)
    together, _ = _run_both(CONFIGS[:5], meas, refs)
    np.testing.assert_array_equal(alone[0], together[2])


def test_bad_arguments_raise_named_errors() -> None:
    with pytest.raises(ValueError, match="configs"):
        BatchHeliController([])
    with pytest.raises(ValueError, match="dt"):
        BatchHeliController([_config(), _config(dt=0.002)])
    with pytest.raises(ValueError, match="configs\\[1\\]"):
        BatchHeliController([_config(), "not a config"])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="nsim"):
        BatchHeliController.from_config(_config(), 0)
    ctl = BatchHeliController.from_config(_config(), 3)
    with pytest.raises(ValueError, match="pitch: expected shape"):
        ctl.reset(np.zeros(2), np.zeros(3))
