"""Acceleration estimators (ifl_hybrid.data.derivatives): accuracy, specs, errors, defaults."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.data import Trajectory, load_trajectory, read_named_csv, write_named_csv
from ifl_hybrid.data.derivatives import (
    DdqEstimator,
    acceleration_from_velocity,
    default_ddq,
    parse_ddq,
)
from ifl_hybrid.errors import ConfigError, DataFormatError

JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
STUDY = Path(__file__).resolve().parents[1] / "studies" / "ddq_selection"

# dq: a sum of sines at 0.2, 0.5 and 1 Hz (ddq amplitude about 3.3 rad/s^2), two columns.
FREQ, AMP, PHASE = np.array([0.2, 0.5, 1.0]), np.array([0.6, 0.4, 0.2]), np.array([0.3, 1.1, 2.0])


def _sines(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dq (T, 2) rad/s and its exact derivative (T, 2) rad/s^2 at times t (s)."""
    ph = 2 * np.pi * FREQ * t[:, None] + PHASE
    dq, ddq = (AMP * np.sin(ph)).sum(1), (AMP * 2 * np.pi * FREQ * np.cos(ph)).sum(1)
    return np.stack([dq, 0.5 * dq], 1), np.stack([ddq, 0.5 * ddq], 1)


# Measured max |error| in rad/s^2 (interior: more than 0.5 s from the ends; all: every
# sample) on 10 s of the sines; the tests allow twice these. savgol:2:0.21 is biased: its
# straight-line fit over 0.21 s passes 1 Hz at gain 0.956. spline's ends are its weak spot.
MEASURED = {
    (100.0, "savgol:2:0.21"): (6.76e-2, 1.34e-1),
    (100.0, "savgol:3:0.08"): (1.38e-5, 1.76e-3),
    (100.0, "savgol:4:0.11"): (3.30e-5, 9.60e-5),
    (100.0, "spline:4"): (5.20e-3, 3.29e-1),
    (100.0, "spline:10"): (1.34e-4, 1.26e-1),
    (100.0, "central:5"): (1.04e-3, 3.96e-3),
    (100.0, "central:10"): (1.04e-3, 1.17e-3),
    (500.0, "savgol:2:0.21"): (6.79e-2, 1.50e-1),
    (500.0, "savgol:3:0.08"): (1.15e-5, 1.98e-3),
    (500.0, "savgol:4:0.11"): (3.75e-5, 1.60e-4),
    (500.0, "spline:4"): (5.20e-3, 3.27e-1),
    (500.0, "spline:10"): (1.34e-4, 1.25e-1),
    (500.0, "central:5"): (4.48e-5, 3.92e-3),
    (500.0, "central:10"): (4.16e-5, 1.18e-3),
}
IRREGULAR = {  # time steps uniform in [7, 13] ms, 1000 rows
    "savgol:2:0.21": (6.79e-2, 1.33e-1),
    "savgol:3:0.08": (5.08e-3, 5.04e-2),
    "savgol:4:0.11": (4.01e-3, 5.27e-2),
    "spline:4": (6.46e-3, 3.82e-1),
    "spline:10": (2.49e-3, 1.78e-1),
    "central:5": (2.58e-3, 5.36e-2),
    "central:10": (2.82e-3, 5.45e-2),
}


def _errors(d: np.ndarray, exact: np.ndarray, t: np.ndarray) -> tuple[float, float]:
    inner = (t > 0.5) & (t < t[-1] - 0.5)
    err = np.abs(d - exact)
    return float(err[inner].max()), float(err.max())


@pytest.mark.parametrize(("rate", "spec"), sorted(MEASURED))
def test_estimator_against_analytic_derivative(rate, spec):
    t = np.arange(int(10 * rate)) / rate
    dq, exact = _sines(t)
    d = parse_ddq(spec).estimate(dq, rate_hz=rate)
    assert d.shape == dq.shape and np.isfinite(d).all()
    inner, whole = _errors(d, exact, t)
    m_inner, m_whole = MEASURED[(rate, spec)]
    assert inner <= 2 * m_inner and whole <= 2 * m_whole, (inner, whole)


