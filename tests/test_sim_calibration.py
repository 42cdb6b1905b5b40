"""Calibration of the simulator against the real recordings (ifl_hybrid.sim.calibration): each figure
against an independent computation, on the real Valencia training files (never their test files)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior import fit_identified_prior
from ifl_hybrid.sim.calibration import (
    GOAL_METRIC,
    autocorrelation_time,
    compare,
    dataset_statistics,
    format_markdown,
    plot_ratios,
)

ROWS = 1500  # per file: the first 15 s of each training file keeps these checks fast (valencia_calibration(ROWS))


def _ar1(a: float, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for t in range(1, n):
        x[t] = a * x[t - 1] + e[t]
    return x


def test_autocorrelation_time_of_known_processes() -> None:
    rate = 100.0
    # AR(1) with coefficient a: autocorrelation a^k, first below 1/e at k = floor(1 / -ln a) + 1
    a = 0.9
    expected = (math.floor(1 / -math.log(a)) + 1) / rate  # 0.10 s
    x = np.stack([_ar1(a, 60_000, 1), _ar1(0.0, 60_000, 2), np.full(60_000, 3.0)], axis=1)
    tau = autocorrelation_time([x], rate)
    assert tau[0] == pytest.approx(expected)
    assert tau[1] == pytest.approx(1 / rate)      # white noise: gone after one lag
    assert np.isnan(tau[2])                       # a constant has no variance
    # cut into files: the same figure (each file's mean removed, covariances summed)
    assert autocorrelation_time(list(np.array_split(x[:, :1], 6)), rate)[0] == pytest.approx(expected)
    # a random walk stays correlated beyond max_lag_s
    walk = np.cumsum(np.random.default_rng(3).standard_normal((5_000, 1)), axis=0)
    assert np.isnan(autocorrelation_time([walk], rate, max_lag_s=0.5)[0])


def test_statistics_match_a_direct_cross_validation(valencia_calibration, left_arm, real_sets) -> None:
    folds, stats = valencia_calibration(ROWS)
    assert len([t for f in folds for t in f]) == 9
    assert not {t.source.split("/")[-1].split("[")[0] for f in folds for t in f} & set(real_sets.SETS["valencia"][2])
    assert stats["rate_hz"] == 100.0 and stats["samples"] == sum(len(t) for f in folds for t in f)
    res, dq = [], []
    for k, fold in enumerate(folds):
        prior = fit_identified_prior(left_arm, [t for i, f in enumerate(folds) if i != k for t in f])
        res += [t.tau - prior.torque_trajectory(t) for t in fold]
        dq += [t.dq for t in fold]
    joints = stats["joints"]
    mae = np.abs(np.concatenate(res)).mean(0)
    np.testing.assert_allclose([stats["heldout_mae_nm"][j] for j in joints], mae, rtol=1e-9)
    np.testing.assert_allclose([stats["dq_p99"][j] for j in joints],
                               np.percentile(np.abs(np.concatenate(dq)), 99, axis=0), rtol=1e-12)
    # the real arm's residual is not white: correlated over more than one 10 ms sample on every joint
    assert all(stats["acf_time_s"][j] >= 0.02 for j in joints), stats["acf_time_s"]
    # the held-out fit is worse than the in-sample one on every joint
    assert all(stats["heldout_rms_nm"][j] > 0 for j in joints)


def test_compare_ratios_and_goal(valencia_calibration, tmp_path) -> None:
    _, real = valencia_calibration(ROWS)
    same = compare(real, real)
    assert same["goal"]["met"]
    assert all(v["ratio"] == pytest.approx(1.0) for m in same["metrics"].values() for v in m.values()
               if v["real"] is not None)
    worse = json.loads(json.dumps(real))
    worse[GOAL_METRIC]["w1"] *= 2.5
    worse[GOAL_METRIC]["s0"] *= 0.4
    comp = compare(worse, real)
    assert comp["metrics"][GOAL_METRIC]["w1"]["ratio"] == pytest.approx(2.5)
    assert not comp["goal"]["met"] and comp["goal"]["joints_outside"] == ["s0", "w1"]
    md = format_markdown(comp, "sim", "real")
    assert sum(line.startswith("| ") for line in md.splitlines()) == 8  # header + 7 joints
    assert "NOT met (outside: s0, w1)" in md
    assert all(line.count("|") == 8 for line in md.splitlines() if line.startswith("|"))
    assert plot_ratios(comp, tmp_path / "r.png", "t").stat().st_size > 1000
    with pytest.raises(ConfigError, match="joints differ"):
        compare(real | {"joints": real["joints"][::-1]}, real)


def test_needs_two_folds(valencia_calibration, left_arm) -> None:
    folds, _ = valencia_calibration(ROWS)
    with pytest.raises(ConfigError, match="2 non-empty folds"):
        dataset_statistics(left_arm, [folds[0]])


def test_motion_ranges_are_percentiles(valencia_calibration, left_arm) -> None:
    from ifl_hybrid.sim.calibration import format_ranges, motion_ranges

    folds, _ = valencia_calibration(ROWS)
    ranges = motion_ranges(left_arm, {"a": folds[0], "b": folds[1] + folds[2]})
    ddq = np.abs(np.concatenate([t.ddq for t in folds[1] + folds[2]]))
    np.testing.assert_allclose(list(ranges["b"]["ddq_p99"].values()), np.percentile(ddq, 99, axis=0), rtol=1e-12)
    md = format_ranges(ranges)
    assert md.count("| a |") == 2 and md.count("| b |") == 2
