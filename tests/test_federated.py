"""Federated runs on Flower's simulation engine (real Ray, real torch), the client round, bad input.

The dataset is a reduced simulated left-arm set (all six workspaces, short trajectories);
the model a 4-unit hybrid, one local epoch: every simulation is one Ray start plus a few
short rounds.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from ifl_hybrid.cli import main
from ifl_hybrid.config.federation import FederationConfig
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.local import LocalTask, grown_windows, online_stop, resolve_client, train_round
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.federated.preflight import validate
from ifl_hybrid.federated.runner import federated_config
from ifl_hybrid.federated.state import STATE_FILE, ServerState, load_state, save_state
from ifl_hybrid.federated.strategies import CUBE_CAP, ClientUpdate, aggregate, sample_clients

TINY = ["--model", "hybrid", "--hidden", "4", "--local-epochs", "1", "--batch-size", "256", "--no-validate",
        "--client-cpus", "1", "--threads", "1", "--prior", "nominal", "--no-linear-stage"]
"""A small, fast run of the federation's mechanics: the nominal prior and no linear stage, so no round 0
(the default identified prior and linear stage through Flower: tests/test_fleet.py)."""


def _toml(path: Path, **kw) -> Path:
    """A run config file in tables, written as TOML dotted keys (``federation.rounds = 2``) from the
    flags' names; an unknown name is written flat, as a user's typo would be."""
    from ifl_hybrid.config import FLAT_KEYS

    def key(k: str) -> str:
        flat = k.replace("-", "_")
        return f"{FLAT_KEYS[flat][0]}.{FLAT_KEYS[flat][1].replace('_', '-')}" if flat in FLAT_KEYS else k

    path.write_text("".join(f"{key(k)} = {json.dumps(v)}\n" for k, v in kw.items()))
    return path


@pytest.fixture(scope="module")
def cubenq_run(tiny_sim, tmp_path_factory) -> Path:
    """FedCubeNQ on `all`, 3 rounds, from a config file, every round's replies kept."""
    run = tmp_path_factory.mktemp("fed") / "cubenq"
    cfg = _toml(run.parent / "run.toml", **{"data-dir": str(tiny_sim), "pool": "all", "strategy": "fedcubenq",
                                           "rounds": 3, "clients-per-round": 4, "seed": 7, "eval-every": 2})
    assert main(["federate", "--config", str(cfg), "--out", str(run), "--save-replies", *TINY]) == 0
    return run


def _load(npz: Path) -> tuple[list[ClientUpdate], dict[str, np.ndarray]]:
    z = np.load(npz)
    keys = sorted({k.split("/", 1)[1] for k in z.files if k.startswith("global/")})
    ups = [ClientUpdate(str(n), int(i), {k: z[f"client{c}/{k}"] for k in keys}, int(w), z["cubes"][c])
           for c, (n, i, w) in enumerate(zip(z["names"], z["index"], z["windows"], strict=True))]
    return ups, {k: z[f"global/{k}"] for k in keys}


@pytest.mark.slow
def test_simulation_global_weights_equal_the_plain_aggregation(cubenq_run, tiny_sim, capsys):
    pool = build_pool("all", tiny_sim)
    state = load_state(cubenq_run)
    assert state.round == 3
    for r in (1, 2, 3):
        ups, glob = _load(cubenq_run / "replies" / f"round_{r:04d}.npz")
        assert len(ups) == 4 and {u.name for u in ups} <= {c.name for c in pool.clients}
        plain = aggregate("fedcubenq", ups, max_weight=CUBE_CAP)
        for k, v in plain.arrays.items():
            np.testing.assert_array_equal(v, glob[k])  # bitwise
    for k, v in glob.items():
        np.testing.assert_array_equal(state.arrays[k], v)
    # per-round CSV, resolved config, summary, and a checkpoint that `ifl-hybrid evaluate` loads
    lines = (cubenq_run / "metrics.csv").read_text().splitlines()
    assert len(lines) == 4 and lines[0].startswith("round,clients,weights,windows,train_loss")
    header = lines[0].split(",")
    assert [row.split(",")[header.index("test_mean_mae")] != "" for row in lines[1:]] == [False, True, True]
    cfg = json.loads((cubenq_run / "config.json").read_text())
    assert cfg["config"]["federation"]["strategy"] == "fedcubenq" and cfg["config"]["model"]["hidden"] == 4
    assert "git_commit" in cfg["provenance"]
    out = cubenq_run / "eval.json"
    assert main(["evaluate", str(cubenq_run), *map(str, pool.test_files), "--out", str(out)]) == 0  # the run folder
    summary = json.loads((cubenq_run / "summary.json").read_text())
    assert json.loads(out.read_text())["models"]["hybrid"]["mean_mae"] == pytest.approx(summary["test"]["mean_mae"],
                                                                                         rel=1e-9)


@pytest.mark.slow
def test_interrupted_and_resumed_equals_uninterrupted(cubenq_run, tiny_sim, tmp_path):
    run = tmp_path / "resumed"
    cfg = _toml(tmp_path / "run.toml", **{"data-dir": str(tiny_sim), "pool": "all", "strategy": "fedcubenq",
                                         "rounds": 2, "clients-per-round": 4, "seed": 7, "eval-every": 2})
    assert main(["federate", "--config", str(cfg), "--out", str(run), *TINY]) == 0
    assert load_state(run).round == 2
    assert main(["federate", "--resume", str(run), "--rounds", "3"]) == 0
    a, b = load_state(cubenq_run), load_state(run)
    assert b.round == 3 and list(a.arrays) == list(b.arrays)
    for k in a.arrays:
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k])  # bitwise equal
    assert [r["clients"] for r in a.rows] == [r["clients"] for r in b.rows]
    # resuming with a change that would alter the weights is refused
    assert main(["federate", "--resume", str(run), "--rounds", "4", "--strategy", "fedavg"]) == 2


