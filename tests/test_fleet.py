"""Pool ``robots``: a fleet folder of one subfolder per robot, built from the real Valencia recordings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.config.federation import POOL_NAMES
from ifl_hybrid.data import load_trajectory, write_paper_file
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.federated.local import resolve_client
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.federated.preflight import validate
from ifl_hybrid.federated.runner import federated_config
from ifl_hybrid.models import HybridModel

ROBOTS = {"arm-b": 3, "arm-a": 2, "arm_c.lab2": 4}  # robot -> files; name order: arm-a, arm-b, arm_c.lab2
ROWS = 1500  # 15 s of each recording: enough windows, a short federated run


def _write_log(path: Path, traj, rate_hz: float) -> None:
    """``traj`` as a named-column CSV at ``rate_hz`` with stamps jittered by +-0.2 ms."""
    from scipy.interpolate import CubicSpline

    src = np.arange(len(traj)) / traj.rate_hz
    n = int((src[-1] - 0.01) * rate_hz)
    t = np.arange(n) / rate_hz + np.random.default_rng(0).uniform(-2e-4, 2e-4, n) + 2e-4
    cols = ["time"] + [f"{k}_left_{j}" for k in ("q", "dq", "tau") for j in traj.joint_names]
    data = np.concatenate([t[:, None]] + [CubicSpline(src, a, axis=0)(t) for a in (traj.q, traj.dq, traj.tau)], 1)
    np.savetxt(path, data, fmt="%.10g", delimiter=",", header=",".join(cols), comments="")


@pytest.fixture(scope="module")
def fleet(valencia_full, tmp_path_factory) -> Path:
    """3 robots holding 3, 2 and 4 real recordings (their own names), and test/ with 2 more.
    arm_c.lab2's last one is a named-column CSV logged at 200.04 Hz with jittered stamps (the real
    recording's cubic spline): its client resamples it to the 100 Hz model rate."""
    root = tmp_path_factory.mktemp("fleet") / "fleet"
    files = sorted(valencia_full.glob("*.csv"))
    for robot, n in ROBOTS.items():
        (root / robot).mkdir(parents=True)
        for f in files[:n]:
            write_paper_file(root / robot / f.name, load_trajectory(f).slice(0, ROWS))
        files = files[n:]
    last = sorted((root / "arm_c.lab2").iterdir())[-1]
    t = load_trajectory(last)
    last.unlink()
    _write_log(root / "arm_c.lab2" / "last_log.csv", t, 200.04)
    (root / "test").mkdir()
    for f in files[:2]:
        write_paper_file(root / "test" / f.name, load_trajectory(f).slice(0, ROWS))
    (root / "README.md").write_text("my lab's arms\n")  # not a trajectory file: ignored
    return root


def test_robots_pool_from_a_fleet_folder(fleet):
    assert "robots" in POOL_NAMES
    pool = build_pool("robots", fleet)
    assert pool.name == "robots" and [c.name for c in pool.clients] == ["arm-a", "arm-b", "arm_c.lab2"]
    assert [len(c.pieces) for c in pool.clients] == [2, 3, 4]
    for c in pool.clients:
        assert all(p.parts == 1 and p.path.parent.name == c.name for p in c.pieces)
        assert [p.path for p in c.pieces] == sorted(p.path for p in c.pieces)
    assert "last_log" in [p.name for p in pool.clients[2].pieces]
    log = load_trajectory(fleet / "arm_c.lab2" / "last_log.csv")
    assert abs(log.rate_hz - 200.04) < 0.5 and log.resample(100.0).meta["resampled_from_hz"] == log.rate_hz
    assert [f.parent.name for f in pool.test_files] == ["test", "test"]
    # the client of a simulated node is the robot at its partition id
    spec, index = resolve_client({"partition-id": 1, "num-partitions": 3}, "robots", str(fleet))
    assert spec == pool.clients[1] and index == 1


def test_paper_pools_on_a_fleet_point_to_robots(fleet):
    with pytest.raises(DataFormatError, match=r"fleet: no files named .*use --pool robots \(one subfolder per robot, "
                                              r"see README 'Federate your own recordings'\)"):
        build_pool("all", fleet)


