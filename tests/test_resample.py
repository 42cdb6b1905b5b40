"""Trajectories at any rate brought to the model rate (ifl_hybrid/data/resample.py).

The signal is ``KnownMotion`` (conftest): sines of 0.5, 2 and 7 Hz per joint, optionally a
70 Hz torque component above the 100 Hz model rate's Nyquist. Error bounds are about twice
what was measured (seed 0), given beside each.
"""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.data import read_named_csv
from ifl_hybrid.data.resample import antialias_cutoff_hz, every_kth
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.data.windows import prepare_trajectory
from ifl_hybrid.errors import DataFormatError
from ifl_hybrid.prior.rnea import RigidBodyPrior

EDGE = 10
"""Rows (0.1 s) at each end where the zero-phase filter's start-up with odd padding adds more error
(there the 100 Hz rows also keep part of a 70 Hz component: the padding pins the end values)."""


def _traj(m, t, hf=0.0, ddq=True, time=True, rate=None):
    """The motion at stamps t (s); rate: declared (Hz), else the median interval's, as read_named_csv."""
    rate = rate or 1 / float(np.median(np.diff(t)))
    return Trajectory(m.q(t), m.dq(t), m.tau(t, hf), rate, m.JOINTS, ddq=m.ddq(t) if ddq else None,
                      source="known", meta={"time": t} if time else {})


