"""studies/noise_floor/run.py on a synthetic repeated motion with a known coloured noise: method A (repeated
periods) recovers the noise MAE, method B recovers the MAE of the noise's part above 5 Hz, and the white-noise
second-difference estimate is too low for coloured noise while the colour-corrected one is not."""

from __future__ import annotations

import math
import runpy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ifl_hybrid.data import Trajectory
from ifl_hybrid.errors import DataFormatError

SCRIPT = Path(__file__).resolve().parents[1] / "studies" / "noise_floor" / "run.py"
nf = SimpleNamespace(**runpy.run_path(str(SCRIPT)))  # run_name is not __main__: defines, does not run
RATE, PERIOD_S, DURATION_S, RHO, NOISE_MAE = 100.0, 8.0, 40.0, 0.5, 0.05
JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


def synthetic(seed: int) -> tuple[Trajectory, np.ndarray]:
    """A motion repeating every 8 s (5 times), tau a smooth nonlinear function of the state, plus AR(1) noise
    (lag-1 autocorrelation 0.5, Gaussian, MAE 0.05 N m on every joint). Returns the trajectory and the noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(DURATION_S * RATE))[:, None] / RATE
    w = 2 * np.pi / PERIOD_S
    a, b = rng.uniform(0.1, 0.4, (2, 7))
    ph, ps = rng.uniform(0, 2 * np.pi, (2, 7))
    q = a * np.sin(w * t + ph) + b * np.sin(3 * w * t + ps)
    dq = a * w * np.cos(w * t + ph) + 3 * b * w * np.cos(3 * w * t + ps)
    ddq = -a * w**2 * np.sin(w * t + ph) - 9 * b * w**2 * np.sin(3 * w * t + ps)
    white = rng.standard_normal(q.shape)
    e = np.empty_like(white)
    e[0] = white[0]
    for k in range(1, len(e)):  # unit-variance AR(1)
        e[k] = RHO * e[k - 1] + math.sqrt(1 - RHO**2) * white[k]
    e *= NOISE_MAE / math.sqrt(2 / math.pi)
    tau = 5 * np.sin(q + 0.3) + 0.8 * dq + 0.3 * ddq + 0.5 * np.tanh(dq / 0.3) + e
    return Trajectory(q=q, dq=dq, tau=tau, rate_hz=RATE, joint_names=JOINTS, source=f"synthetic_{seed}"), e


def test_both_methods_recover_the_known_noise():
    (t1, e1), (t2, e2) = synthetic(1), synthetic(2)
    a, masks = nf.method_a([(t1, PERIOD_S), (t2, PERIOD_S)], scales=(nf.TOL_SCALE,))
    rep = a["reported"]
    assert [f["period_samples"] for f in a["files"]] == [800, 800]
    assert rep["matched_fraction"] > 0.9 and len(masks[nf.TOL_SCALE]) == 2
    a_mae = np.array([rep["mae"][j] for j in JOINTS])
    # tolerances 2-4x the largest error measured over seed pairs (1, 2) ... (15, 16): A per joint 3.6 %, its
    # 7-joint mean 0.9 %, lag-1 0.031, B 1.6e-4 relative, colour-corrected second differences 3.1 %;
    # white second differences at most 0.664 x the true MAE, the noise above 5 Hz at most 0.838 x
    np.testing.assert_allclose(a_mae, NOISE_MAE, rtol=0.10)
    assert np.mean(a_mae) == pytest.approx(NOISE_MAE, rel=0.04)
    lag1 = np.array([rep["lag1"][j] for j in JOINTS])
    np.testing.assert_allclose(lag1, RHO, atol=0.08)
    b = nf.method_b([t1, t2])
    h = nf.WINDOW // 2
    hf = np.concatenate([np.abs(nf.highpass(e, RATE)[h:-h]) for e in (e1, e2)]).mean(0)
    np.testing.assert_allclose([b["mae"][j] for j in JOINTS], hf, rtol=1e-3)
    assert np.all(hf < 0.9 * NOISE_MAE)  # B sees only the part above 5 Hz of this coloured noise
    sd = nf.second_difference([t1, t2], rep["lag1"], rep["lag2"])
    white = np.array([sd["white_mae"][j] for j in JOINTS])
    assert np.all(white < 0.75 * NOISE_MAE)  # sqrt(2.5 / 6) = 0.65 of the true MAE for AR(1) with rho 0.5
    np.testing.assert_allclose([sd["coloured_mae"][j] for j in JOINTS], NOISE_MAE, rtol=0.10)


def test_bad_input_names_the_file(tmp_path):
    with pytest.raises(DataFormatError, match=r"Random_ang_vel_torq\.csv"):
        nf.nominal_period_s(tmp_path / "Random_ang_vel_torq.csv")
    assert nf.nominal_period_s(Path("sin_XYZ_12_5s_T2_5_Tz_5T_r15_ang_vel_torq.csv")) == 12.5
    short, _ = synthetic(3)
    with pytest.raises(DataFormatError, match=r"synthetic_3: .* fewer than two periods"):
        nf.period_samples(short, 30.0)