@pytest.mark.slow
def test_fedavg_all_run_completes(tiny_sim, tmp_path, capsys):
    run = tmp_path / "fedavg"
    rc = main(["federate", "--data", str(tiny_sim), "--pool", "all", "--strategy", "fedavg", "--rounds", "2",
               "--eval-every", "5", "--seed", "1", "--out", str(run), *TINY])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "round 1/2" in out and "round 2/2" in out and "test MAE" in out and "done: 2 rounds" in out
    summary = json.loads((run / "summary.json").read_text())
    rows = load_state(run).rows
    for row in rows:  # FedAvg: weights proportional to the windows
        w = np.array(row["windows"], float)
        np.testing.assert_allclose(row["weights"], w / w.sum())
        assert 0 < row["client_train_busy_s"] <= row["round_s"]
    assert summary["rounds"] == 2 and summary["prior_test"]["name"] == "prior+spring"
    assert summary["startup_s"] > 0 and 0 <= summary["median_overhead_fraction"] < 1
    # a new run over it is refused
    assert main(["federate", "--data", str(tiny_sim), "--out", str(run), *TINY]) == 2


@pytest.mark.slow
def test_failed_client_is_rejected_and_a_round_without_enough_replies_fails_the_run(tiny_sim, tmp_path, capsys):
    """A corrupt client file is an error reply, rejected; with min-replies 10 of 10 the only
    round is skipped, so no round was aggregated: exit 2 naming the client, metrics still written."""
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in tiny_sim.iterdir():
        (broken / f.name).symlink_to(f)
    bad = broken / "random_p15_t70.csv"
    bad.unlink()
    bad.write_text("this is not a trajectory\n1 2 3\n")
    run = tmp_path / "run"
    rc = main(["federate", "--data", str(broken), "--pool", "o70", "--clients-per-round", "10", "--rounds", "1",
               "--min-replies", "10", "--out", str(run), *TINY])
    captured = capsys.readouterr()
    assert rc == 2 and "round(s) 1" in captured.err and "random_p15_t70.csv" in captured.err
    assert "rejected random_p15_t70_1 (error)" in captured.out and "SKIPPED" in captured.out
    row = load_state(run).rows[0]
    assert row["skipped"] == 1 and row["valid"] == 8
    assert row["rejected"] == ["random_p15_t70_1:error", "random_p15_t70_2:error"]
    assert "random_p15_t70:error" not in (run / "metrics.csv").read_text()  # per client, pool names
    assert "random_p15_t70_1:error;random_p15_t70_2:error" in (run / "metrics.csv").read_text()
    assert not (run / "model").exists()


@pytest.mark.slow
def test_faults_injected_are_survived(tiny_sim, tmp_path, capsys):
    """A client killed mid-round (its Ray actor dies), NaN, a wrong shape, an error and a forged cube:
    the run completes every round, records each rejection by kind, and its checkpoint loads."""
    rounds = {r: sample_clients(18, 4, 0, r).tolist() for r in (1, 2, 3)}
    assert rounds == {1: [7, 10, 14, 16], 2: [1, 4, 7, 14], 3: [7, 14, 15, 16]}  # seed 0, pool all
    run = tmp_path / "faults"
    faults = "7:1:crash,1:2:nan,4:2:shape,14:3:error,15:3:forged-cube"
    rc = main(["federate", "--data", str(tiny_sim), "--pool", "all", "--strategy", "fedcubenq", "--rounds", "3",
               "--eval-every", "3", "--seed", "0", "--faults", faults, "--out", str(run), *TINY])
    out = capsys.readouterr().out
    assert rc == 0, out
    rows = load_state(run).rows
    assert [r["rejected_kinds"] for r in rows] == [["crash=1"], ["shape=1", "non-finite=1"],
                                                   ["error=1", "cube-outside=1"]]
    assert [r["valid"] for r in rows] == [3, 2, 2] and [r["skipped"] for r in rows] == [0, 0, 0]
    assert "the client's process died" in out and "holds 1 non-finite value(s)" in out
    assert all(len(r["weights"]) == r["valid"] for r in rows)
    import csv

    table = list(csv.DictReader((run / "metrics.csv").open()))
    assert [t["round"] for t in table] == ["1", "2", "3"] and table[2]["test_mean_mae"] != ""
    assert table[2]["rejected"] == "random_p60_t140:error;spiral_p60_t140:cube-outside"  # clients 14, 15
    summary = json.loads((run / "summary.json").read_text())
    assert summary["rejected"] == {"error": 1, "crash": 1, "shape": 1, "non-finite": 1, "cube-outside": 1}
    assert summary["rounds"] == 3 and summary["skipped_rounds"] == []
    from ifl_hybrid.checkpoint import load_checkpoint

    ck = load_checkpoint(run)  # the run folder reads as its final global model
    final = load_state(run).arrays
    state = ck.model.state_dict()
    assert set(state) == set(final)
    for k, v in final.items():
        np.testing.assert_array_equal(state[k].numpy(), v)  # the checkpoint holds the last round's weights


