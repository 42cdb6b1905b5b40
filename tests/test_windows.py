"""Windows, preparation and validation blocks (ifl_hybrid/data/windows.py), and the fixed scaling."""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.data.windows import (
    DataConfig,
    PreparedTrajectory,
    make_windows,
    prepare_trajectory,
    split_windows,
    validation_block,
)
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.models.scaling import MinMaxScaling
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.robot import BAXTER_JOINTS


def _prepared(T: int, name: str = "ramp", n: int = 7) -> PreparedTrajectory:
    """q_j = row index + j / 10, tau_j = 2 * row index + j: every value names its row."""
    rows = np.arange(T, dtype=float)[:, None]
    cols = np.arange(n)[None, :]
    return PreparedTrajectory(name, rows + cols / 10, 0.01 * rows + 0 * cols, 2 * rows + cols, 100.0)


def test_window_centre_alignment_on_known_signal():
    ws = make_windows([_prepared(60)], length=25, stride=1)
    assert len(ws) == 60 - 24 and ws.half == 12
    rows = ws.rows()
    # every window is 25 consecutive rows around its centre, and the target is the centre's torque
    np.testing.assert_array_equal(rows[:, 12], ws.centres)
    np.testing.assert_array_equal(np.diff(rows, axis=1), 1)
    np.testing.assert_allclose(ws.target()[:, 0], 2 * ws.centres)
    np.testing.assert_allclose(ws.q[rows[:, 12], 0], ws.centres)
    # the two GRU directions both end on the centre sample
    from ifl_hybrid.models.brnn import BRNN

    off = BRNN(14, 7).direction_offsets().numpy()
    assert off[0].tolist() == list(range(-12, 1)) and off[1].tolist() == list(range(12, -1, -1))


def test_windows_never_cross_trajectories_and_stride():
    a, b = _prepared(40, "a"), _prepared(30, "b")
    ws = make_windows([a, b], length=25, stride=2)
    assert [s[0] for s in ws.segments] == ["a", "b"]
    for c in ws.centres:
        seg = next(s for s in ws.segments if s[1] <= c < s[2])
        assert seg[1] <= c - 12 and c + 12 < seg[2]
    assert len(ws) == len(range(12, 28, 2)) + len(range(12, 18, 2))


def test_short_trajectory_is_a_clear_error():
    with pytest.raises(DataFormatError, match=r"short.*20 samples .* fewer than one 25-sample window \(250 ms\)"):
        make_windows([_prepared(20, "short")])


def test_validation_block_never_overlaps_training_windows():
    trajs = [_prepared(400, "t1"), _prepared(257, "t2")]
    split = split_windows(trajs, DataConfig(val_fraction=0.2), seed=3)
    for name, o, stop in split.train.segments:
        a, b = split.blocks[name]
        assert b - a == round(0.2 * (stop - o))
        block = set(range(o + a, o + b))
        train_rows = {int(r) for r in split.train.rows().ravel() if o <= r < stop}
        val_rows = {int(r) for r in split.val.rows().ravel() if o <= r < stop}
        assert not train_rows & block
        assert val_rows <= block
        # everything else is used: training windows cover the rest up to the 24-sample margins
        n_train = sum(1 for c in split.train.centres if o <= c < stop)
        assert n_train == max(0, a - 24) + max(0, (stop - o) - b - 24)
    assert not set(split.train.centres) & set(split.val.centres)


def test_validation_block_is_drawn_once_from_the_seed():
    assert validation_block(1000, 0.2, 7, "x") == validation_block(1000, 0.2, 7, "x")
    starts = {validation_block(1000, 0.2, s, "x")[0] for s in range(20)}
    assert len(starts) > 10
    assert validation_block(1000, 0.2, 7, "x") != validation_block(1000, 0.2, 7, "y")
    assert validation_block(1000, 0.0, 7, "x") == (0, 0)
    # the same trajectory gets the same block whatever else is in the run
    one = split_windows([_prepared(300, "p")], seed=5).blocks["p"]
    two = split_windows([_prepared(200, "q"), _prepared(300, "p")], seed=5).blocks["p"]
    assert one == two


def test_cut_into_parts():
    parts = _prepared(101, "spiral").cut(3)
    assert [p.name for p in parts] == ["spiral_1", "spiral_2", "spiral_3"]
    assert sum(len(p) for p in parts) == 101
    np.testing.assert_array_equal(np.concatenate([p.tau for p in parts]), _prepared(101).tau)
    with pytest.raises(ConfigError):
        _prepared(10).cut(0)


