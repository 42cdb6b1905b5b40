"""`ifl-hybrid baseline`: tables, JSON shape, and one-line errors without tracebacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.data import write_named_csv, write_paper_file
from ifl_hybrid.data.trajectory import Trajectory


def _traj(names, T=200, rate=100.0):
    t = np.arange(T) / rate
    q = 0.2 * np.sin(t[:, None] + np.arange(len(names)))
    dq = 0.2 * np.cos(t[:, None] + np.arange(len(names)))
    return Trajectory(q, dq, np.zeros_like(q), rate, tuple(names), source="synthetic")


def test_baseline_cli_real_data_json(valencia_dir, tmp_path, capsys):
    files = sorted(valencia_dir.glob("sin_*r5_*.csv"))[:2]
    out = tmp_path / "baseline.json"
    assert main(["baseline", "--robot", "baxter", "--side", "left", *map(str, files),
                 "--fit-on", str(valencia_dir / "Random_ang_vel_torq.csv"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "prior+spring MAE" in printed and "identified r2" in printed and "mean/pooled" in printed
    assert "identified-rbd MAE" in printed
    res = json.loads(out.read_text())
    assert set(res["models"]) == {"prior", "prior+spring", "identified", "identified-rbd"}
    assert res["identified_rbd_parameters"]["kind"] == "identified-rbd"
    assert len(res["identified_rbd_parameters"]["base_parameters"]) == 43
    for rep in res["models"].values():
        assert set(rep["mae"]) == {"s0", "s1", "e0", "e1", "w0", "w1", "w2"}
        assert set(rep) >= {"mae", "rmse", "r2", "mean_mae", "r2_pooled"}
    assert res["provenance"]["version"] and "git_commit" in res["provenance"]
    assert out.with_suffix(".png").stat().st_size > 1000


def test_baseline_any_arm_by_urdf(left_arm, tmp_path, capsys):
    names = list(left_arm.joint_names)
    csv = write_named_csv(tmp_path / "arm.csv", _traj(names), include_ddq=False)
    code = main(["baseline", "--urdf", str(left_arm.urdf_path), "--joints", ",".join(names),
                 "--tip", "left_gripper", str(csv)])
    assert code == 0
    out = capsys.readouterr().out
    assert "left_s0" in out and "prior MAE" in out and "prior+spring" not in out


def _cli(args, env_extra=None):
    env = dict(os.environ, **(env_extra or {}))
    return subprocess.run([sys.executable, "-m", "ifl_hybrid", *args], capture_output=True, text=True,
                          env=env, timeout=120)


def _assert_one_line_error(proc, *needles):
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    for n in needles:
        assert n in err, err


@pytest.fixture()
def bad_files(tmp_path, left_arm) -> dict[str, Path]:
    good = write_paper_file(tmp_path / "good.csv", _traj(("s0", "s1", "e0", "e1", "w0", "w1", "w2")))
    lines = good.read_text().splitlines()
    files = {}
    files["twenty"] = tmp_path / "twenty.csv"
    files["twenty"].write_text("\n".join(" ".join(ln.split()[:20]) for ln in lines) + "\n")
    row = lines[3].split()
    row[16] = "nan"
    files["nan"] = tmp_path / "nan.csv"
    files["nan"].write_text("\n".join([*lines[:3], " ".join(row), *lines[4:]]) + "\n")
    files["empty"] = tmp_path / "empty.csv"
    files["empty"].write_text("")
    names = [*left_arm.joint_names[:6], "left_w9"]
    files["joint"] = write_named_csv(tmp_path / "joint.csv", _traj(names), include_ddq=False)
    back = write_named_csv(tmp_path / "back.csv", _traj(list(left_arm.joint_names)), include_ddq=False)
    blines = back.read_text().splitlines()
    blines[10], blines[11] = blines[11], blines[10]
    back.write_text("\n".join(blines) + "\n")
    files["back"] = back
    return files


def _main_error(capsys, args):
    """Run the CLI in-process; return its one-line error (it must exit 2 with nothing else)."""
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    return err


def test_cli_bad_input_one_line_errors(bad_files, capsys):
    cases = [
        (["baseline", str(bad_files["twenty"])], ("twenty.csv", "20 columns", "expected 21")),
        (["baseline", str(bad_files["nan"])], ("nan.csv", "column 17 (tau_e0)", "row 4")),
        (["baseline", str(bad_files["empty"])], ("empty.csv", "empty file")),
        (["baseline", str(bad_files["joint"])], ("joint.csv", "left_w9")),
        (["baseline", str(bad_files["back"])], ("back.csv", "time goes backwards", "row 12")),
        (["baseline", "--robot", "kuka", str(bad_files["empty"])], ("unknown robot 'kuka'",)),
    ]
    for args, needles in cases:
        err = _main_error(capsys, args)
        for n in needles:
            assert n in err, err
    # and as a separate process: one line on stderr, exit status 2, no traceback
    _assert_one_line_error(_cli(["baseline", str(bad_files["twenty"])]), "twenty.csv", "expected 21")


def test_cli_without_example_robot_data(tmp_path, bad_files):
    # A Python whose example-robot-data distribution cannot be found (as on a machine without it).
    hide = tmp_path / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text(
        "import importlib.metadata as md\n"
        "_real = md.distribution\n"
        "def distribution(name):\n"
        "    if name == 'example-robot-data':\n"
        "        raise md.PackageNotFoundError(name)\n"
        "    return _real(name)\n"
        "md.distribution = distribution\n"
    )
    proc = _cli(["baseline", str(bad_files["twenty"])], {"PYTHONPATH": str(hide)})
    _assert_one_line_error(proc, "example-robot-data", "not installed")