@pytest.mark.slow
def test_straggler_past_the_round_timeout_is_a_dropout_and_the_run_goes_on(tiny_sim, tmp_path, capsys):
    """Client 10 sleeps 45 s in round 1 (seed 0: clients 7, 10, 14, 16) with a 20 s round timeout:
    round 1 is aggregated from the other three, round 2 is complete, the late reply is never used."""
    run = tmp_path / "straggler"
    cfg = _toml(tmp_path / "run.toml", **{"round-timeout": 20.0})
    rc = main(["federate", "--config", str(cfg), "--data", str(tiny_sim), "--pool", "all", "--strategy", "fedavg",
               "--rounds", "2", "--eval-every", "2", "--seed", "0", "--faults", "10:1:delay=45", "--out", str(run),
               *TINY])
    got = capsys.readouterr()
    assert rc == 0, got.out + got.err
    rows = load_state(run).rows
    assert rows[0]["rejected_kinds"] == ["timeout=1"] and rows[0]["valid"] == 3
    assert rows[1]["valid"] == 4 and rows[1].get("rejected_kinds", []) == []
    assert json.loads((run / "summary.json").read_text())["rejected"] == {"timeout": 1}


@pytest.mark.parametrize("flags, message", [
    (["--pool", "everything"], "unknown pool 'everything'"),
    (["--strategy", "fedsgd"], "unknown strategy 'fedsgd'"),
    (["--pool", "n70", "--clients-per-round", "9"], r"clients-per-round \(9\) is larger than pool 'n70' \(8 clients\)"),
    (["--strategy", "fedprox", "--mu", "-0.1"], "mu must be a number >= 0, got -0.1"),
    (["--rounds", "0"], "rounds must be an integer >= 1"),
    (["--model", "gru"], "unknown model kind 'gru'"),
    (["--min-replies", "5"], r"min-replies \(5\) is larger than clients-per-round \(4\)"),
    (["--robust", "krum"], "unknown robust 'krum'"),
    (["--max-weight", "0.5"], "max-weight must be -1"),
    (["--dp-noise", "1"], "dp-noise needs dp-clip > 0"),
    (["--faults", "3:1:melt"], "faults: unknown kind 'melt'"),
    (["--client-trainer", "batched", "--faults", "0:1:nan"], "client-trainer = batched .* does not inject faults"),
    pytest.param(["--device", "cuda:0", "--client-trainer", "batched"], "'cuda:0' requested but torch sees no CUDA",
                 marks=pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is here")),
    (["--device", "cuda"], "get no GPU; train on it with federation.client-trainer = batched"),
])
def test_bad_input_is_a_clear_error_before_anything_starts(tiny_sim, tmp_path, capsys, flags, message):
    run = tmp_path / "run"
    assert main(["federate", "--data", str(tiny_sim), "--out", str(run), *flags]) == 2
    import re

    got = capsys.readouterr()
    assert re.search(message, got.err)
    assert "federate:" not in got.out  # refused before the banner
    assert not run.exists()


def _finished_run(run: Path, tiny_sim: Path, rounds: int) -> dict[str, bytes]:
    """A run folder as a federated run that finished ``rounds`` rounds leaves it (its config.json as the
    runner writes it, a server state after ``rounds``, metrics and summary); returns its files' bytes."""
    from ifl_hybrid.federated.preflight import prepare_run_dir

    cfg = federated_config(data_dir=str(tiny_sim), out=str(run), rounds=rounds)
    prepare_run_dir(cfg, resume=False)
    rows = [{"round": r} for r in range(1, rounds + 1)]
    save_state(run, ServerState(rounds, {"w": np.arange(3.0)}, "fingerprint", rows))
    (run / "metrics.csv").write_text("round\n1\n2\n")
    (run / "summary.json").write_text('{"rounds": 2}\n')
    return {p.name: p.read_bytes() for p in run.iterdir()}


def test_a_new_run_over_a_finished_one_is_refused_and_loses_nothing(tiny_sim, tmp_path):
    """Without --resume or --force, a run folder holding a federated run is refused before Ray starts,
    naming both ways on; its state, metrics, summary and config are left as they were."""
    from ifl_hybrid.federated.runner import run_federated

    run = tmp_path / "run"
    before = _finished_run(run, tiny_sim, 2)
    assert STATE_FILE in before
    message = f"{run} already holds a federated run: --resume {run} continues it, --force replaces it"
    with pytest.raises(ConfigError, match=re.escape(message)):
        run_federated(federated_config(data_dir=str(tiny_sim), out=str(run), rounds=3, strategy="fedavg"))
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_resuming_a_run_that_already_ran_its_rounds_is_refused_and_loses_nothing(tiny_sim, tmp_path, capsys):
    """--resume with --rounds no larger than the rounds done is refused (naming the rounds done and what to
    give) before Ray starts and before anything in the run folder is rewritten."""
    from ifl_hybrid.federated.runner import resume_config, run_federated

    run = tmp_path / "run"
    before = _finished_run(run, tiny_sim, 2)
    for rounds in (2, 1):
        with pytest.raises(ConfigError, match=re.escape(f"{run} already ran 2 rounds; give --rounds > 2 to continue")):
            run_federated(resume_config(run, {"rounds": rounds}), resume=True)
    assert main(["federate", "--resume", str(run)]) == 2  # its own 2 rounds: nothing left to run
    assert f"{run} already ran 2 rounds; give --rounds > 2 to continue" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_missing_files_and_unknown_config_keys(tiny_sim, tmp_path, capsys):
    partial = tmp_path / "partial"
    partial.mkdir()
    for f in tiny_sim.iterdir():
        if f.name != "spiral_p60_t70.csv":
            (partial / f.name).symlink_to(f)
    assert main(["federate", "--data", str(partial), "--out", str(tmp_path / "r")]) == 2
    assert "missing spiral_p60_t70.csv needed by the pool" in capsys.readouterr().err
    cfg = _toml(tmp_path / "bad.toml", **{"data-dir": str(tiny_sim), "local-epoch": 3})
    assert main(["federate", "--config", str(cfg), "--out", str(tmp_path / "r")]) == 2
    assert "unknown key 'local-epoch'" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="online-segments must be an integer >= 1"):
        validate(federated_config(data_dir=str(tiny_sim), out=str(tmp_path / "r"), online_segments=0))


