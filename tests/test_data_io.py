"""Trajectory files: both real Baxter sets load, both layouts round-trip, bad input is refused clearly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from ifl_hybrid.data import expand_paths, load_trajectory, read_named_csv, write_named_csv, write_paper_file
from ifl_hybrid.data.derivatives import acceleration_from_velocity, savgol_window
from ifl_hybrid.data.paper_format import read_cube_sidecar, write_cube_sidecar
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import DataFormatError


def test_both_real_baxter_sets_load(valencia_full, polydoros_full):
    val = [load_trajectory(p) for p in expand_paths([valencia_full])]
    pol = [load_trajectory(p) for p in expand_paths([polydoros_full])]
    assert len(val) == 12 and len(pol) == 10
    assert sum(len(t) for t in pol) == 19295
    assert 60000 < sum(len(t) for t in val) < 70000
    for t in val + pol:
        assert t.q.shape[1] == t.dq.shape[1] == t.tau.shape[1] == 7
        assert t.rate_hz == 100.0
    # Valencia header names are ang_left_s0 ...: the values land in the right columns all the same.
    first = val[0]
    raw = np.loadtxt(first.source, skiprows=1)
    np.testing.assert_array_equal(first.q, raw[:, :7])
    np.testing.assert_array_equal(first.tau, raw[:, 14:])


def test_both_real_layouts_load_from_the_slices(valencia_slice, polydoros_slice):
    """The slices shipped in tests/data (what a clone alone runs on): every file of both layouts loads, the
    header names (ang_left_s0 ... and q_s0 ...) put the values in the right columns, at the 100 Hz declared."""
    for folder, files in ((valencia_slice, 8), (polydoros_slice, 2)):
        trajs = [load_trajectory(p) for p in expand_paths([folder])]  # README.md is not a trajectory file
        assert len(trajs) == files
        for t in trajs:
            raw = np.loadtxt(t.source, skiprows=1)
            assert raw.shape == (len(t), 21) and len(t) >= 300 and t.rate_hz == 100.0
            assert t.joint_names == ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
            np.testing.assert_array_equal(np.hstack([t.q, t.dq, t.tau]), raw)


def test_slices_are_the_first_rows_of_the_full_sets(valencia_full, polydoros_full, valencia_slice, polydoros_slice):
    """Each slice file is its full file's header and first rows, byte for byte (tests/data/make_slices.py)."""
    for full, cut in ((valencia_full, valencia_slice), (polydoros_full, polydoros_slice)):
        files = sorted(cut.glob("*.csv"))
        assert files and (cut / "README.md").is_file()
        for f in files:
            lines = f.read_bytes().splitlines(keepends=True)
            assert (full / f.name).read_bytes().splitlines(keepends=True)[:len(lines)] == lines, f.name


def _traj(T=300, rate=500.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(T) / rate
    q = 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(7))
    dq = 0.3 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t[:, None] + np.arange(7))
    tau = rng.normal(size=(T, 7))
    return Trajectory(q, dq, tau, rate, ("s0", "s1", "e0", "e1", "w0", "w1", "w2"), source="synthetic")