def test_integer_ratios_keep_every_kth_row_bit_for_bit(known_motion, left_arm):
    """Declared 500 Hz (no time column) -> 100 Hz: exactly downsample(5), as before; and
    prepare_trajectory gives the arrays of the old every-5th-row preparation bit for bit."""
    t = np.arange(2000) / 500.0
    traj = _traj(known_motion, t, hf=0.5, ddq=False, time=False, rate=500.0)
    assert every_kth(traj, 100.0) == 5
    r = traj.resample(100.0)
    d = traj.downsample(5)
    for key in ("q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(r, key), getattr(d, key))
    assert r.rate_hz == 100.0 and "resampled_from_hz" not in r.meta
    prior = RigidBodyPrior(left_arm)
    p = prepare_trajectory(traj, left_arm, 100.0, prior)
    old = traj.with_accelerations().downsample(5)
    np.testing.assert_array_equal(p.q, old.q)
    np.testing.assert_array_equal(p.tau, old.tau)
    np.testing.assert_array_equal(p.prior, np.asarray(prior.torque(old.q, old.dq, old.ddq), float))
    assert p.resampled_from_hz is None and p.resampling is None
    assert traj.resample(500.0) is traj  # k = 1: untouched


def test_jittered_stamps_of_an_integer_rate_keep_every_kth_row(known_motion):
    """A 200 Hz logger whose stamps jitter by +-0.4 ms (median rate 199.8..200.2 Hz): every 2nd row,
    its own stamps kept, because they stay within half a native interval of the 100 Hz grid."""
    t = known_motion.stamps(200.0, 30.0, 0.4e-3, seed=0)
    traj = _traj(known_motion, t)
    assert traj.rate_hz != 200.0 and abs(traj.rate_hz / 200.0 - 1) < 1e-3
    assert every_kth(traj, 100.0) == 2
    r = traj.resample(100.0)
    np.testing.assert_array_equal(r.q, traj.q[::2])
    np.testing.assert_array_equal(r.meta["time"], t[::2])
    assert "resampled_from_hz" not in r.meta
    # rows missing (a 50 ms gap): every 2nd row would shift everything after it, so it is resampled
    gap = np.r_[0:3000, 3010:len(t)]
    holed = _traj(known_motion, t[gap])
    assert every_kth(holed, 100.0) is None
    g = holed.resample(100.0)
    assert g.meta["resampled_from_hz"] == pytest.approx(holed.rate_hz)
    np.testing.assert_allclose(np.diff(g.meta["time"]), 0.01, atol=1e-12)


def test_200_04_hz_with_jitter_equals_the_analytic_signal_at_100_hz(known_motion):
    """30 s at 200.04 Hz, stamps jittered by +-0.2 ms: the clock drifts 6 ms against the 100 Hz grid,
    so the file is resampled. Measured max errors (all rows): q 4.0e-5 rad, dq 1.3e-3 rad/s,
    ddq 5.5e-2 rad/s^2, tau 2.0e-4 N m; inside the EDGE rows q 2.7e-7 rad."""
    m = known_motion
    t = m.stamps(200.04, 30.0, 0.2e-3, seed=0)
    traj = _traj(m, t)
    assert every_kth(traj, 100.0) is None
    r = traj.resample(100.0)
    g = r.meta["time"]
    assert r.rate_hz == 100.0 and r.meta["resampled_from_hz"] == traj.rate_hz
    assert r.meta["antialias_hz"] == antialias_cutoff_hz(100.0) == 40.0
    np.testing.assert_allclose(np.diff(g), 0.01, atol=1e-12)
    assert g[0] == t[0] and g[-1] <= t[-1] and len(r) == len(g) == int((t[-1] - t[0]) * 100) + 1
    err = {k: np.abs(getattr(r, k) - getattr(m, k)(g)) for k in ("q", "dq", "ddq", "tau")}
    assert err["q"].max() < 8e-5
    assert err["dq"].max() < 3e-3
    assert err["ddq"].max() < 0.11
    assert err["tau"].max() < 4e-4
    assert err["q"][EDGE:-EDGE].max() < 6e-7


def test_a_component_above_the_new_nyquist_is_attenuated(known_motion):
    """0.5 N m at 70 Hz in every torque: every 2nd row would alias it to 30 Hz at full amplitude;
    resampled, the 30 Hz residual measured 4.1e-4 N m (-62 dB), the rms residual inside the edges
    2.6e-3 N m (jittered stamps spread some of the 70 Hz component below the cutoff)."""
    m = known_motion
    t = m.stamps(200.04, 30.0, 0.2e-3, seed=0)
    traj = _traj(m, t, hf=0.5)
    r = traj.resample(100.0)
    g = r.meta["time"]
    res = r.tau - m.tau(g)
    basis = np.stack([np.sin(2 * np.pi * 30 * g), np.cos(2 * np.pi * 30 * g)], axis=1)
    alias = [float(np.hypot(*np.linalg.lstsq(basis, res[:, j], rcond=None)[0])) for j in range(7)]
    assert max(alias) < 1e-3
    assert np.sqrt(np.mean(res[EDGE:-EDGE] ** 2)) < 6e-3
    naive = traj.downsample(2)
    assert np.abs(naive.tau - m.tau(naive.meta["time"])).max() > 0.49  # what the filter removes


def test_named_csv_at_200_04_hz_resampled(known_motion, tmp_path):
    """The same motion as a named-column CSV with a jittered time column (no ddq columns: they are
    estimated on use, at the native rate, from the time column); measured q 4.0e-5 rad, dq 1.3e-3 rad/s,
    tau 2.0e-4 N m."""
    m = known_motion
    t = m.stamps(200.04, 30.0, 0.2e-3, seed=0)
    traj = read_named_csv(m.write_csv(tmp_path / "arm.csv", t))
    assert traj.ddq is None
    traj = traj.with_accelerations()
    r = traj.resample(100.0)
    g = r.meta["time"]
    assert np.abs(r.q - m.q(g)).max() < 8e-5
    assert np.abs(r.dq - m.dq(g)).max() < 3e-3
    assert np.abs(r.tau - m.tau(g)).max() < 4e-4
    # its native-rate accelerations (up to 66 rad/s^2) went through the same filter and spline: they
    # match their own linear interpolation to 0.26 rad/s^2 (measured, inside the edges)
    inner = slice(EDGE, -EDGE)
    np.testing.assert_allclose(r.ddq[inner], np.stack([np.interp(g, t, traj.ddq[:, j]) for j in range(7)],  # type: ignore[call-overload, index]
                                                       axis=1)[inner], atol=0.5)


def test_upsampling_and_short_files(known_motion):
    m = known_motion
    t = np.arange(600) / 60.0
    r = _traj(m, t, time=False, rate=60.0).resample(100.0)  # no time column: from the declared rate
    assert r.meta["resampled_from_hz"] == 60.0 and r.meta["antialias_hz"] is None and r.meta["time"] is None
    assert len(r) == int(599 / 60 * 100) + 1
    g = np.arange(len(r)) / 100.0
    assert np.abs(r.q - m.q(g)).max() < 3e-4  # cubic spline of 60 Hz samples (measured 1.4e-4 rad, at the ends)
    short = _traj(m, np.arange(12) / 250.0, time=False, rate=250.0)
    with pytest.raises(DataFormatError, match="known: 12 rows at 250 Hz are too few for the anti-aliasing filter"):
        short.resample(100.0)
    with pytest.raises(DataFormatError, match="resampling rate must be > 0 Hz"):
        short.resample(0.0)