def test_client_round_online_growth_and_fedprox(tiny_sim):
    pool = build_pool("all", tiny_sim)
    spec, index = resolve_client({"partition-id": 0, "num-partitions": 18}, "all", str(tiny_sim))
    assert spec == pool.clients[0] and index == 0
    robot, _ = resolve_client({"data-dir": str(tiny_sim), "client-name": "robot1"}, None, None)
    assert robot.name == "robot1" and len(robot.pieces) == 24
    from ifl_hybrid.federated.local import client_split, load_arm_cached
    from ifl_hybrid.models.hybrid import ModelConfig, build_model
    from ifl_hybrid.models.scaling import paper_scaling
    from ifl_hybrid.robot import RobotSpec
    from ifl_hybrid.training import TrainConfig

    task = LocalTask(model=ModelConfig("hybrid", hidden=4).to_dict(),
                     train=TrainConfig(epochs=2, batch_size=64, threads=1).to_dict(), seed=3,
                     federation={**FederationConfig().to_dict(), "validate": False})
    arm = load_arm_cached(RobotSpec.from_dict(task.robot))
    g = {k: v.numpy() for k, v in build_model(ModelConfig("hybrid", hidden=4), paper_scaling(arm), 0)
         .state_dict().items()}
    full = train_round(task, spec, g)
    split = client_split(task, spec)
    assert full.windows == len(split.train) > 0
    assert full.cube.shape == (2, 3) and np.all(full.cube[1] > full.cube[0])
    # online learning: 1 of 4 segments holds the windows inside the first quarter of the rows
    few = train_round(LocalTask(**{**task.__dict__, "segments_used": 1,
                                   "federation": {**task.federation, "online_segments": 4}}), spec, g)
    stop = online_stop(int(split.train.q.shape[0]), 1, 4)
    assert 0 < few.windows < full.windows
    assert few.windows == int(np.sum(split.train.centres + split.train.half < stop))
    assert np.all(few.cube[0] >= full.cube[0] - 1e-12) and np.all(few.cube[1] <= full.cube[1] + 1e-12)
    tiny, rows = grown_windows(split, 1, 10_000)
    assert len(tiny.train) == 1 and rows >= split.train.length
    # FedProx: a large mu keeps the client's weights closer to the global ones
    fedprox = LocalTask(**{**task.__dict__, "federation": {**task.federation, "strategy": "fedprox", "mu": 10.0}})
    assert fedprox.prox_mu == 10.0 and task.prox_mu == 0.0          # the client's mu: from the federation table
    prox = train_round(fedprox, spec, g)

    def dist(a):
        return sum(float(np.sum((a[k] - g[k]) ** 2)) for k in g)

    assert dist(prox.arrays) < dist(full.arrays)


def test_batched_round_equals_each_clients_own_round(tiny_sim):
    """``train_round_batched`` (client-trainer batched): 3 clients of different sizes, hybrid, 2 epochs,
    one with a kept Adam state: every reply (weights, windows, cube, loss, Adam state) equals the client's
    own ``train_round`` to float32 rounding."""
    from ifl_hybrid.federated.local import train_round_batched
    from ifl_hybrid.models.hybrid import ModelConfig, build_model
    from ifl_hybrid.models.scaling import paper_scaling
    from ifl_hybrid.robot import load_arm
    from ifl_hybrid.training import TrainConfig

    pool = build_pool("all", tiny_sim)
    specs = [pool.clients[i] for i in (0, 5, 11)]
    base = LocalTask(model=ModelConfig("hybrid", hidden=4).to_dict(),
                     federation={**FederationConfig().to_dict(), "validate": False},
                     train=TrainConfig(epochs=2, batch_size=128, threads=1).to_dict())
    tasks = [LocalTask(**{**base.__dict__, "seed": 20 + k}) for k in range(3)]
    g = {k: v.numpy() for k, v in build_model(ModelConfig("hybrid", hidden=4), paper_scaling(load_arm("baxter")), 0)
         .state_dict().items()}
    kept = train_round(tasks[1], specs[1], g).optimizer_state
    states = [None, kept, None]
    alone = [train_round(t, s, g, optimizer_state=st) for t, s, st in zip(tasks, specs, states, strict=True)]
    together = train_round_batched(list(zip(tasks, specs, states, strict=True)), g)
    assert len({a.windows for a in alone}) == 3  # different sizes: the smaller ones finish early
    for a, b in zip(alone, together, strict=True):
        assert a.windows == b.windows and np.array_equal(a.cube, b.cube)
        for k in a.arrays:
            np.testing.assert_allclose(b.arrays[k], a.arrays[k], rtol=1e-5, atol=1e-6)
        assert b.metrics["train-loss"] == pytest.approx(a.metrics["train-loss"], rel=1e-5)
        assert a.optimizer_state is not None and b.optimizer_state is not None
        for k in a.optimizer_state:
            np.testing.assert_allclose(b.optimizer_state[k], a.optimizer_state[k], rtol=1e-4, atol=1e-9)