def test_paper_layout_round_trip_and_downsampling(tmp_path):
    traj = _traj()
    path = write_paper_file(tmp_path / "random_p15_t70.csv", traj)
    back = load_trajectory(path, rate_hz=500)
    np.testing.assert_allclose(back.q, traj.q, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(back.tau, traj.tau, rtol=1e-8, atol=1e-12)
    down = load_trajectory(path, rate_hz=500, downsample=5)
    assert down.rate_hz == 100 and len(down) == 60
    np.testing.assert_allclose(down.dq, traj.dq[::5], rtol=1e-8, atol=1e-12)
    write_cube_sidecar(path, [0, -1, 0.5], [1, 2, 3], "left_arm_mount")  # type: ignore[arg-type]
    np.testing.assert_allclose(read_cube_sidecar(path), [[0, -1, 0.5], [1, 2, 3]])  # type: ignore[arg-type]


def test_rate_from_manifest(tmp_path):
    import json

    path = write_paper_file(tmp_path / "a.csv", _traj())
    (tmp_path / "manifest.json").write_text(json.dumps({"rate_hz": 500}))
    assert load_trajectory(path).rate_hz == 500


def test_named_csv_round_trip_and_savgol(tmp_path):
    traj = _traj(T=400, rate=200.0)
    named = Trajectory(traj.q, traj.dq, traj.tau, 200.0, tuple(f"left_{j}" for j in traj.joint_names))
    path = write_named_csv(tmp_path / "arm.csv", named, include_ddq=False)
    back = read_named_csv(path)
    assert back.joint_names == named.joint_names
    assert back.rate_hz == pytest.approx(200.0)
    # no ddq columns: none read; on use the accelerations are the default derivative of dq
    # at 200 Hz, the cubic Savitzky-Golay one ...
    assert back.ddq is None
    ddq = back.with_accelerations().ddq
    w = savgol_window(200.0)
    ref = savgol_filter(named.dq, w, 3, deriv=1, delta=1 / 200.0, axis=0, mode="interp")
    np.testing.assert_allclose(ddq, ref, atol=1e-6)  # type: ignore[arg-type]
    # ... which on a sine is the analytic derivative, away from the ends
    t = np.arange(400) / 200.0
    exact = -0.3 * (np.pi) ** 2 * np.sin(np.pi * t[:, None] + np.arange(7))
    np.testing.assert_allclose(ddq[20:-20], exact[20:-20], atol=2e-3)  # type: ignore[index]


def test_time_column_follows_downsampling_and_slicing(tmp_path):
    traj = _traj(T=400, rate=200.0)
    path = write_named_csv(tmp_path / "t.csv", traj, include_ddq=False)
    back = read_named_csv(path)
    down = back.downsample(4)
    np.testing.assert_allclose(down.meta["time"], np.arange(0, 400, 4) / 200.0, atol=1e-9)  # type: ignore[call-overload]
    part = back.slice(100, 150)
    np.testing.assert_allclose(part.meta["time"], np.arange(100, 150) / 200.0, atol=1e-9)  # type: ignore[call-overload]
    assert down.with_accelerations().ddq.shape == (100, 7)  # type: ignore[union-attr]


def test_savgol_without_time_uses_declared_rate(tmp_path):
    traj = _traj(T=200, rate=100.0)
    dd = acceleration_from_velocity(traj.dq, rate_hz=100.0)
    assert dd.shape == traj.dq.shape
    with pytest.raises(DataFormatError, match="no time column and no sampling rate"):
        acceleration_from_velocity(traj.dq)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bad_paper_files(tmp_path):
    good = write_paper_file(tmp_path / "good.csv", _traj(T=20))
    lines = good.read_text().splitlines()
    twenty = _write(tmp_path, "twenty.csv", "\n".join(" ".join(ln.split()[:20]) for ln in lines) + "\n")
    with pytest.raises(DataFormatError, match=r"twenty.csv: header has 20 columns, expected 21"):
        load_trajectory(twenty)
    short_row = _write(tmp_path, "short.csv", "\n".join([*lines[:5], " ".join(lines[5].split()[:20])]) + "\n")
    with pytest.raises(DataFormatError, match=r"short.csv: row 6 has 20 columns, expected 21"):
        load_trajectory(short_row)
    fields = lines[4].split()
    fields[9] = "nan"
    nan = _write(tmp_path, "nan.csv", "\n".join([*lines[:4], " ".join(fields), *lines[5:]]) + "\n")
    with pytest.raises(DataFormatError, match=r"nan.csv: non-finite value in column 10 \(dq_e0\) at row 5"):
        load_trajectory(nan)
    empty = _write(tmp_path, "empty.csv", "")
    with pytest.raises(DataFormatError, match=r"empty\.csv: empty file"):
        load_trajectory(empty)
    header_only = _write(tmp_path, "header.csv", lines[0] + "\n")
    with pytest.raises(DataFormatError, match=r"header\.csv: no data rows"):
        load_trajectory(header_only)
    with pytest.raises(DataFormatError, match=r"missing\.csv: no such file"):
        load_trajectory(tmp_path / "missing.csv")


def test_bad_named_csv(tmp_path):
    head = "time,q_a,dq_a,tau_a"
    back = _write(tmp_path, "back.csv", f"{head}\n0,0,0,0\n0.01,0,0,0\n0.005,0,0,0\n")
    with pytest.raises(DataFormatError, match=r"back.csv: time goes backwards or repeats at row 4"):
        read_named_csv(back)
    unknown = _write(tmp_path, "unknown.csv", "time,q_a,dq_a,tau_a,foo\n0,0,0,0,0\n")
    with pytest.raises(DataFormatError, match="unknown column 'foo'"):
        read_named_csv(unknown)
    missing = _write(tmp_path, "missing.csv", "time,q_a,dq_a\n0,0,0\n")
    with pytest.raises(DataFormatError, match="missing column tau_a"):
        read_named_csv(missing)
    nan = _write(tmp_path, "nan.csv", f"{head}\n0,0,0,0\n0.01,0,nan,0\n")
    with pytest.raises(DataFormatError, match="non-finite value in column dq_a at row 3"):
        read_named_csv(nan)
    norate = _write(tmp_path, "norate.csv", "q_a,dq_a,tau_a\n0,0,0\n")
    with pytest.raises(DataFormatError, match="no time column: declare the sampling rate"):
        read_named_csv(norate)


def test_trajectory_checks_and_cut():
    traj = _traj(T=100)
    parts = traj.cut(3)
    assert [len(p) for p in parts] == [33, 34, 33]
    assert [p.source for p in parts] == ["synthetic_1", "synthetic_2", "synthetic_3"]
    np.testing.assert_array_equal(np.concatenate([p.q for p in parts]), traj.q)
    bad = traj.q.copy()
    bad[7, 2] = np.inf
    with pytest.raises(DataFormatError, match="non-finite value in q_e0 at row 7"):
        Trajectory(bad, traj.dq, traj.tau, 500.0, traj.joint_names, source="x")
    with pytest.raises(DataFormatError, match="downsampling factor"):
        traj.downsample(0)


def test_file_of_the_other_arm_is_refused(tmp_path, left_arm, right_arm):
    import json

    from ifl_hybrid.errors import UnknownJointError
    from ifl_hybrid.prior import RigidBodyPrior

    path = write_paper_file(tmp_path / "circle_p15_t70.csv", _traj(T=60))
    (tmp_path / "manifest.json").write_text(json.dumps({"rate_hz": 500, "arm": "right"}))
    traj = load_trajectory(path)
    assert traj.meta["arm"] == "right"
    assert RigidBodyPrior(right_arm).torque_trajectory(traj).shape == (60, 7)
    with pytest.raises(UnknownJointError, match=r"recorded on the right arm.*use --side right"):
        RigidBodyPrior(left_arm).torque_trajectory(traj)


def test_binary_headerless_and_comma_separated_paper_files(valencia_slice, tmp_path):
    """Rough edges a new user hits: a binary file is one clear error naming it; a paper-layout file
    without header is read whole (its first row kept); the paper layout exported with commas is read."""
    from ifl_hybrid.data import load_trajectory

    binary = tmp_path / "log.csv"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" * 10)
    with pytest.raises(DataFormatError, match=r"log.csv: not a text file \(byte \d+ is not UTF-8 text\)"):
        load_trajectory(binary)
    src = sorted(valencia_slice.glob("*.csv"))[0]
    ref = load_trajectory(src)
    lines = src.read_text().splitlines()
    headerless = tmp_path / "headerless.csv"
    headerless.write_text("\n".join(lines[1:201]) + "\n")
    t = load_trajectory(headerless)
    assert len(t) == 200 and np.array_equal(t.q, ref.q[:200]) and np.array_equal(t.tau, ref.tau[:200])
    commas = tmp_path / "commas.csv"
    commas.write_text("\n".join(",".join(ln.split()) for ln in lines[:201]) + "\n")
    c = load_trajectory(commas)
    assert len(c) == 200 and np.array_equal(c.dq, ref.dq[:200])
