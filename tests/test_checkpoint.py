"""Checkpoint folders: exact round trip, atomic writes, refusal of mismatched arms and files."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
import torch

from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.data.windows import DataConfig, PreparedTrajectory, WindowSet, make_windows
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.robot import RobotSpec, describe_robot, load_arm
from ifl_hybrid.training import TrainConfig, train_local

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _windows(prior: bool) -> WindowSet:
    rng = np.random.default_rng(0)
    T = 120
    q, dq = rng.uniform(-0.5, 0.5, (T, 7)), rng.uniform(-1, 1, (T, 7))
    p = rng.uniform(-5, 5, (T, 7)) if prior else None
    return make_windows([PreparedTrajectory("x", q, dq, rng.uniform(-5, 5, (T, 7)), 100.0, p)])


@pytest.mark.parametrize("cfg", [ModelConfig("brnn", residual_fraction=0.3),
                                 ModelConfig("hybrid", prior_feature=True, residual_fraction=0.3)])
def test_round_trip_gives_bit_identical_predictions(left_arm, tmp_path, cfg):
    from ifl_hybrid.prior.choice import PriorConfig

    ws = _windows(cfg.kind == "hybrid")
    model = build_model(cfg, paper_scaling(left_arm, 0.3), seed=1, prior=PriorConfig("nominal-no-accel", spring=False))
    train_local(model, ws, TrainConfig(epochs=1, batch_size=32, device="cpu"))
    out = save_checkpoint(tmp_path / "run", model, robot=RobotSpec("baxter", "left"), data=DataConfig(),
                          metrics={"note": 1})
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "metrics.json", "model.pt", "provenance.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary folder left
    ck = load_checkpoint(out)
    assert ck.model.config == cfg and ck.model.scaling == model.scaling and ck.metrics == {"note": 1}
    assert ck.model.prior_config == PriorConfig("nominal-no-accel", spring=False)
    assert ck.provenance["version"] and "git_commit" in ck.provenance
    a, b = model.predict(ws), ck.model.predict(ws)
    assert np.array_equal(a.torque, b.torque)
    for (ka, va), (kb, vb) in zip(model.state_dict().items(), ck.model.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(va, vb)
    assert ck.load_arm().name == "baxter-left"


def test_rewrite_replaces_and_a_crashed_write_never_shadows(left_arm, tmp_path):
    s = paper_scaling(left_arm)
    first = build_model(ModelConfig("brnn"), s, seed=1)
    second = build_model(ModelConfig("brnn"), s, seed=2)
    kw: dict[str, Any] = {"robot": RobotSpec("baxter", "left"), "data": DataConfig()}
    save_checkpoint(tmp_path / "run", first, **kw)
    # a crash mid-write leaves only a temporary folder, which nothing loads
    crashed = tmp_path / "run.tmp-99999"
    crashed.mkdir()
    (crashed / "config.json").write_text("{")
    save_checkpoint(tmp_path / "run", second, **kw)
    got = load_checkpoint(tmp_path / "run").model
    assert torch.equal(got.net.weight_hh, second.net.weight_hh)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "run.tmp-99999"]  # the old one deleted
    with pytest.raises(DataFormatError, match="not a checkpoint"):
        load_checkpoint(crashed)


def test_mismatched_arm_or_files_are_clear_errors(left_arm, tmp_path):
    model = build_model(ModelConfig("brnn"), paper_scaling(left_arm), seed=0)
    out = save_checkpoint(tmp_path / "run", model, robot=RobotSpec("baxter", "left"), data=DataConfig())
    ck = load_checkpoint(out)
    # another joint count: the first six joints of the arm only
    urdf = describe_robot("baxter", "left").urdf_path()
    six = load_arm(urdf, joints=list(left_arm.joint_names[:6]), tip_frame="left_w1")
    with pytest.raises(ConfigError, match=r"7 joints, arm .* has 6"):
        ck.check_arm(six)
    # another scaling
    cfg = json.loads((out / "config.json").read_text())
    cfg["scaling"]["tau_max"][1] = 40.0
    (out / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ConfigError, match="scaling tau_max differs on joint s1: model 40, data 50"):
        load_checkpoint(out).load_arm()
    # weights that do not fit the config
    cfg["scaling"]["tau_max"][1] = 50.0
    cfg["model"]["hidden"] = 32
    (out / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(DataFormatError, match="weights do not fit the model"):
        load_checkpoint(out)
    with pytest.raises(DataFormatError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "missing")


def test_identified_prior_is_rebuilt_exactly_and_refused_on_another_arm(left_arm, right_arm, valencia_dir, tmp_path):
    from ifl_hybrid.data import load_trajectory
    from ifl_hybrid.prior.choice import PriorConfig, fit_prior

    pcfg = PriorConfig("identified-rbd")
    trajs = [load_trajectory(f).slice(0, 3000).with_accelerations() for f in sorted(valencia_dir.glob("*.csv"))[:2]]
    fit = fit_prior(left_arm, pcfg, trajs)
    model = build_model(ModelConfig("hybrid", hidden=4), paper_scaling(left_arm), seed=0, prior=pcfg, prior_fit=fit)
    out = save_checkpoint(tmp_path / "run", model, robot=RobotSpec("baxter", "left"), data=DataConfig())
    ck = load_checkpoint(out)
    rng = np.random.default_rng(2)
    q, dq, ddq = rng.uniform(-1, 1, (20, 7)), rng.uniform(-1, 1, (20, 7)), rng.uniform(-3, 3, (20, 7))
    a = model.make_prior(left_arm).torque(q, dq, ddq)  # type: ignore[union-attr]
    b = ck.model.make_prior(ck.load_arm()).torque(q, dq, ddq)  # type: ignore[union-attr]
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
    assert ck.model.prior_config == pcfg
    with pytest.raises(ConfigError, match=f"{out}: .*baxter-left.*baxter-right|{out}: .*baxter-right.*baxter-left"):
        ck.check_arm(right_arm)