def test_fault_instructions_only_in_simulation_or_with_an_opt_in(tiny_sim, caplog):
    """A deployed robot (data-dir) ignores the server's fault instruction and logs it; a simulated node,
    or a robot whose operator opted in, obeys it (here: NaN in its first array)."""
    from ifl_hybrid.federated.local import faults_allowed
    from ifl_hybrid.models.hybrid import ModelConfig, build_model
    from ifl_hybrid.models.scaling import paper_scaling
    from ifl_hybrid.robot import load_arm
    from ifl_hybrid.training import TrainConfig

    assert faults_allowed({"partition-id": 0, "num-partitions": 18})
    assert not faults_allowed({"data-dir": "/data/robot1"})
    assert not faults_allowed({"data-dir": "/data/robot1", "partition-id": 0})
    assert faults_allowed({"data-dir": "/data/robot1", "allow-fault-injection": "true"})
    spec, _ = resolve_client({"partition-id": 0, "num-partitions": 18}, "all", str(tiny_sim))
    task = LocalTask(model=ModelConfig("brnn", hidden=4).to_dict(), fault="nan",
                     train=TrainConfig(epochs=1, batch_size=512, threads=1).to_dict(),
                     federation={**FederationConfig().to_dict(), "validate": False})
    g = {k: v.numpy() for k, v in build_model(ModelConfig("brnn", hidden=4), paper_scaling(load_arm("baxter")), 0)
         .state_dict().items()}
    with caplog.at_level("WARNING", logger="ifl_hybrid.client"):
        fenced = train_round(task, spec, g)
    assert all(np.isfinite(v).all() for v in fenced.arrays.values())
    assert "ignored the server's fault instruction 'nan'" in caplog.text
    obeyed = train_round(task, spec, g, allow_faults=True)
    assert not np.isfinite(next(iter(obeyed.arrays.values()))).all()


def test_a_simulation_with_fewer_supernodes_than_clients_fails_fast(tiny_sim, tmp_path, monkeypatch):
    """``flwr run .`` with Flower's default federation (2 simulated SuperNodes) and pool all (18 clients):
    refused naming --federation-config, instead of waiting round-timeout for nodes that never come."""
    from ifl_hybrid.federated import server_app
    from ifl_hybrid.federated.coordinator import Coordinator, FederatedRunError

    class TwoNodes:
        def get_node_ids(self):
            return [11, 12]

    monkeypatch.setattr(server_app, "SIMULATED_NODES_WAIT_S", 0.2)
    coord = Coordinator(federated_config(data_dir=str(tiny_sim), out=str(tmp_path / "r")))
    with pytest.raises(FederatedRunError, match=r'has 18 clients but the simulation runs 2 SuperNodes: give flwr run '
                                                r'--federation-config "num-supernodes=18"'):
        server_app.identify_clients(TwoNodes(), coord)  # type: ignore[arg-type]


def test_round_lines_stay_short_with_long_client_names(tiny_sim, tmp_path, capsys):
    from ifl_hybrid.federated.coordinator import Coordinator, short_name

    assert short_name("sin_XYZ_12_5s_T2_5_Tz_5T_r15_ang_vel_torq") == "sin_XYZ_12_5s_T2_5_Tz_5~"
    coord = Coordinator(federated_config(data_dir=str(tiny_sim), out=str(tmp_path / "r")))
    names = [f"sin_XYZ_1{i}_5s_T2_5_Tz_5T_r15_ang_vel_torq" for i in range(4)]
    coord._progress({"round": 3, "clients": names, "weights": [0.25] * 4, "train_loss": 0.0123, "round_s": 1.5,
                     "client_busy_s": 1.2, "client_train_busy_s": 1.0, "test_mean_mae": 0.5})
    line = capsys.readouterr().out.strip()
    assert line.startswith("round 3/10") and len(line) < 250


def test_ray_noise_is_filtered_and_colours_stripped_off_a_terminal():
    from ifl_hybrid.federated.quiet import clean_line

    noise = ("\x1b[33m(raylet)\x1b[0m Task ClientAppActor.terminate failed. There are 1 retries remaining, so the "
             "task will be retried.\n")
    assert clean_line(noise, True) is None
    import io

    from ifl_hybrid.federated.quiet import FilteredStream

    sink = io.StringIO()  # Ray's log monitor prints the same lines through sys.stdout, one print each
    stream = FilteredStream(sink)
    for text in ("\x1b[33m(raylet)\x1b[0m Task ClientAppActor.terminate failed. There are 1 retries", "\n",
                 "round 1/2", "\n"):
        stream.write(text)
    assert sink.getvalue() == "round 1/2\n"
    assert clean_line("[2026-12-15 E 1 2] task_manager.cc:1224: Failed to push error to driver for task 16\n",
                      False) is None
    assert clean_line("\x1b[91mERROR\x1b[0m: round 3: rejected c1\n", True) == "ERROR: round 3: rejected c1\n"
    assert clean_line("\x1b[91mERROR\x1b[0m: x\n", False) == "\x1b[91mERROR\x1b[0m: x\n"


