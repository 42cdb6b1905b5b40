"""The nested run config: every setting given by flags, by a TOML file and by study.toml reaches the
client's task and the checkpoint unchanged; old flat keys still read, with a deprecation warning."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.cli import build_parser
from ifl_hybrid.cli.config_flags import config_from_flags
from ifl_hybrid.cli.federate import _federation_flags
from ifl_hybrid.config import ConfigKeyDeprecated, RunConfig, flatten, nest
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.coordinator import Coordinator
from ifl_hybrid.federated.local import LocalTask
from ifl_hybrid.models.hybrid import build_model
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.studies import load_study
from ifl_hybrid.studies.execute import run_settings, study_config

# one non-default value for every table's keys that a user sets (robot: the right arm)
TABLES: dict[str, dict[str, Any]] = {
    "robot": {"robot": "baxter", "side": "right"},
    "data": {"window": 21, "stride": 3, "rate_hz": 50.0, "val_fraction": 0.3, "file_rate_hz": 100.0,
             "ddq": "central:6"},
    "prior": {"kind": "nominal-no-accel", "spring": False},
    "model": {"kind": "hybrid", "hidden": 8, "prior_feature": True, "residual_fraction": 0.4},
    "train": {"epochs": 3, "lr": 0.002, "batch_size": 128, "seed": 11, "threads": 1, "device": "cpu"},
    "federation": {"pool": "o70", "strategy": "fedprox", "rounds": 2, "clients_per_round": 3, "mu": 0.1,
                   "eval_every": 2},
}
FLAGS = ["federate", "--side", "right", "--window", "21", "--stride", "3", "--rate", "50", "--val-fraction", "0.3",
         "--file-rate", "100", "--ddq", "central:6", "--prior", "nominal-no-accel", "--no-spring", "--model", "hybrid",
         "--hidden", "8", "--prior-feature", "--residual-fraction", "0.4", "--local-epochs", "3", "--lr", "0.002",
         "--batch-size", "128", "--seed", "11", "--threads", "1", "--device", "cpu", "--pool", "o70",
         "--strategy", "fedprox", "--rounds", "2", "--clients-per-round", "3", "--mu", "0.1", "--eval-every", "2"]


def _toml_value(v: object) -> str:
    return json.dumps(v) if not isinstance(v, bool) else str(v).lower()


def _write_tables(path, tables) -> None:
    lines = []
    for t, sub in tables.items():
        lines.append(f"[{t}]")
        lines += [f"{k.replace('_', '-')} = {_toml_value(v)}" for k, v in sub.items()]
    path.write_text("\n".join(lines) + "\n")


def _expected(out: str) -> RunConfig:
    fed = {**TABLES["federation"], "out": out}
    return RunConfig.from_mapping({**TABLES, "federation": fed}, "expected", federated=True)


def test_flags_toml_and_study_give_the_same_config(tmp_path):
    out = str(tmp_path / "run")
    want = _expected(out)
    assert want.data.window == 21 and want.prior.kind == "nominal-no-accel" and want.train.epochs == 3
    # flags
    args = build_parser().parse_args([*FLAGS, "--out", out])
    by_flags = config_from_flags(args, federated=True, extra=_federation_flags(args))
    assert by_flags == want
    # a TOML file of tables (flags still override it)
    _write_tables(tmp_path / "run.toml", {**TABLES, "federation": {**TABLES["federation"], "out": out}})
    args = build_parser().parse_args(["federate", "--config", str(tmp_path / "run.toml")])
    assert config_from_flags(args, federated=True, extra=_federation_flags(args)) == want
    args = build_parser().parse_args(["federate", "--config", str(tmp_path / "run.toml"), "--hidden", "16"])
    assert config_from_flags(args, federated=True, extra=_federation_flags(args)).model.hidden == 16
    # dotted keys (Flower's run config) and nested dicts are the same thing
    assert RunConfig.from_mapping(flatten(want.to_dict()), "run config", federated=True) == want
    # study.toml: short names in [defaults] and tables beside them
    study = tmp_path / "s"
    study.mkdir()
    (study / "study.toml").write_text(
        '[dataset]\nkind = "sim"\n[defaults]\nside = "right"\nwindow = 21\nstride = 3\nrate = 50.0\n'
        'val-fraction = 0.3\nfile-rate = 100.0\nddq = "central:6"\nprior = "nominal-no-accel"\nspring = false\n'
        'hidden = 8\nprior-feature = true\nresidual-fraction = 0.4\nlocal-epochs = 3\nlr = 0.002\n'
        'batch-size = 128\nthreads = 1\nmu = 0.1\neval-every = 2\n'
        '[profiles.quick]\nseeds = 1\nrounds = 2\nclients-per-round = 3\n'
        '[[variants]]\nname = "v"\nmethod = "fedprox"\npool = "o70"\nmodel = "hybrid"\n')
    st = load_study(study, "quick")
    v = st.variant("v")
    settings = run_settings(st, v, 11, tmp_path, "cpu") | {"data_dir": ""}
    by_study = study_config(settings, "study")
    assert by_study == RunConfig.from_mapping({**want.to_dict(), "federation": {
        **want.to_dict()["federation"], "out": str(st.run_dir(v, 11))}}, "x", federated=True)


def test_every_table_reaches_the_client_and_the_checkpoint(tmp_path):
    cfg = _expected(str(tmp_path / "run"))
    coord = Coordinator(cfg)
    # the task crosses the network as JSON; the client rebuilds and validates every table
    task = LocalTask.from_dict(json.loads(json.dumps(asdict(coord.base_task()))))
    robot, data, prior, model, train = task.configs()
    assert (robot, data, prior, model, train) == (cfg.robot, cfg.data, cfg.prior, cfg.model, cfg.train)
    assert task.local_train_config().seed == task.seed and task.local_train_config().lr == 0.002
    assert coord.model.window == 21 and coord.model.prior_config == cfg.prior
    # the checkpoint records them and rebuilds the model exactly
    m = build_model(cfg.model, paper_scaling(coord.arm, 0.4), window=cfg.data.window, prior=cfg.prior)
    out = save_checkpoint(tmp_path / "ckpt", m, config=cfg)
    ck = load_checkpoint(out)
    assert ck.robot == cfg.robot and ck.data == cfg.data and ck.model.config == cfg.model
    assert ck.model.prior_config == cfg.prior and ck.model.window == 21
    assert ck.config["train"] == cfg.train.to_dict() and ck.config["federation"]["strategy"] == "fedprox"
    # a bad table on arrival is refused, naming it
    bad = {**asdict(coord.base_task()), "data": {**cfg.data.to_dict(), "window": 24}}
    with pytest.raises(ConfigError, match=r"data.window \(window length\) must be an odd integer"):
        LocalTask.from_dict(bad).configs()
    with pytest.raises(ConfigError, match="unknown key"):
        LocalTask.from_dict({**asdict(coord.base_task()), "epochs": 3})


def test_train_prox_mu_in_a_federated_run_is_refused_naming_federation_mu():
    """[train] prox-mu in a federated run used to be accepted and replaced by 0.0 (the server sets each
    client's mu from federation.mu): now a clear error; the federation's mu reaches the client."""
    with pytest.raises(ConfigError, match=r"run\.toml: \[train\] prox-mu = 0\.5 in a federated run.*federation\.mu"):
        RunConfig.from_mapping({"train": {"prox-mu": 0.5}}, "run.toml", federated=True)
    assert RunConfig.from_mapping({"train": {"prox-mu": 0.5}}, "run.toml").train.prox_mu == 0.5   # centralised: kept
    cfg = RunConfig.from_mapping({"federation": {"strategy": "fedprox", "mu": 0.5}}, "run.toml", federated=True)
    assert cfg.federation is not None and cfg.federation.mu == 0.5


def test_flat_keys_still_read_with_a_deprecation_naming_the_table():
    with pytest.warns(ConfigKeyDeprecated, match=r"'local-epochs' is deprecated; write it in the \[train\] table"):
        cfg = RunConfig.from_mapping({"local-epochs": 4, "rate": 50.0, "data-dir": "x", "out": "r"}, "old.toml",
                                     federated=True)
    assert cfg.train.epochs == 4 and cfg.data.rate_hz == 50.0 and cfg.fed.data_dir == "x"
    assert nest({"train": {"epochs": 2}, "data.window": 5}) == {"train": {"epochs": 2}, "data": {"window": 5}}
    with pytest.raises(ConfigError, match=r"old.toml: unknown key 'train.epoch' in \[train\]"):
        RunConfig.from_mapping({"train": {"epoch": 2}}, "old.toml")
    with pytest.raises(ConfigError, match="unknown table 'trian'"):
        RunConfig.from_mapping({"trian.epochs": 2}, "run config")
    with pytest.raises(ConfigError, match="a \\[federation\\] table, but this is not a federated run"):
        RunConfig.from_mapping({"federation": {"rounds": 2}}, "train.toml")
    with pytest.raises(ConfigError, match="--ddq"):
        RunConfig.from_mapping({"data": {"ddq": "savgol:2"}}, "x")


def test_any_urdf_arm_through_the_robot_flags(tmp_path):
    """``--urdf --joints --tip`` fill the [robot] table for train and federate alike; the chain must be given."""
    args = build_parser().parse_args(["federate", "--urdf", "/arms/panda.urdf", "--joints", "j1, j2,j3", "--tip",
                                      "hand", "--out", str(tmp_path / "r")])
    cfg = config_from_flags(args, federated=True, extra=_federation_flags(args))
    assert cfg.robot.urdf == "/arms/panda.urdf" and cfg.robot.joints == ("j1", "j2", "j3") and cfg.robot.tip == "hand"
    assert cfg.robot.robot is None and cfg.robot.side is None
    args = build_parser().parse_args(["train", "--data", "x", "--out", "r", "--urdf", "/arms/panda.urdf"])
    with pytest.raises(ConfigError, match="needs joints"):
        config_from_flags(args, federated=False)


ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("strategy", ["fedavg", "fedprox", "fedcube", "fedcubenq"])
def test_each_strategy_conf_file_is_a_valid_flower_run_config(strategy):
    """conf/STRATEGY.toml as ``flwr run . --run-config conf/STRATEGY.toml`` reads it (Flower's own parsing
    and its fusion with pyproject's [tool.flwr.app.config], which refuses a key not there), then as the
    ServerApp builds its RunConfig."""
    from flwr.common.config import get_fused_config_from_dir, parse_config_args

    from ifl_hybrid.config.federation import FederationConfig

    conf = ROOT / "conf" / f"{strategy}.toml"
    fused = dict(get_fused_config_from_dir(ROOT, parse_config_args([str(conf)])))
    for key in ("resume", "force", "tracking-uri"):
        fused.pop(key, None)
    cfg = RunConfig.from_mapping(fused, str(conf), federated=True, legacy="refuse")
    assert cfg.fed.strategy == strategy and cfg.fed.pool == "all" and cfg.fed.rounds == 5
    assert cfg.fed.mu == (0.25 if strategy == "fedprox" else FederationConfig().mu)
    assert cfg.model.kind == "hybrid" and cfg.train.epochs == 1
    # the same file is a --config file of ifl-hybrid federate, giving the same config
    args = build_parser().parse_args(["federate", "--config", str(conf)])
    assert config_from_flags(args, federated=True, extra=_federation_flags(args)) == cfg


def test_flower_run_config_defaults_equal_federate_defaults():
    """``flwr run .`` with no --run-config resolves to the same run as ``ifl-hybrid federate`` with no flags
    (given the same run folder): pyproject's [tool.flwr.app.config] restates federate's defaults."""
    from flwr.common.config import get_fused_config_from_dir

    fused = dict(get_fused_config_from_dir(ROOT, {}))
    for key in ("resume", "force", "tracking-uri"):
        fused.pop(key, None)
    flower = RunConfig.from_mapping(fused, "pyproject.toml", federated=True, legacy="refuse")
    args = build_parser().parse_args(["federate", "--out", flower.fed.out])
    federate = config_from_flags(args, federated=True, extra=_federation_flags(args))
    assert flower == federate
    assert flower.prior.kind == "identified-rbd" and flower.model.linear_stage and flower.model.kind == "hybrid"


@pytest.mark.parametrize("settings, message", [
    ({"rounds": 0}, r"federation\.rounds must be an integer >= 1, got 0"),
    ({"mu": -0.1}, r"federation\.mu must be a number >= 0, got -0\.1"),
    ({"strategy": "fedsgd"}, r"federation\.strategy: unknown strategy 'fedsgd'"),
    ({"pool": "everything"}, r"federation\.pool: unknown pool 'everything'"),
    ({"optimizer_state": "kept"}, r"federation\.optimizer-state must be one of fresh, persistent"),
    ({"server_lr": 0.0}, r"federation\.server-lr must be a finite number > 0, got 0\.0"),
    ({"server_momentum": 1.0}, r"federation\.server-momentum must be in \[0, 1\), got 1\.0"),
    ({"cube_low": 2.0}, r"federation\.cube-low"),
    ({"round_timeout": 0}, r"federation\.round-timeout must be > 0"),
    ({"min_replies": 5}, r"federation\.min-replies \(5\) is larger than clients-per-round \(4\)"),
    ({"max_weight": 0.5}, r"federation\.max-weight must be -1"),
    ({"robust": "krum"}, r"federation\.robust: unknown robust 'krum'"),
    ({"trim": 0.5}, r"federation\.trim must be in \[0, 0\.5\)"),
    ({"dp_noise": 1.0}, r"federation\.dp-noise needs dp-clip > 0"),
    ({"faults": "3:1:melt"}, r"faults: unknown kind 'melt'"),
    ({"drift_correction": "scaffolds"}, r"federation\.drift-correction must be one of none, scaffold"),
    ({"drift_correction": "scaffold", "dp_clip": 1.0}, r"federation\.drift-correction = scaffold: with dp-clip"),
    ({"drift_correction": "scaffold", "secure_aggregation": True},
     r"federation\.drift-correction = scaffold: under secure-aggregation"),
    ({"drift_correction": "scaffold", "robust": "median"},
     r"federation\.drift-correction = scaffold averages the control variates plainly"),
    ({"drift_correction": "scaffold", "strategy": "fedprox"},
     r"federation\.drift-correction = scaffold corrects the drift FedProx"),
])
def test_an_invalid_federation_table_cannot_be_constructed(settings, message):
    """Every way to make a FederationConfig checks it: the constructor, dataclasses.replace and from_dict,
    with a ConfigError naming the key; the defaults (no run folder yet: setup.validate asks for one) are valid."""
    from dataclasses import replace

    from ifl_hybrid.config.federation import FederationConfig

    ok = FederationConfig()
    assert ok.out == "" and FederationConfig(out="runs/r", rounds=3).rounds == 3
    with pytest.raises(ConfigError, match=message):
        FederationConfig(**settings)
    with pytest.raises(ConfigError, match=message):
        replace(ok, **settings)
    with pytest.raises(ConfigError, match=message):
        FederationConfig.from_dict({k.replace("_", "-"): v for k, v in settings.items()})
    with pytest.raises(ConfigError, match=rf"run\.toml: {message}"):
        RunConfig.from_mapping({"federation": settings}, "run.toml", federated=True)