@pytest.mark.parametrize("spec", sorted(IRREGULAR))
def test_irregular_time_stamps(spec):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.007, 0.013, size=1000))
    t -= t[0]
    dq, exact = _sines(t)
    d = parse_ddq(spec).estimate(dq, time=t)
    assert d.shape == dq.shape and np.isfinite(d).all()
    inner, whole = _errors(d, exact, t)
    assert inner <= 2 * IRREGULAR[spec][0] and whole <= 2 * IRREGULAR[spec][1], (inner, whole)


def test_time_and_row_errors_keep_their_messages():
    dq = np.zeros((50, 2))
    t = np.arange(50) / 100.0
    t[20] = t[19]
    for spec in ("savgol:2:0.21", "spline:4", "central:5"):
        with pytest.raises(DataFormatError, match=r"arm.csv: time does not increase at row 20"):
            parse_ddq(spec).estimate(dq, time=t, source="arm.csv")
        with pytest.raises(DataFormatError, match="no time column and no sampling rate"):
            parse_ddq(spec).estimate(dq)
    with pytest.raises(DataFormatError,
                       match=r"short: 15 rows is fewer than the 21-sample derivative window at 100 Hz"):
        parse_ddq("savgol:2:0.21").estimate(np.zeros((15, 2)), rate_hz=100.0, source="short")
    with pytest.raises(DataFormatError, match="short: 4 rows is fewer than the 5-sample"):
        parse_ddq("spline:4").estimate(np.zeros((4, 2)), rate_hz=100.0, source="short")


@pytest.mark.parametrize("spec", ["savgol:2:0.21", "savgol:3:0.08", "savgol:4:0.11", "spline:4", "central:5"])
def test_nan_free_on_real_data_and_short_series(valencia_dir, spec):
    traj = load_trajectory(valencia_dir / "Random_ang_vel_torq.csv", rate_hz=100.0)
    est = parse_ddq(spec)
    d = est.estimate(traj.dq, rate_hz=100.0)
    assert d.shape == traj.dq.shape and np.isfinite(d).all()
    short = traj.dq[: est.min_rows(100.0)]
    assert np.isfinite(est.estimate(short, rate_hz=100.0)).all()


@pytest.mark.parametrize("spec", ["savgol:2:0.21", "savgol:3:0.08", "savgol:4:0.123456789", "spline:4",
                                  "spline:2.5", "central:5", "central:0.1"])
def test_spec_round_trip(spec):
    est = parse_ddq(spec)
    assert str(est) == spec
    assert parse_ddq(str(est)) == est
    assert DdqEstimator.from_dict(json.loads(json.dumps(est.to_dict()))) == est
    assert parse_ddq(f"  {spec} ") == est


def test_spec_fields():
    assert parse_ddq("savgol:2:0.21") == DdqEstimator("savgol", order=2, window_s=0.21)
    assert parse_ddq("spline:4").cutoff_hz == 4.0
    assert parse_ddq("central:5").to_dict() == {"method": "central", "cutoff_hz": 5.0}
    assert parse_ddq("savgol:2:0.21").samples(100.0) == 21
    assert parse_ddq("savgol:3:0.08").samples(100.0) == 9  # 8 rounded up to odd
    assert parse_ddq("savgol:3:0.08").samples(500.0) == 41


