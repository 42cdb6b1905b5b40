"""`ifl-hybrid train` and `ifl-hybrid evaluate` on slices of the real Baxter recordings."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np
import pytest
import torch

from ifl_hybrid.cli import main
from ifl_hybrid.data import load_trajectory, write_paper_file


@pytest.fixture(scope="module")
def small_data(valencia_slice, tmp_path_factory):
    """Two 400-sample slices of real recordings (the first rows of two files of the slice in tests/data),
    and one file shorter than a window."""
    root = tmp_path_factory.mktemp("data")
    train = root / "train"
    train.mkdir()
    for name in ("Random_ang_vel_torq.csv", "sin_XYZ_8s_T2_Tz_4T_r10_ang_vel_torq.csv"):
        t = load_trajectory(valencia_slice / name)
        write_paper_file(train / name, t.slice(0, 400))
    short = root / "short.csv"
    write_paper_file(short, load_trajectory(valencia_slice / "Random_ang_vel_torq.csv").slice(0, 20))
    return train, short


def _train(args, capsys):
    code = main(["train", *args, "--threads", "1", "--no-progress"])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_train_then_evaluate_matches_the_baseline_json(small_data, tmp_path, capsys):
    train, _ = small_data
    run = tmp_path / "run"
    code, out, _ = _train(["--data", str(train), "--epochs", "2", "--seed", "3", "--patience", "0",
                           "--out", str(run), "--batch-size", "256"], capsys)
    assert code == 0, out
    # the defaults: an ensemble of 3 hybrids with their linear stage on the identified rigid-body prior; two
    # files are too few to hold one out, so each keeps a validation block
    assert "member seed 3: validation blocks" in out and "member seed 5: validation blocks" in out
    assert "hybrid member 1 (seed 3) MAE" in out and "hybrid member 3 (seed 5) MAE" in out
    metrics = json.loads((run / "metrics.json").read_text())
    assert [len(m["validation"]["mae"]) for m in metrics["train"]["members"]] == [7, 7, 7]
    assert len(metrics["train"]["history"]) == 2 and set(metrics["validation"]["blocks"]) == {
        "Random_ang_vel_torq", "sin_XYZ_8s_T2_Tz_4T_r10_ang_vel_torq"}
    config = json.loads((run / "config.json").read_text())
    assert config["model"]["kind"] == "hybrid" and config["train"]["seed"] == 3
    assert config["model"]["linear_stage"] and config["prior"]["config"]["kind"] == "identified-rbd"
    assert config["model"]["ensemble"] == 3
    assert config["robot"]["robot"] == "baxter" and config["data"]["rate_hz"] == 100.0

    files = sorted(str(p) for p in train.iterdir())
    ev = tmp_path / "eval.json"
    assert main(["evaluate", str(run), *files, "--out", str(ev)]) == 0
    printed = capsys.readouterr().out
    assert "hybrid MAE" in printed and "mean/pooled" in printed
    res = json.loads(ev.read_text())
    assert set(res["models"]) == {"hybrid", "identified-rbd"} and res["files"] == files
    assert res["samples"] == 2 * (400 - 24) and res["provenance"]["version"]

    base = tmp_path / "base.json"
    assert main(["baseline", *files, "--out", str(base)]) == 0
    capsys.readouterr()
    bres = json.loads(base.read_text())
    for rep in res["models"].values():
        assert set(rep) == set(bres["models"]["prior"])
        assert set(rep["mae"]) == set(bres["models"]["prior"]["mae"])


def test_brnn_run_is_seeded(small_data, tmp_path, capsys):
    train, _ = small_data
    for name in ("a", "b"):
        code, out, _ = _train(["--data", str(train), "--model", "brnn", "--epochs", "1", "--seed", "1",
                               "--out", str(tmp_path / name), "--batch-size", "512"], capsys)
        assert code == 0, out
    assert (tmp_path / "a" / "model.pt").read_bytes() == (tmp_path / "b" / "model.pt").read_bytes()


@pytest.mark.parametrize("extra,message", [
    (["--lr", "0"], "learning rate must be > 0, got 0.0"),
    (["--window", "24"], "data.window (window length) must be an odd integer"),
    (["--device", "tpu"], "device must be auto, cpu or cuda"),
    (["--epochs", "0"], "--epochs must be >= 1 (an untrained checkpoint is of no use), got 0"),
    (["--prior", "identifed"], "prior.kind: unknown prior 'identifed'"),
    (["--ddq", "savgol:2"], "--ddq"),
])
def test_bad_settings_exit_2_with_one_line(small_data, tmp_path, capsys, extra, message):
    train, _ = small_data
    code, _, err = _train(["--data", str(train), "--epochs", "1", "--out", str(tmp_path / "r"), *extra], capsys)
    assert code == 2
    assert err.strip().startswith("error: ") and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_short_file_and_missing_checkpoint_are_clear_errors(small_data, tmp_path, capsys):
    _, short = small_data
    code, _, err = _train(["--data", str(short), "--epochs", "1", "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "short.csv: 20 rows is fewer than the 21-sample derivative window at 100 Hz" in err
    code, _, err = _train(["--data", str(short), "--epochs", "1", "--model", "brnn", "--prior", "nominal", "--out",
                           str(tmp_path / "r")], capsys)  # no prior to fit, no accelerations: the window is too long
    assert code == 2 and "short: 20 samples at 100 Hz, fewer than one 25-sample window" in err
    assert main(["evaluate", str(tmp_path / "nothing"), str(short)]) == 2
    assert "no such checkpoint folder" in capsys.readouterr().err


def test_train_on_a_log_at_200_04_hz_resamples_and_says_so(known_motion, tmp_path, capsys):
    """A named-column CSV with a jittered time column at 200.04 Hz (20 s: its clock drifts 4 ms against
    the 100 Hz grid), and a 500 Hz one (every 5th row, the paper's protocol: no line)."""
    t = known_motion.stamps(200.04, 20.0, 0.2e-3, seed=1)
    log = known_motion.write_csv(tmp_path / "log.csv", t)
    exact = known_motion.write_csv(tmp_path / "exact.csv", np.arange(2000) / 500.0)
    code, out, err = _train(["--data", str(log), str(exact), "--model", "hybrid", "--epochs", "1",
                             "--batch-size", "512", "--out", str(tmp_path / "run")], capsys)
    assert code == 0, err
    lines = [ln for ln in out.splitlines() if "resampled" in ln]
    assert len(lines) == 1, out
    assert re.fullmatch(rf"{re.escape(str(log))}: resampled from 200\.0\d* Hz to 100 Hz \(anti-aliased at 40 Hz\)",
                        lines[0]), lines[0]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["validation"]["blocks"].keys() == {"log", "exact"}


def test_score_files_are_scored_each_epoch_and_change_nothing(small_data):
    """``train_on_files(score_files=...)``: each epoch's record carries the scored files' MAE, the last one
    equal to evaluating the final model on those files, and the training is the same as without them."""
    from ifl_hybrid.centralised import train_on_files
    from ifl_hybrid.config import RunConfig
    from ifl_hybrid.data.windows import file_windows
    from ifl_hybrid.training import evaluate

    train, _ = small_data
    files = sorted(train.iterdir())
    cfg = RunConfig.from_mapping({"train": {"epochs": 2, "patience": 0, "threads": 1, "batch_size": 256}}, "t")
    plain = train_on_files(cfg, files[:1], progress=False)
    scored = train_on_files(cfg, files[:1], progress=False, score_files=files[1:])
    assert [h["val_mean_mae"] for h in scored.result.history] == [h["val_mean_mae"] for h in plain.result.history]
    assert all("score_mean_mae" in h for h in scored.result.history)
    ws = file_windows(files[1:], scored.arm, cfg.data, scored.model.reference_prior(scored.arm))
    final = evaluate(scored.model, ws)["mean_mae"]
    assert scored.result.history[-1]["score_mean_mae"] == pytest.approx(final, rel=1e-12)
    for name, w in plain.model.state_dict().items():
        assert torch.equal(w, scored.model.state_dict()[name]), name


def test_refit_trains_a_fresh_model_on_every_window_for_the_best_epoch_count(small_data):
    """``train.refit``: after early stopping, the model is a fresh one trained on all the windows (the
    validation blocks too) for the best epoch's count; it equals a plain run with no validation block
    (``val-fraction`` 0) for that many epochs, a path that never calls the refit."""
    from ifl_hybrid.centralised import train_on_files
    from ifl_hybrid.config import RunConfig

    train, _ = small_data
    files = sorted(train.iterdir())
    train_table: dict[str, Any] = {"epochs": 6, "patience": 3, "threads": 1, "batch_size": 128, "lr": 3e-3}
    table: dict[str, Any] = {"prior": {"kind": "nominal"}}  # the hybrid and its stage; no prior to identify
    run = train_on_files(RunConfig.from_mapping({**table, "train": {**train_table, "refit": True}}, "t"), files,
                         progress=False)
    res = run.result
    assert res.best_epoch >= 1, "the first fit never improved: the refit trains nothing"
    assert res.epochs == res.best_epoch + 3 or res.epochs == 6  # the first fit's record: it stopped early
    assert res.refit is not None and res.refit["epochs"] == res.best_epoch
    assert res.refit["train_windows"] > len(run.split.train)
    by_hand = RunConfig.from_mapping({**table, "train": {**train_table, "epochs": res.best_epoch, "patience": 0},
                                      "data": {"val_fraction": 0.0}}, "t")
    plain = train_on_files(by_hand, files, progress=False)
    assert len(plain.split.train) == res.refit["train_windows"]
    for name, w in plain.model.state_dict().items():
        assert torch.equal(w, run.model.state_dict()[name]), name
    no_stop = RunConfig.from_mapping({**table, "train": {**train_table, "epochs": 1, "patience": 0, "refit": True}},
                                     "t")  # no early stopping: nothing to refit for, said
    with pytest.warns(UserWarning, match=r"train\.refit needs early stopping"):
        assert train_on_files(no_stop, files[:1], progress=False).result.refit is None


def test_ensemble_is_the_mean_of_its_members_trained_apart(small_data, tmp_path, capsys):
    """``model.ensemble`` K: the model's torque equals the mean of K single-network runs at seeds seed ..
    seed + K - 1, each trained by hand as its own run (measured: 1.9e-6 N m, float32 networks, on torques
    up to 26 N m); its checkpoint reloads and evaluates to the same; a federated run refuses it."""
    from ifl_hybrid.centralised import train_on_files
    from ifl_hybrid.checkpoint import load_checkpoint
    from ifl_hybrid.config import RunConfig
    from ifl_hybrid.data.windows import file_windows
    from ifl_hybrid.errors import ConfigError

    train, _ = small_data
    files = sorted(train.iterdir())
    tables: dict[str, Any] = {"train": {"epochs": 3, "patience": 2, "threads": 1, "batch_size": 128, "lr": 3e-3,
                                        "seed": 4}}
    run = train_on_files(RunConfig.from_mapping({**tables, "model": {"ensemble": 2}}, "t"), files, progress=False)
    assert run.model.config.ensemble == 2 and run.model.net.hidden == 2 * run.model.config.hidden
    assert run.result.members is not None and [m["seed"] for m in run.result.members] == [4, 5]
    ws = file_windows(files, run.arm, RunConfig.from_mapping(tables, "t").data, run.model.reference_prior(run.arm))
    singles = []
    for seed, member in zip((4, 5), run.result.members, strict=True):
        one = train_on_files(RunConfig.from_mapping({"train": {**tables["train"], "seed": seed}}, "t"), files,
                             progress=False)
        assert one.result.best_epoch == member["best_epoch"] and one.result.validation == member["validation"]
        singles.append(one.model.predict(ws).torque)
    assert not np.allclose(singles[0], singles[1], atol=1e-3), "the members are not independent"
    ens = run.model.predict(ws).torque
    assert np.abs(ens - np.mean(singles, 0)).max() < 2e-5
    assert np.abs(ens - singles[0]).max() > 1e-3

    out = tmp_path / "ens"
    code, printed, _ = _train(["--data", str(train), "--epochs", "2", "--seed", "4", "--ensemble", "2",
                               "--batch-size", "128", "--out", str(out)], capsys)
    assert code == 0, printed
    assert "member seed 4" in printed and "member seed 5" in printed and "the average of the 2 members" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert [m["seed"] for m in metrics["train"]["members"]] == [4, 5]
    assert set(metrics["validation"]["models"]) == {"hybrid member 1 (seed 4)", "hybrid member 2 (seed 5)"}
    ckpt = load_checkpoint(out)
    assert ckpt.model.config.ensemble == 2 and ckpt.model.net.hidden == 128
    with pytest.raises(ConfigError, match=r"ensemble = 2 in a federated run"):
        RunConfig.from_mapping({"model": {"ensemble": 2}}, "t", federated=True)
    with pytest.raises(ConfigError, match=r"model\.ensemble"):
        RunConfig.from_mapping({"model": {"ensemble": 0}}, "t")