def _link(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.symlink_to(src)


def test_bad_fleet_folders_are_clear_errors(fleet, tmp_path):
    a = sorted((fleet / "arm-a").iterdir())
    with pytest.raises(DataFormatError, match="nope: fleet folder not found"):
        build_pool("robots", tmp_path / "nope")
    only_test = tmp_path / "only_test"
    _link(a[0], only_test / "test" / a[0].name)
    with pytest.raises(DataFormatError, match="only_test: no robot subfolders; pool 'robots' needs one subfolder"):
        build_pool("robots", only_test)
    loose = tmp_path / "loose"
    _link(a[0], loose / "r1" / a[0].name)
    _link(a[1], loose / a[1].name)
    with pytest.raises(DataFormatError, match=rf"loose/{a[1].name}: a trajectory file at the top of the fleet"):
        build_pool("robots", loose)
    empty = tmp_path / "empty"
    _link(a[0], empty / "r1" / a[0].name)
    (empty / "r2").mkdir()
    (empty / "r2" / "notes.md").write_text("no data yet\n")
    with pytest.raises(DataFormatError, match=r"empty/r2: robot 'r2' holds no trajectory files \(.csv, .txt, .dat\)"):
        build_pool("robots", empty)
    spaced = tmp_path / "spaced"
    _link(a[0], spaced / "robot 1" / a[0].name)
    with pytest.raises(DataFormatError, match="robot name 'robot 1' may hold only letters"):
        build_pool("robots", spaced)
    twice = tmp_path / "twice"
    _link(a[0], twice / "r1" / "run.csv")
    _link(a[1], twice / "r1" / "run.txt")
    with pytest.raises(DataFormatError, match=r"run\.csv and run\.txt both give the trajectory name 'run'"):
        build_pool("robots", twice)
    (twice / "r1" / "run.txt").unlink()
    (twice / "test").mkdir()
    with pytest.raises(DataFormatError, match="twice/test: the fleet's test folder holds no trajectory files"):
        build_pool("robots", twice)


def test_a_fleet_without_test_folder_needs_test_files(fleet, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    for robot in ROBOTS:
        (bare / robot).symlink_to(fleet / robot, target_is_directory=True)
    pool = build_pool("robots", bare)
    assert len(pool) == 3 and pool.test_files == ()
    cfg = dict(data_dir=str(bare), pool="robots", clients_per_round=3, out=str(tmp_path / "run"))
    with pytest.raises(ConfigError, match=r"bare: pool 'robots' has no test files: add a test/ subfolder"):
        validate(federated_config(**cfg))
    tests = tuple(str(f) for f in build_pool("robots", fleet).test_files)
    assert len(validate(federated_config(**{**cfg, "test_files": tests}))) == 3
    with pytest.raises(ConfigError, match=r"clients-per-round \(4\) is larger than pool 'robots' \(3 clients\)"):
        validate(federated_config(data_dir=str(fleet), pool="robots", out=str(tmp_path / "run")))


@pytest.mark.slow
def test_federate_a_fleet_end_to_end(fleet, tmp_path, capfd):
    """The README's command on the fleet: round 0 identifies the rigid-body prior from the robots'
    summed statistics (equal to the centralised fit on all their files) and solves the linear stage
    from their stage statistics, then 2 rounds of FedCubeNQ that leave the stage as round 0 fixed it."""
    run = tmp_path / "run"
    rc = main(["federate", "--data", str(fleet), "--pool", "robots", "--strategy", "fedcubenq", "--model", "hybrid",
               "--prior", "identified-rbd", "--rounds", "2", "--clients-per-round", "3", "--eval-every", "2",
               "--out", str(run), "--hidden", "4", "--local-epochs", "1", "--batch-size", "512", "--client-cpus", "1",
               "--threads", "1", "--linear-stage"])
    out, err = capfd.readouterr()
    assert rc == 0, out
    assert "\x1b[" not in out + err and "task_manager" not in err and "terminate failed" not in err, err
    assert "done: 2 rounds" in out and "round 0: identified-rbd prior identified from 3 clients' statistics" in out
    assert "round 0: linear stage from 3 clients' statistics" in out and "3 robust passes" in out
    stage = json.loads((run / "linear_stage.json").read_text())
    assert stage["huber_passes"] == 3 and len(stage["huber_delta"]) == 7   # the default: Huber by reweighting
    assert len(stage["ridge"]) == 7 and all(np.isfinite(stage["cv_rms"]))  # 3 clients: leave-one-client-out CV
    from ifl_hybrid.checkpoint import load_checkpoint
    from ifl_hybrid.prior.choice import PriorConfig, fit_prior
    from ifl_hybrid.robot import load_arm

    arm = load_arm("baxter", side="left")
    files = [p.path for c in build_pool("robots", fleet).clients for p in c.pieces]
    from ifl_hybrid.config import DEFAULT_FIT_OPTIONS

    central = fit_prior(arm, PriorConfig("identified-rbd", **DEFAULT_FIT_OPTIONS),  # the defaults: per-file folds
                        [load_trajectory(f).with_accelerations() for f in files])
    federated = json.loads((run / "prior_fit.json").read_text())
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.uniform(-1, 1, (50, 7)), rng.uniform(-1, 1, (50, 7)), rng.uniform(-3, 3, (50, 7))
    from ifl_hybrid.prior.choice import build_prior

    a = build_prior(arm, PriorConfig("identified-rbd"), central).torque(q, dq, ddq)
    b = build_prior(arm, PriorConfig("identified-rbd"), federated).torque(q, dq, ddq)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    ck = load_checkpoint(run)  # the run folder reads as its model, with the identified prior inside
    assert ck.model.prior_config.kind == "identified-rbd" and ck.model.prior_fit == federated
    assert isinstance(ck.model, HybridModel)
    assert ck.model.stage_scale.tolist() == stage["residual_scale"]  # bitwise: two rounds never averaged it
    assert float(ck.model.stage_coef.abs().max()) > 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["rounds"] == 2 and summary["pool"] == "robots" and summary["skipped_rounds"] == []
    assert summary["rejected"] == {} and summary["test"]["mean_mae"] > 0
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert [r["round"] for r in rows] == ["1", "2"]
    for r in rows:
        assert r["clients"].split(";") == ["arm-a", "arm-b", "arm_c.lab2"]
        assert abs(sum(map(float, r["weights"].split(";"))) - 1) < 1e-5  # 6 digits in the CSV
        assert int(r["valid"]) == 3


@pytest.mark.slow
def test_federate_a_fleet_under_secure_aggregation(fleet, tmp_path, capfd):
    """Round 0 under SecAgg+ (Flower's client mod, our server stages, through the simulation): the three
    robots are one secure group, so the server sees only the sum of their statistics; the prior equals
    the centralised fit on all their files with one fold (no ridge by CV, no guard: they need >= 2
    groups, warned), the default weighting and Huber passes; the linear stage is solved from the sum."""
    run = tmp_path / "secure"
    rc = main(["federate", "--data", str(fleet), "--pool", "robots", "--strategy", "fedavg", "--model", "hybrid",
               "--rounds", "1", "--clients-per-round", "3", "--eval-every", "1", "--secure-aggregation",
               "--out", str(run), "--hidden", "4", "--local-epochs", "1", "--batch-size", "512", "--client-cpus", "1",
               "--threads", "1"])
    out, _ = capfd.readouterr()
    assert rc == 0, out
    assert "round 0: identified-rbd prior identified from 3 clients' statistics" in out
    assert "1 secure groups" in out and "round 0: linear stage from 1 secure groups of clients' statistics" in out
    from ifl_hybrid.config import DEFAULT_FIT_OPTIONS
    from ifl_hybrid.prior.choice import PriorConfig, build_prior, fit_prior
    from ifl_hybrid.robot import load_arm

    arm = load_arm("baxter", side="left")
    files = [p.path for c in build_pool("robots", fleet).clients for p in c.pieces]
    options = {**DEFAULT_FIT_OPTIONS, "ridge_cv": False, "guard": False}  # one fold: what the solver falls back to
    central = fit_prior(arm, PriorConfig("identified-rbd", **options),
                        [load_trajectory(f).with_accelerations() for f in files])
    secure = json.loads((run / "prior_fit.json").read_text())
    assert central is not None and secure["fit_info"]["fit_samples"] == central["fit_info"]["fit_samples"]
    rng = np.random.default_rng(1)
    q, dq, ddq = rng.uniform(-1, 1, (50, 7)), rng.uniform(-1, 1, (50, 7)), rng.uniform(-3, 3, (50, 7))
    a = build_prior(arm, PriorConfig("identified-rbd"), central).torque(q, dq, ddq)
    b = build_prior(arm, PriorConfig("identified-rbd"), secure).torque(q, dq, ddq)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    stage = json.loads((run / "linear_stage.json").read_text())
    assert stage["huber_passes"] == 3 and all(np.isnan(stage["cv_rms"]))  # one group: the default ridge
    assert json.loads((run / "summary.json").read_text())["rounds"] == 1


@pytest.mark.slow
def test_secure_rounds_equal_plain_rounds(fleet, tmp_path, capfd, strategy="fedavg"):
    """Two rounds of a pure BRNN on the three robots' real recordings, plain and under secure aggregation:
    each robot sends its weight times its update into SecAgg+; the server's average of the survivors equals
    the plain weighted average up to the codec's step (2^-40 per value) and float32 rounding. Measured on AMD
    EPYC: bit-equal for FedAvg and for FedCubeNQ (the float64 sums differ by ~1e-16, below float32's step)."""
    from ifl_hybrid.federated.state import load_state

    common = ["federate", "--data", str(fleet), "--pool", "robots", "--strategy", strategy, "--model", "brnn",
              "--rounds", "2", "--clients-per-round", "3", "--eval-every", "2", "--hidden", "4",
              "--local-epochs", "1", "--batch-size", "512", "--client-cpus", "1", "--threads", "1", "--seed", "3"]
    runs = {}
    for kind, extra in (("plain", []), ("secure", ["--secure-aggregation"])):
        runs[kind] = tmp_path / kind
        rc = main([*common, *extra, "--out", str(runs[kind])])
        out, _ = capfd.readouterr()
        assert rc == 0, out
    plain, secure = (load_state(runs[k]) for k in ("plain", "secure"))
    assert plain.round == secure.round == 2
    worst = max(float(np.abs(secure.arrays[k].astype(np.float64) - v.astype(np.float64)).max()
                      / max(float(np.abs(v).max()), 1e-30)) for k, v in plain.arrays.items())
    print(f"{strategy}: largest relative weight difference secure vs plain {worst:.3g}")
    assert worst <= 1e-5  # float32 rounding of w + S / W vs sum a_c w_c, carried through the second round
    for p, s in zip(plain.rows, secure.rows, strict=True):
        np.testing.assert_allclose(s["weights"], p["weights"], rtol=1e-12)
        assert s["clients"] == p["clients"] and s["update_norms"] == []