@pytest.mark.parametrize(("spec", "what"), [
    ("", "empty spec"),
    ("   ", "empty spec"),
    ("gauss:3", "unknown method 'gauss'"),
    ("Savgol:2:0.1", "unknown method 'Savgol'"),
    ("savgol", r"savgol takes ORDER:WINDOW_S \(2 values\), got 0"),
    ("savgol:2", r"savgol takes ORDER:WINDOW_S \(2 values\), got 1"),
    ("savgol:2:0.1:3", "got 3"),
    ("savgol:2.5:0.1", "ORDER must be an integer, got '2.5'"),
    ("savgol:x:0.1", "ORDER must be an integer"),
    ("savgol:0:0.1", "ORDER must be an integer >= 1, got 0"),
    ("savgol:2:abc", "WINDOW_S must be a number, got 'abc'"),
    ("savgol:2:0", "WINDOW_S must be a finite number > 0, got 0.0"),
    ("savgol:2:-0.1", "WINDOW_S must be a finite number > 0"),
    ("savgol:2:nan", "WINDOW_S must be a finite number > 0"),
    ("spline", r"spline takes CUTOFF_HZ \(1 value\), got 0"),
    ("spline:1:2", "got 2"),
    ("spline:0", "CUTOFF_HZ must be a finite number > 0"),
    ("central:inf", "CUTOFF_HZ must be a finite number > 0"),
    ("central:fast", "CUTOFF_HZ must be a number, got 'fast'"),
])
def test_bad_specs_name_the_flag(spec, what):
    with pytest.raises(ConfigError, match=r"^--ddq.*" + what):
        parse_ddq(spec)


def test_bad_estimators_and_dicts():
    with pytest.raises(ConfigError, match="--ddq savgol: takes ORDER and WINDOW_S, not a cutoff"):
        DdqEstimator("savgol", order=2, window_s=0.1, cutoff_hz=3.0)
    with pytest.raises(ConfigError, match="--ddq spline: takes only CUTOFF_HZ"):
        DdqEstimator("spline", order=2, cutoff_hz=3.0)
    with pytest.raises(ConfigError, match="--ddq savgol: ORDER must be an integer >= 1, got True"):
        DdqEstimator("savgol", order=True, window_s=0.1)
    with pytest.raises(ConfigError, match="--ddq: unknown method 'zero'"):
        DdqEstimator("zero")
    with pytest.raises(ConfigError, match="--ddq: unknown key 'window'"):
        DdqEstimator.from_dict({"method": "savgol", "order": 2, "window": 0.1})
    with pytest.raises(ConfigError, match="--ddq: expected a mapping with a 'method' key"):
        DdqEstimator.from_dict({"order": 2})


def test_rate_dependent_errors():
    dq = np.zeros((200, 2))
    with pytest.raises(ConfigError, match=r"--ddq savgol:4:0.05: the window is 5 samples at 100 Hz, "
                                          r"shorter than ORDER \+ 2 = 6 samples"):
        parse_ddq("savgol:4:0.05").estimate(dq, rate_hz=100.0)
    parse_ddq("savgol:4:0.05").check(500.0)  # 25 samples there
    with pytest.raises(ConfigError, match=r"--ddq central:60: CUTOFF_HZ 60 is not below the Nyquist "
                                          r"frequency 50 Hz of 100 Hz data"):
        parse_ddq("central:60").estimate(dq, rate_hz=100.0)
    with pytest.raises(ConfigError, match="--ddq spline:50: CUTOFF_HZ 50 is not below the Nyquist"):
        parse_ddq("spline:50").check(100.0)
    parse_ddq("central:60").check(500.0)


def test_defaults_per_rate():
    assert str(default_ddq(100.0)) == "savgol:2:0.21"
    assert str(default_ddq(50.0)) == "savgol:2:0.21"
    assert str(default_ddq(500.0)) == "savgol:3:0.08"
    assert str(default_ddq(200.0)) == "savgol:3:0.08"
    for rate in (5.0, 10.0, 20.0, 100.0, 149.0, 150.0, 1000.0):
        est = default_ddq(rate)
        est.check(rate)  # always usable, widened at very low rates
        assert est.order is not None and est.samples(rate) >= est.order + 2


def _sine_traj(rate: float, T: int, names=JOINTS) -> Trajectory:
    t = np.arange(T) / rate
    dq, _ = _sines(t)
    dq = np.repeat(dq[:, :1], len(names), axis=1)
    return Trajectory(np.zeros_like(dq), dq, np.zeros_like(dq), rate, tuple(names), source="sines")