@pytest.mark.slow
def test_ctrl_c_under_a_pipe_whose_reader_died_exits_130_at_once(tiny_sim, tmp_path):
    """`ifl-hybrid federate ... 2>&1 | tee log` and Ctrl-C: the signal ends tee too, so the interrupt
    hint meets a broken pipe; the command must still leave with 130 at once (it used to hang ~90 s)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "ifl_hybrid", "federate", "--data", str(tiny_sim), "--pool", "o70", "--rounds", "50",
           "--clients-per-round", "2", "--out", str(tmp_path / "run"), *TINY]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.stdout is not None
    deadline = time.time() + 120
    while time.time() < deadline:  # wait until a round has run: Ray and the clients are up
        line = proc.stdout.readline().decode()
        if line.startswith("round 1/50"):
            break
    else:
        proc.kill()
        pytest.fail("no round within 120 s")
    t0 = time.time()
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole group ...
    proc.stdout.close()  # ... and ends the pipe's reader (tee) with it
    try:
        rc = proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("federate did not exit within 30 s of Ctrl-C with a broken pipe")
    assert rc == 130 and time.time() - t0 < 30
    assert load_state(tmp_path / "run").round >= 1  # the finished rounds are kept for --resume


@pytest.mark.slow
def test_server_momentum_rounds_equal_the_recursion_by_hand_across_a_resume(tiny_sim, tmp_path):
    """server-lr 0.7, server-momentum 0.5 (FedAvgM): each round's global weights equal w + 0.7 v with
    v = 0.5 v_prev + (FedAvg of the round's replies - w), worked from the saved replies and the initial model;
    round 2 runs after a resume, so the velocity round 1 left must come back from RUN/state.npz."""
    from ifl_hybrid.federated.coordinator import Coordinator

    run = tmp_path / "run"
    cfg = _toml(tmp_path / "run.toml", **{"data-dir": str(tiny_sim), "pool": "all", "strategy": "fedavg",
                                         "rounds": 1, "clients-per-round": 4, "seed": 3, "eval-every": 2,
                                         "server-lr": 0.7, "server-momentum": 0.5})
    assert main(["federate", "--config", str(cfg), "--out", str(run), "--save-replies", *TINY]) == 0
    assert set(load_state(run).velocity) and load_state(run).round == 1
    assert main(["federate", "--resume", str(run), "--rounds", "2"]) == 0
    w = Coordinator(federated_config(data_dir=str(tiny_sim), pool="all", strategy="fedavg", model="hybrid",
                                     hidden=4, seed=3, prior="nominal", linear_stage=False,
                                     out=str(tmp_path / "scratch"))).arrays()
    v: dict[str, np.ndarray] = {}
    for r in (1, 2):
        ups, glob = _load(run / "replies" / f"round_{r:04d}.npz")
        avg = aggregate("fedavg", ups).arrays
        v = {k: 0.5 * v[k] + (avg[k].astype(np.float64) - w[k].astype(np.float64)) if k in v else
             avg[k].astype(np.float64) - w[k].astype(np.float64) for k in w}
        w = {k: (w[k].astype(np.float64) + 0.7 * v[k]).astype(w[k].dtype) for k in w}
        for k in w:
            np.testing.assert_allclose(glob[k], w[k], rtol=1e-6, atol=1e-7)
        plain_gap = max(float(np.abs(avg[k] - glob[k]).max()) for k in w)
        assert plain_gap > 1e-4  # not the plain average
    state = load_state(run)
    assert "weight" in " ".join(state.velocity) and set(state.velocity) <= set(w)  # the trained arrays' velocity
    for k in w:
        np.testing.assert_allclose(state.arrays[k], w[k], rtol=1e-6, atol=1e-7)
    for k in state.velocity:
        np.testing.assert_allclose(state.velocity[k], v[k], rtol=1e-6, atol=1e-7)


@pytest.mark.slow
def test_scaffold_rounds_replayed_by_hand_across_a_resume(tiny_sim, tmp_path):
    """drift-correction scaffold: round 2 (after a resume) of a client equals its training, replayed here,
    from round 1's global weights with the correction c - c_i round 1 left in RUN/state.npz, and differs from
    training without it; the client's c_i after round 2 is the replay's mean gradient; the server's c is the
    FedAvg-weighted mean of the round's clients' c_i; a reply without its control variate is rejected."""
    from ifl_hybrid.federated.coordinator import Coordinator
    from ifl_hybrid.federated.validation import Rejection

    run = tmp_path / "run"
    cfg = _toml(tmp_path / "run.toml", **{"data-dir": str(tiny_sim), "pool": "all", "strategy": "fedavg",
                                         "rounds": 1, "clients-per-round": 4, "seed": 3, "eval-every": 2,
                                         "drift-correction": "scaffold"})
    assert main(["federate", "--config", str(cfg), "--out", str(run), "--save-replies", *TINY]) == 0
    first = load_state(run)
    assert len(first.client_controls) == 4 and set(first.control) == set(next(iter(first.client_controls.values())))
    assert main(["federate", "--resume", str(run), "--rounds", "2"]) == 0
    state = load_state(run)
    flat = dict(data_dir=str(tiny_sim), pool="all", strategy="fedavg", model="hybrid", hidden=4, seed=3,
                prior="nominal", linear_stage=False, local_epochs=1, batch_size=256, validate=False, threads=1,
                clients_per_round=4, drift_correction="scaffold", out=str(tmp_path / "scratch"))
    coord = Coordinator(federated_config(**flat))
    pool = build_pool("all", tiny_sim)
    coord.names = [c.name for c in pool.clients]
    ups2, g2 = _load(run / "replies" / "round_0002.npz")
    g1 = {k: first.arrays[k] for k in g2}  # round 1's global weights, as the state kept them
    controls = {}
    for i, task in coord.plan(2):
        name = coord.names[i]
        own = first.client_controls.get(name, {})
        corr = {k: (c - own[k]) if k in own else c for k, c in first.control.items()}
        replay = train_round(task, pool.clients[i], g1, correction=corr)
        reply = next(u for u in ups2 if u.name == name).arrays
        for k in reply:
            np.testing.assert_allclose(replay.arrays[k], reply[k], rtol=1e-5, atol=1e-7, err_msg=f"{name} {k}")
        assert replay.control is not None
        for k, v in replay.control.items():
            np.testing.assert_allclose(state.client_controls[name][k], v, rtol=1e-5, atol=1e-8)
        plain = train_round(task, pool.clients[i], g1)
        assert plain.control is None
        assert max(float(np.abs(plain.arrays[k] - reply[k]).max()) for k in reply) > 1e-4
        controls[name] = replay.control
    w = np.array([u.windows for u in sorted(ups2, key=lambda u: u.index)], float)
    names = [u.name for u in sorted(ups2, key=lambda u: u.index)]
    for k, v in state.control.items():
        mean = sum(wi / w.sum() * controls[n][k].astype(np.float64) for wi, n in zip(w, names, strict=True))
        np.testing.assert_allclose(v, mean, rtol=1e-5, atol=1e-8)
    coord.state = state
    u = next(iter(ups2))
    good, bad = coord.check([ClientUpdate(u.name, u.index, g2, u.windows, u.cube, {}, None)])
    assert not good and isinstance(bad[0], Rejection) and "control variate" in bad[0].reason


@pytest.mark.slow
def test_persistent_optimizer_state_global_validation_and_regime(tiny_sim, tmp_path):
    """optimizer-state persistent: a client's round-2
    reply equals training from the round-1 global weights with the Adam state of its own round 1 (and
    differs from a fresh Adam); the global validation MAE in metrics.csv equals the clients' validation
    blocks scored in-process; the regime counts the steps."""
    from ifl_hybrid.federated.coordinator import Coordinator
    from ifl_hybrid.federated.local import validate_global
    from ifl_hybrid.federated.runner import run_federated

    cfg = federated_config(data_dir=str(tiny_sim), pool="scal4", strategy="fedavg", model="hybrid", hidden=4, rounds=2,
                           local_epochs=1, batch_size=256, validate=False, client_cpus=1, threads=1, seed=5,
                           eval_every=1, clients_per_round=4, out=str(tmp_path / "run"), save_replies=True,
                           optimizer_state="persistent", prior="nominal", linear_stage=False)
    summary = run_federated(cfg)
    coord = Coordinator(cfg)
    pool = build_pool("scal4", tiny_sim)
    coord.names = [c.name for c in pool.clients]
    ups1, g1 = _load(tmp_path / "run" / "replies" / "round_0001.npz")
    ups2, g2 = _load(tmp_path / "run" / "replies" / "round_0002.npz")
    (i, t1), (_, t2) = coord.plan(1)[0], next(p for p in coord.plan(2) if p[0] == coord.plan(1)[0][0])
    spec = pool.clients[i]
    first = train_round(t1, spec, coord.arrays())
    reply1 = next(u for u in ups1 if u.index == i).arrays
    for k in reply1:
        np.testing.assert_allclose(first.arrays[k], reply1[k], rtol=1e-5, atol=1e-7)
    carried = train_round(t2, spec, g1, optimizer_state=first.optimizer_state)
    fresh = train_round(t2, spec, g1)
    reply2 = next(u for u in ups2 if u.index == i).arrays
    for k in reply2:
        np.testing.assert_allclose(carried.arrays[k], reply2[k], rtol=1e-5, atol=1e-7)
    assert max(float(np.abs(fresh.arrays[k] - reply2[k]).max()) for k in reply2) > 1e-4
    # global validation: the final global model on every client's validation block, window-weighted
    per = [validate_global(coord.base_task(), c, g2) for c in pool.clients]
    expected = sum(m * n for m, n in per) / sum(n for _, n in per)
    rows = load_state(tmp_path / "run").rows
    assert rows[-1]["global_val_mae"] == pytest.approx(expected, rel=1e-5)
    assert rows[-1]["global_val_clients"] == "4/4" and all(r["global_val_mae"] for r in rows)
    assert (tmp_path / "run" / "learning_curve.png").stat().st_size > 1000
    assert [p["round"] for p in summary["learning_curve"]] == [1, 2]
    steps = [int(np.ceil(w / 256)) for r in rows for w in r["windows"]]
    assert summary["regime"]["local_steps_per_round"] == pytest.approx(np.mean(steps))
    assert summary["regime"]["global_steps"] == pytest.approx(2 * np.mean(steps))
    assert summary["regime"]["passes_per_sample"] == pytest.approx(2.0)  # every client, both rounds, 1 epoch


def test_ray_address_joins_a_running_cluster_instead_of_starting_ray(tmp_path):
    """``ray-address``: Ray's init arguments name the cluster and no CPU count (Ray refuses one when
    joining); each client still asks for ``client-cpus``; it is a run setting (not in the fingerprint)."""
    from ifl_hybrid.federated.runner import backend_config

    base = {"data_dir": str(tmp_path), "pool": "scal4", "out": str(tmp_path / "r"), "client_cpus": 3, "ray_cpus": 2}
    here, there = federated_config(**base), federated_config(**base, ray_address="10.0.0.5:6379")
    assert backend_config(here)["init_args"]["num_cpus"] == 2 and "address" not in backend_config(here)["init_args"]
    init = backend_config(there)["init_args"]
    assert init["address"] == "10.0.0.5:6379" and "num_cpus" not in init
    assert backend_config(here)["client_resources"]["num_cpus"] == 2  # capped at ray-cpus here
    assert backend_config(there)["client_resources"]["num_cpus"] == 3  # the cluster's machines decide
    assert here.weights_config() == there.weights_config()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ray_cpus(ray: str, address: str) -> float:
    """The CPUs the cluster at ``address`` reports (``ray status``), 0 while it does not answer."""
    import re
    import subprocess

    try:
        out = subprocess.run([ray, "status", f"--address={address}"], capture_output=True, text=True, timeout=60).stdout
    except subprocess.TimeoutExpired:
        return 0.0
    found = re.search(r"/([\d.]+) CPU", out)
    return float(found.group(1)) if found else 0.0


@pytest.mark.slow
def test_loopback_ray_cluster_of_two_nodes_runs_sequential_and_batched_clients_alike(tiny_sim, tmp_path, monkeypatch):
    """``ray-address``: a real two-node Ray cluster on loopback (``ray start --head`` plus a second
    ``ray start --address``, each 1 CPU, node address 127.0.0.1 so that Ray does not swap in the
    machine's outward address), and two 2-round runs on it in one simulation: the clients on the
    cluster's actors (client-trainer sequential) and in the server process (batched). Both complete,
    and their final global weights agree to float32 rounding. The cluster is stopped by its process
    groups (never ``ray stop``, which would stop every Ray on the machine)."""
    import os
    import signal
    import subprocess
    import sys
    import tempfile
    import time

    from ifl_hybrid.federated.runner import run_federated_batch

    ray = str(Path(sys.executable).parent / "ray")
    port = _free_port()
    address = f"127.0.0.1:{port}"
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths must stay < 108 characters
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0"}
    node = ["--block", "--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats", f"--temp-dir={temp}"]
    procs: list[subprocess.Popen] = []
    log = (tmp_path / "ray.log").open("w")

    def start(*args: str) -> None:
        procs.append(subprocess.Popen([ray, "start", *args, *node], start_new_session=True, env=env, stdout=log,
                                      stderr=subprocess.STDOUT))

    try:
        start("--head", f"--port={port}", "--include-dashboard=false")
        deadline = time.time() + 120
        while _ray_cpus(ray, address) < 1:
            assert time.time() < deadline and procs[0].poll() is None, (tmp_path / "ray.log").read_text()[-3000:]
            time.sleep(1)
        start(f"--address={address}")
        while _ray_cpus(ray, address) < 2:
            assert time.time() < deadline and procs[1].poll() is None, (tmp_path / "ray.log").read_text()[-3000:]
            time.sleep(1)
        monkeypatch.setenv("RAY_ADDRESS", address)
        base = {"data_dir": str(tiny_sim), "pool": "scal4", "strategy": "fedavg", "model": "hybrid", "hidden": 4,
                "rounds": 2, "local_epochs": 1, "batch_size": 256, "validate": False, "client_cpus": 1, "threads": 1,
                "seed": 3, "eval_every": 2, "clients_per_round": 2, "ray_address": address}
        cfgs = [federated_config(**base, client_trainer=t, out=str(tmp_path / t)) for t in ("sequential", "batched")]
        results = run_federated_batch([(c, False) for c in cfgs])
        assert all(isinstance(r, dict) and r["rounds"] == 2 for r in results), results
        a, b = load_state(tmp_path / "sequential"), load_state(tmp_path / "batched")
        assert [r["clients"] for r in a.rows] == [r["clients"] for r in b.rows]
        for k in a.arrays:
            np.testing.assert_allclose(b.arrays[k], a.arrays[k], rtol=1e-5, atol=1e-6)
        assert _ray_cpus(ray, address) == 2  # both nodes still in the cluster
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)
        log.close()
        shutil.rmtree(temp, ignore_errors=True)


def test_a_resumed_deployment_keeps_its_clients_and_goes_on_without_a_lost_one(tmp_path, capsys):
    # the first start records the clients in order (RUN/clients.json); a resume maps the nodes that answer onto
    # them, a robot with no node is None (absent from the rounds that sample it), a stranger is refused
    from ifl_hybrid.federated.coordinator import Coordinator, FederatedRunError

    cfg = federated_config(data_dir="", test_files=["t.csv"], out=str(tmp_path / "run"), expected_clients=3,
                           clients_per_round=2, prior="nominal", model="brnn", hidden=4)
    first = Coordinator(cfg)
    assert first.known_clients() is None
    assert first.order_clients([(-1, "robot-c", 13), (-1, "robot-a", 11), (-1, "robot-b", 12)]) == [11, 12, 13]
    assert json.loads((tmp_path / "run" / "clients.json").read_text()) == {"clients": ["robot-a", "robot-b",
                                                                                       "robot-c"]}
    first.resumed_at = 4  # what Coordinator(cfg, resume=True) sets from RUN/state.npz
    assert first.known_clients() == ["robot-a", "robot-b", "robot-c"]
    assert first.order_clients([(-1, "robot-c", 23), (-1, "robot-a", 21)]) == [21, None, 23]
    assert first.names == ["robot-a", "robot-b", "robot-c"]  # the sampling sees the same clients
    assert "resumed without robot-b" in capsys.readouterr().out
    assert "resumed without robot-b" in (tmp_path / "run" / "server.log").read_text()
    with pytest.raises(FederatedRunError, match="robot-x joined the resumed run, whose clients are robot-a"):
        first.order_clients([(-1, "robot-x", 31), (-1, "robot-a", 21)])