def test_prepare_downsamples_with_native_rate_accelerations(left_arm):
    T, rate = 500, 500.0
    t = np.arange(T) / rate
    q = 0.3 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.ones((1, 7))
    dq = 0.3 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t)[:, None] * np.ones((1, 7))
    traj = Trajectory(q, dq, np.zeros_like(q), rate, BAXTER_JOINTS, source="sine500")
    prior = RigidBodyPrior(left_arm)
    p = prepare_trajectory(traj, left_arm, 100.0, prior)
    assert len(p) == 100 and p.rate_hz == 100.0
    ddq = traj.with_accelerations().ddq[::5]  # type: ignore[index]
    np.testing.assert_allclose(p.prior, prior.torque(q[::5], dq[::5], ddq))  # type: ignore[arg-type]
    assert prepare_trajectory(traj, left_arm, 100.0).prior is None and p.resampled_from_hz is None
    # 500 Hz is no integer multiple of 150 Hz: resampled, anti-aliased at 60 Hz, and it says so
    odd = prepare_trajectory(traj, left_arm, 150.0, prior)
    assert odd.rate_hz == 150.0 and len(odd) == 150 and (odd.resampled_from_hz, odd.antialias_hz) == (500.0, 60.0)
    assert odd.resampling == "resampled from 500 Hz to 150 Hz (anti-aliased at 60 Hz)"
    assert odd.slice(10, 20).resampled_from_hz == 500.0


def test_nan_in_training_data_is_a_clear_error(valencia_slice, tmp_path):
    src = (valencia_slice / "Random_ang_vel_torq.csv").read_text().splitlines()
    row = src[5].split()
    row[3] = "nan"
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([*src[:5], " ".join(row), *src[6:60]]) + "\n")
    with pytest.raises(DataFormatError, match=r"bad.csv.*non-finite"):
        load_trajectory(bad)
    q = np.zeros((30, 7))
    q[4, 2] = np.nan
    with pytest.raises(DataFormatError, match="non-finite q value at row 4"):
        PreparedTrajectory("arr", q, np.zeros_like(q), np.zeros_like(q), 100.0)


def test_paper_scaling_round_trip(left_arm):
    s = paper_scaling(left_arm)
    assert s.dq_max == (2, 2, 2, 2, 4, 4, 4) and s.tau_max == (50, 50, 50, 50, 15, 15, 15)
    np.testing.assert_allclose(s.q_low, left_arm.q_lower)
    lo = s.scale_inputs(np.array([s.q_low]), -np.array([s.dq_max]))
    hi = s.scale_inputs(np.array([s.q_high]), np.array([s.dq_max]))
    np.testing.assert_allclose(lo, 0, atol=1e-7)
    np.testing.assert_allclose(hi, 1, atol=1e-6)
    tau = np.random.default_rng(0).uniform(-60, 60, (50, 7))
    np.testing.assert_allclose(s.unscale_torque(s.scale_torque(tau)), tau, atol=1e-12)
    np.testing.assert_allclose(s.unscale_residual(s.scale_residual(tau)), tau, atol=1e-12)
    np.testing.assert_allclose(s.scale_torque(np.array([s.tau_max])), 1.0)
    assert MinMaxScaling.from_dict(s.to_dict()) == s
    with pytest.raises(ConfigError, match="tau_max must be > 0"):
        MinMaxScaling(s.joint_names, s.q_low, s.q_high, s.dq_max, (1, 1, 1, 0, 1, 1, 1))
    # the encoded model inputs are the scaled rows, with the ones column
    model = build_model(ModelConfig("brnn"), s, seed=0)
    ws = make_windows([_prepared(30)])
    enc = model.encode(ws)
    np.testing.assert_allclose(enc.rows[:, :14].numpy(), s.scale_inputs(ws.q, ws.dq), rtol=1e-6)
    assert bool((enc.rows[:, 14] == 1).all())
    np.testing.assert_allclose(model.decode(enc.target, None).numpy(), ws.tau, atol=1e-4)


def test_window_config_errors():
    for bad in ({"window": 24}, {"stride": 0}, {"val_fraction": 1.0}, {"rate_hz": 0}, {"file_rate_hz": -1.0}):
        with pytest.raises(ConfigError):
            DataConfig(**bad)