@pytest.mark.parametrize("rate", [100.0, 500.0])
def test_with_accelerations_uses_the_default_for_the_rate(rate):
    traj = _sine_traj(rate, int(5 * rate))
    ddq = traj.with_accelerations().ddq
    np.testing.assert_array_equal(ddq, default_ddq(rate).estimate(traj.dq, rate_hz=rate))
    np.testing.assert_array_equal(ddq, acceleration_from_velocity(traj.dq, rate_hz=rate))
    spline = traj.with_accelerations("spline:4").ddq
    np.testing.assert_array_equal(spline, parse_ddq("spline:4").estimate(traj.dq, rate_hz=rate))
    np.testing.assert_array_equal(traj.with_accelerations(parse_ddq("spline:4")).ddq, spline)
    # a trajectory that holds ddq is returned unchanged, whatever the estimator
    held = traj.with_accelerations()
    assert held.with_accelerations("central:5") is held


def test_with_accelerations_uses_the_time_column(tmp_path):
    traj = _sine_traj(100.0, 300)
    path = write_named_csv(tmp_path / "arm.csv", traj, include_ddq=False)
    back = read_named_csv(path)
    assert back.ddq is None  # estimated on use, so a chosen estimator applies
    t = back.meta["time"]
    np.testing.assert_allclose(back.with_accelerations("central:5").ddq,  # type: ignore[arg-type]
                               parse_ddq("central:5").estimate(back.dq, time=t), atol=1e-12)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="--ddq 'bad:1': unknown method 'bad'"):
        back.with_accelerations("bad:1")


def test_acceleration_from_velocity_arguments():
    rate = 100.0
    dq, _ = _sines(np.arange(400) / rate)
    legacy = acceleration_from_velocity(dq, rate_hz=rate, window_s=0.08, order=3)
    np.testing.assert_array_equal(legacy, parse_ddq("savgol:3:0.08").estimate(dq, rate_hz=rate))
    np.testing.assert_array_equal(acceleration_from_velocity(dq, rate_hz=rate, estimator="central:5"),
                                  parse_ddq("central:5").estimate(dq, rate_hz=rate))
    t = np.arange(400) / 500.0  # the rate of the time stamps picks the default
    np.testing.assert_allclose(acceleration_from_velocity(dq, time=t),
                               default_ddq(500.0).estimate(dq, rate_hz=500.0), atol=1e-9)


def _study():
    spec = importlib.util.spec_from_file_location("ddq_selection_run", STUDY / "run.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_selection_never_touches_the_test_files(valencia_full, polydoros_full):
    study = _study()
    test_files = {
        "valencia": {"sin_XYZ_12s_T2_Tz_6T_r10_ang_vel_torq.csv", "sin_XYZ_15s_T2_5_Tz_6T_r18_ang_vel_torq.csv",
                     "sin_XYZ_8s_T2_Tz_4T_r5_ang_vel_torq.csv"},
        "polydoros": {"pickplace_09.csv", "pickplace_10.csv"},
    }
    sizes = {"valencia": (9, 3), "polydoros": (8, 4)}
    root = valencia_full.parent
    assert polydoros_full.parent == root
    committed = json.loads((STUDY / "results" / "cv.json").read_text())
    for name, test in test_files.items():
        assert set(study.SETS[name][2]) == test
        files = study.training_files(name, root)
        names = {p.name for p in files}
        assert len(files) == sizes[name][0] and not names & test
        folds = study.make_folds(files, study.SETS[name][1])
        assert len(folds) == sizes[name][1]
        assert sorted(p.name for f in folds for p in f) == sorted(names)  # a partition
        done = committed["sets"][name]
        used = set(done["files"]) | {f for fold in done["folds"] for f in fold}
        used |= {f for r in done["results"] for f in r["file_mean_mae"]}
        assert used == names
    assert all(s != "zero" for s in study.candidates()[:-1]) and study.candidates()[-1] == "zero"
    assert committed["default_at_100hz"] == str(default_ddq(100.0))
    assert committed["combined"][0]["spec"] == str(default_ddq(100.0))  # the default is the CV winner
