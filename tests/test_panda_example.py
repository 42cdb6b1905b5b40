"""docs/examples/panda.md end to end on a tiny profile: the Panda's simulated dataset, the baseline,
a hybrid, a federated run and CasADi tracking, through the same commands as the doc."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.robot import RobotSpec
from ifl_hybrid.sim import SimConfig, generate_dataset

WORKSPACES = ("p15_t70", "p60_t70")      # the o70 pool's two centres
TINY = {"random": {"duration_s": 4.0}, "spiral": {"segment_s": 0.5}, "square": {"duration_s": 3.0},
        "circle": {"duration_s": 2.0}}


@pytest.mark.slow
def test_panda_example_end_to_end(panda_spec: RobotSpec, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec, urdf, joints = panda_spec, str(panda_spec.urdf), panda_spec.joints or ()
    arm = ["--urdf", urdf, "--joints", ",".join(joints), "--tip", "panda_hand"]
    data = tmp_path / "panda-data"
    cfg = SimConfig(seed=0, robot=spec, workspaces=WORKSPACES, motion_params=TINY)
    manifest = json.loads(generate_dataset(data, config=cfg, progress=False).read_text())
    assert manifest["robot"]["urdf"] == urdf and manifest["joints"] == list(joints)
    assert "s1" not in json.dumps(manifest["config"]["plant"]) and "Gaz" in json.dumps(manifest["config"]["plant"])
    names = sorted(f["file"] for f in manifest["files"])
    assert names == sorted(f"{m}_{w}.csv" for m in ("random", "spiral", "square", "circle") for w in WORKSPACES)
    for f in manifest["files"]:
        assert (data / (f["file"] + ".cube")).is_file()
        assert f["rms_tracking_error_mm"] < 3.0 and sum(f["saturated_ticks"]) == 0
    traj = load_trajectory(data / "random_p15_t70.csv")
    assert traj.joint_names == joints and traj.rate_hz == pytest.approx(500.0)
    # the same seed gives the same files (also from a subset); held-out files: other random paths (seed 1)
    again = tmp_path / "again"
    generate_dataset(again, config=SimConfig(seed=0, robot=spec, workspaces=("p15_t70",), motions=("circle",),
                                             motion_params=TINY), progress=False)
    assert (again / "circle_p15_t70.csv").read_bytes() == (data / "circle_p15_t70.csv").read_bytes()
    held = tmp_path / "held-out"
    generate_dataset(held, config=SimConfig(seed=1, robot=spec, workspaces=WORKSPACES, motions=("random",),
                                            motion_params=TINY), progress=False)
    held_out = [str(held / f"random_{w}.csv") for w in WORKSPACES]

    train = [str(data / f"{m}_{w}.csv") for m in ("random", "spiral") for w in WORKSPACES]
    test = [str(data / f"{m}_{w}.csv") for m in ("square", "circle") for w in WORKSPACES]
    base = tmp_path / "baseline.json"
    assert main(["baseline", *arm, *test, "--fit-on", *train, "--out", str(base)]) == 0
    models = json.loads(base.read_text())["models"]
    prior_mae = models["prior"]["mean_mae"]
    assert 0.05 < prior_mae < 2.0                          # the Panda's friction alone is ~0.3 N m
    assert models["identified-rbd"]["mean_mae"] < prior_mae

    run = tmp_path / "panda-hybrid"
    assert main(["train", *arm, "--data", *train, "--model", "hybrid", "--prior", "nominal", "--hidden", "16",
                 "--epochs", "30", "--lr", "3e-3", "--seed", "0", "--threads", "1", "--no-progress",
                 "--out", str(run)]) == 0
    ev = tmp_path / "hybrid-held-out.json"
    assert main(["evaluate", str(run), *held_out, "--out", str(ev)]) == 0
    report = json.loads(ev.read_text())["models"]
    assert 0.05 < report["prior"]["mean_mae"] < 2.0
    assert report["hybrid"]["mean_mae"] < 0.95 * report["prior"]["mean_mae"]   # measured 0.283 vs 0.322 N m

    fed = tmp_path / "fed"
    assert main(["federate", *arm, "--data", str(data), "--pool", "o70", "--strategy", "fedcubenq", "--model",
                 "hybrid", "--hidden", "4", "--rounds", "2", "--clients-per-round", "2", "--local-epochs", "1",
                 "--eval-every", "2", "--seed", "0", "--no-validate", "--client-cpus", "1", "--threads", "1",
                 "--out", str(fed)]) == 0
    summary = json.loads((fed / "summary.json").read_text())
    assert summary["rounds"] == 2 and np.isfinite(summary["test"]["mean_mae"])
    assert summary["prior_test"]["name"] == "identified-rbd"  # the default prior, identified in round 0
    capsys.readouterr()

    out = tmp_path / "track"
    assert main(["track", *arm, "--motion", "circle", "--workspace", "15,70", "--duration", "2", "--settle", "0.5",
                 "--model", "prior", str(run), "--name", "hybrid", "--out", str(out), "--no-plot"]) == 0
    res = json.loads((out / "results.json").read_text())["models"]
    assert set(res) == {"prior", "hybrid"}
    for r in res.values():
        assert r["ee_rms_mm"] < 2 * TRACK_RMS_MM and r["saturations_total"] == 0


TRACK_RMS_MM = 1.5
"""Tip RMS error of the prior on the circle in p15_t70 (docs/examples/panda.md: 1.49 mm), mm."""
