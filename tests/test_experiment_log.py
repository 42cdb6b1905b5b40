"""MLflow experiment tracking (``--tracking-uri``): tiny real runs logged to a real SQLite store and read
back with ``MlflowClient``: params, metric histories, artifacts, provenance tags, a study's parent and
children; and how a federated round's row becomes metrics."""

from __future__ import annotations

import csv
import json
import sys

import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.data import load_trajectory, write_paper_file
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.experiment_log import Tracking, resolve, round_metrics, start_run

mlflow_tracking = pytest.importorskip("mlflow.tracking")


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> str:
    """One SQLite store for the module (creating its tables takes seconds)."""
    return f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"


def _runs(uri: str, experiment: str) -> list:
    client = mlflow_tracking.MlflowClient(uri)
    exp = client.get_experiment_by_name(experiment)
    assert exp is not None, f"no experiment {experiment!r} in {uri}"
    return client.search_runs([exp.experiment_id])


def _artifacts(client, run_id: str, path: str | None = None) -> set[str]:
    out: set[str] = set()
    for f in client.list_artifacts(run_id, path):
        out |= _artifacts(client, run_id, f.path) if f.is_dir else {f.path}
    return out


def test_train_run_is_logged_with_config_epochs_and_checkpoint(store, valencia_slice, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "train")
    data = tmp_path / "data"
    data.mkdir()
    for name in ("Random_ang_vel_torq.csv", "sin_XYZ_8s_T2_Tz_4T_r10_ang_vel_torq.csv"):
        write_paper_file(data / name, load_trajectory(valencia_slice / name).slice(0, 400))
    out = tmp_path / "hyb"
    assert main(["train", "--data", str(data), "--model", "hybrid", "--hidden", "4", "--epochs", "3", "--seed", "2",
                 "--ensemble", "1", "--threads", "1", "--no-progress", "--out", str(out), "--tracking-uri", store]) == 0
    capsys.readouterr()
    (run,) = _runs(store, "train")
    client = mlflow_tracking.MlflowClient(store)
    params = run.data.params
    saved = json.loads((out / "config.json").read_text())
    provenance = json.loads((out / "provenance.json").read_text())
    assert params["train.epochs"] == "3" and params["train.seed"] == "2" and params["model.hidden"] == "4"
    assert params["model.kind"] == "hybrid" and params["data.window"] == str(saved["data"]["window"])
    assert "federation.rounds" not in params  # a centralised run has no [federation] table
    loss = client.get_metric_history(run.info.run_id, "train_loss")
    val = client.get_metric_history(run.info.run_id, "val_mean_mae")
    assert [m.step for m in loss] == [1, 2, 3] and len(val) == 3
    metrics = json.loads((out / "metrics.json").read_text())
    history = metrics["train"]["history"]
    assert [m.value for m in sorted(loss, key=lambda m: m.step)] == pytest.approx([h["train_loss"] for h in history])
    report = metrics["validation"]["models"]["hybrid"]
    assert run.data.metrics["val.mean_mae"] == pytest.approx(report["mean_mae"])
    assert run.data.metrics["val_prior.mean_mae"] > 0  # the hybrid's prior on the same blocks
    assert {"checkpoint/model.pt", "checkpoint/config.json"} <= _artifacts(client, run.info.run_id)
    tags = run.data.tags
    assert tags["mlflow.runName"] == "hyb" and tags["ifl_hybrid.kind"] == "train"
    assert tags["ifl_hybrid.git_commit"] == str(provenance["git_commit"])
    assert tags["ifl_hybrid.version"] == provenance["version"]
    assert run.info.status == "FINISHED"
    # an ensemble (train's default): each member's curve and validation figures under its own name
    ens = tmp_path / "ens"
    assert main(["train", "--data", str(data), "--model", "hybrid", "--hidden", "4", "--epochs", "2", "--seed", "2",
                 "--ensemble", "2", "--threads", "1", "--no-progress", "--out", str(ens), "--tracking-uri", store]) == 0
    capsys.readouterr()
    (run,) = [r for r in _runs(store, "train") if r.data.tags["mlflow.runName"] == "ens"]
    for k in (1, 2):
        assert [m.step for m in client.get_metric_history(run.info.run_id, f"member{k}.train_loss")] == [1, 2]
        assert run.data.metrics[f"member{k}.val.mean_mae"] > 0
    assert "train_loss" not in run.data.metrics


STUDY = """
title = "tracked"
dataset = { kind = "sim", arm = "left", seed = 0 }
defaults = { hidden = 4, batch-size = 256, clients-per-round = 2, threads = 1, client-cpus = 1 }
profiles.quick = { seeds = 1, rounds = 2, central-epochs = 2, eval-every = 1, validate = false, local-epochs = 1 }
matrix = { name = "{pool}/{method}/{model}", pool = ["o70"], method = ["centralised", "fedavg"], model = ["hybrid"] }
"""


@pytest.mark.slow
def test_study_is_a_parent_run_with_one_child_per_variant_and_seed(store, tiny_study_cache, tmp_path, monkeypatch,
                                                                    capsys):
    monkeypatch.setenv("IFL_HYBRID_STUDY_CACHE", str(tiny_study_cache))
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "study")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", store)  # the environment variable alone turns tracking on
    folder = tmp_path / "tracked"
    folder.mkdir()
    (folder / "study.toml").write_text(STUDY)
    assert main(["study", "run", str(folder)]) == 0
    capsys.readouterr()
    runs = {r.data.tags["mlflow.runName"]: r for r in _runs(store, "study")}
    assert set(runs) == {"tracked (quick)", "o70/centralised/hybrid/seed0", "o70/fedavg/hybrid/seed0"}
    parent = runs.pop("tracked (quick)")
    assert "mlflow.parentRunId" not in parent.data.tags and parent.data.params["seeds"] == "1"
    assert all(r.data.tags["mlflow.parentRunId"] == parent.info.run_id for r in runs.values())
    client = mlflow_tracking.MlflowClient(store)
    assert {"report/report.md", "report/results.csv"} <= _artifacts(client, parent.info.run_id)
    results = folder / "results" / "quick" / "runs"
    # the centralised child: its epochs and its test figure, as result.json has them
    central = runs["o70/centralised/hybrid/seed0"]
    assert len(client.get_metric_history(central.info.run_id, "train_loss")) == 2
    result = json.loads((results / "o70/centralised/hybrid/seed0/result.json").read_text())
    assert central.data.metrics["test.mean_mae"] == pytest.approx(result["test"]["mean_mae"])
    assert "model/model.pt" in _artifacts(client, central.info.run_id)
    # the federated child, logged from the ServerApp: one step per round of metrics.csv
    fed = runs["o70/fedavg/hybrid/seed0"]
    run_dir = results / "o70/fedavg/hybrid/seed0"
    rows = (run_dir / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 2
    assert fed.data.params["federation.strategy"] == "fedavg" and fed.data.params["federation.rounds"] == "2"
    for key in ("train_loss", "test_mean_mae", "round_s", "rejected"):
        assert [m.step for m in client.get_metric_history(fed.info.run_id, key)] == [1, 2], key
    logged: dict[int, dict[str, float]] = {}  # round -> client -> weight, from the per-client histories
    for key in [k for k in fed.data.metrics if k.startswith("weights.")]:
        for m in client.get_metric_history(fed.info.run_id, key):
            logged.setdefault(m.step, {})[key.removeprefix("weights.")] = m.value
    for row in csv.DictReader(rows):  # as metrics.csv has them: the round's 2 sampled clients and their weights
        want = dict(zip(row["clients"].split(";"), map(float, row["weights"].split(";")), strict=True))
        assert logged[int(row["round"])] == pytest.approx(want, rel=1e-5) and len(want) == 2  # the CSV: 6 digits
    summary = json.loads((run_dir / "summary.json").read_text())
    assert fed.data.metrics["test.mean_mae"] == pytest.approx(summary["test"]["mean_mae"])
    assert {"metrics.csv", "summary.json", "config.json", "model/model.pt"} <= _artifacts(client, fed.info.run_id)
    assert (run_dir / "mlflow_run_id").read_text() == fed.info.run_id
    assert all(r.info.status == "FINISHED" for r in [parent, *runs.values()])


def test_a_round_row_becomes_metrics_per_column_and_client():
    row = {"round": 4, "clients": ["a", "b/c"], "weights": [0.25, 0.75], "windows": [10, 30], "train_loss": 0.5,
           "val_mean_mae": None, "test_mean_mae": 0.4, "skipped": 0, "valid": 2, "new_column": 7.0,
           "update_norms": [1.0, 2.0], "segments": None, "rejected": ["d:nan", "e:timeout", "f:nan"],
           "rejected_kinds": ["nan=2", "timeout=1"], "rejections": ["d: nan in arrays"]}
    assert round_metrics(row) == {
        "weights.a": 0.25, "weights.b/c": 0.75, "windows.a": 10.0, "windows.b/c": 30.0, "train_loss": 0.5,
        "test_mean_mae": 0.4, "skipped": 0.0, "valid": 2.0, "new_column": 7.0, "update_norms.a": 1.0,
        "update_norms.b/c": 2.0, "rejected": 3.0, "rejected.nan": 2.0, "rejected.timeout": 1.0, "rejected.d": 1.0,
        "rejected.e": 1.0, "rejected.f": 1.0}


def test_without_mlflow_the_flag_names_the_extra(tmp_path, monkeypatch):
    for name in [m for m in sys.modules if m == "mlflow" or m.startswith("mlflow.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "mlflow", None)  # what an environment without the package imports
    with pytest.raises(ConfigError, match=r"pip install 'ifl-hybrid\[tracking\]'"):
        resolve(f"sqlite:///{tmp_path / 'mlflow.db'}")  # when the flag is read, before anything runs
    with pytest.raises(ConfigError, match=r"pip install 'ifl-hybrid\[tracking\]'"):
        start_run(Tracking(f"sqlite:///{tmp_path / 'mlflow.db'}"), "run", kind="train")
    assert not (tmp_path / "mlflow.db").exists()


def test_tracking_is_off_without_flag_or_variable_and_relative_stores_are_made_absolute(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.delenv("MLFLOW_EXPERIMENT_NAME", raising=False)
    assert resolve(None) is None and not start_run(None, "run", kind="train").active
    monkeypatch.chdir(tmp_path)
    assert resolve("sqlite:///mlflow.db") == Tracking(f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "sqlite:///sub/m.db")
    assert resolve(None) == Tracking(f"sqlite:///{tmp_path / 'sub' / 'm.db'}")
    assert resolve("http://localhost:5000") == Tracking("http://localhost:5000")
