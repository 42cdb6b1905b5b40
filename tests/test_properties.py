"""Properties that hold for every input, checked on inputs hypothesis draws: the FedCube / FedCubeNQ
aggregation weights, the resampled time grid, the ddq estimators and their specs.

Each property's float tolerance is derived (from the arithmetic, say where) or measured (say what and
on what); the hand-worked cases live beside them in test_fedcube.py, test_resample.py, test_derivatives.py.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st

from ifl_hybrid.data.derivatives import DdqEstimator, parse_ddq
from ifl_hybrid.data.resample import every_kth
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.federated import PAPER_HIGH, PAPER_LOW, fedcube_weights
from ifl_hybrid.federated.strategies import aggregation_weights

FAST = settings(max_examples=60, deadline=None, database=None)  # no failing examples replayed from .hypothesis/
EPS = np.finfo(float).eps

# ---------------------------------------------------------------- FedCube / FedCubeNQ weights
#
# Cubes on a grid of quarter metres (corners k / 4, |k| <= 32, sides 1/4 .. 2 m): every corner, side,
# overlap extent and volume is then exact in binary floating point (a few significant bits), and so are
# a translation by quarter metres and a scale by a power of two. The weights of the moved cubes are
# then computed from bit-identical volume ratios: equal bit for bit, no tolerance needed.

QUARTERS = st.integers(-32, 32)


@st.composite
def rounds(draw, max_clients=8):
    """(cubes (C, 2, 3) m, windows (C,)) of one round's clients."""
    c = draw(st.integers(2, max_clients))
    lo = np.array(draw(st.lists(st.tuples(QUARTERS, QUARTERS, QUARTERS), min_size=c, max_size=c)), float) / 4
    side = np.array(draw(st.lists(st.tuples(*[st.integers(1, 8)] * 3), min_size=c, max_size=c)), float) / 4
    windows = np.array(draw(st.lists(st.integers(1, 10_000), min_size=c, max_size=c)), float)
    return np.stack([lo, lo + side], axis=1), windows


def _both(cubes, windows):
    """FedCubeNQ's and FedCube's weights of the round."""
    return fedcube_weights(cubes), fedcube_weights(cubes, windows)


@FAST
@given(rounds())
def test_cube_weights_are_a_distribution_within_the_papers_range(r):
    cubes, windows = r
    nq, q = _both(cubes, windows)
    for w in (nq, q, aggregation_weights("fedavg", windows)):
        assert w.shape == (len(windows),) and np.all(w > 0)
        # C <= 8 positive terms, each divided by their sum, summed again: |sum - 1| <= 2 C eps (derived)
        assert abs(w.sum() - 1.0) <= 16 * EPS
    # FedCubeNQ: every normalised score lies in [low, high], so no weight is more than high / low times another
    assert nq.max() <= nq.min() * (PAPER_HIGH / PAPER_LOW) * (1 + 4 * EPS)
    # FedCube is FedCubeNQ times each client's windows, renormalised (rtol: a few roundings, derived)
    np.testing.assert_allclose(q, nq * windows / (nq * windows).sum(), rtol=16 * EPS, atol=0)


@FAST
@given(rounds(), st.randoms(use_true_random=False))
def test_cube_weights_follow_their_clients_in_any_order(r, rnd):
    cubes, windows = r
    order = list(range(len(windows)))
    rnd.shuffle(order)
    nq, q = _both(cubes, windows)
    pnq, pq = _both(cubes[order], windows[order])
    # the overlap sums are exact on the grid (any order), so are the scores; the weights divide by a sum of
    # C <= 8 terms taken in another order, each sum within (C - 1) eps of the exact one: 2 C eps (derived)
    np.testing.assert_allclose(pnq, nq[order], rtol=16 * EPS, atol=0)
    np.testing.assert_allclose(pq, q[order], rtol=16 * EPS, atol=0)


@FAST
@given(rounds(), st.tuples(QUARTERS, QUARTERS, QUARTERS), st.integers(-6, 6))
def test_cube_weights_ignore_where_the_round_is_and_its_scale(r, shift, power):
    """A common translation and a common positive scale of all cubes: the scores are ratios of volumes
    (each client's overlaps over its own volume), so both leave every weight as it was."""
    cubes, windows = r
    moved = cubes * 2.0 ** power + np.array(shift, float) / 4  # exact on the grid (see above)
    for a, b in zip(_both(cubes, windows), _both(moved, windows), strict=True):
        np.testing.assert_array_equal(b, a)


@FAST
@given(rounds(), st.floats(0.01, 100.0), st.tuples(*[st.floats(-10.0, 10.0)] * 3))
def test_cube_weights_ignore_any_scale_and_translation_to_rounding(r, scale, shift):
    """Any real scale and translation: the same up to rounding. Measured on 20,000 random rounds of this
    grid (scale 0.01-100, shift +-10 m): at most 2.5e-13 apart; 1e-11 leaves a margin of 40."""
    cubes, windows = r
    moved = cubes * scale + np.array(shift)
    for a, b in zip(_both(cubes, windows), _both(moved, windows), strict=True):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-11)


@FAST
@given(rounds(max_clients=6))
def test_a_cloned_client_gets_its_twins_weight(r):
    """Two clients with the same cube and windows are two clients with one weight between them each."""
    cubes, windows = r
    cubes2, windows2 = np.concatenate([cubes, cubes[:1]]), np.concatenate([windows, windows[:1]])
    for w in _both(cubes2, windows2):
        assert w[0] == w[-1]


# ---------------------------------------------------------------- the resampled time grid


@st.composite
def recordings(draw):
    """A trajectory (T rows, 2 joints) at a native rate, with or without a time column (jittered or not)."""
    native = draw(st.floats(50.0, 1000.0) | st.sampled_from([100.0, 200.0, 500.0, 1000.0]))
    n = draw(st.integers(40, 300))
    jitter = draw(st.sampled_from([0.0, 0.1, 0.3]))  # of a native interval
    stamps = draw(st.booleans())
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    t = np.arange(n) / native + (rng.uniform(-jitter, jitter, n) / native if stamps else 0.0)
    if stamps:
        t += draw(st.floats(0.0, 100.0))  # a log need not start at 0 s
    q = np.stack([np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 1.3 * t)], axis=1)
    rate = 1 / float(np.median(np.diff(t))) if stamps else native  # as read_named_csv reads a time column
    return Trajectory(q, 0.1 * q, 2.0 * q, rate, ("a", "b"), source="drawn", meta={"time": t} if stamps else {}), t


@settings(FAST, max_examples=50)
@given(recordings(), st.floats(20.0, 500.0) | st.sampled_from([100.0, 50.0]))
def test_the_resampled_grid_is_uniform_at_the_rate_and_inside_the_recording(rec, rate):
    traj, t = rec
    k = every_kth(traj, rate)
    r = traj.resample(rate)
    event("every k-th row" if k is not None else "resampled")
    if k is not None:  # an exact integer ratio: every k-th row, its own stamps and rate native / k
        np.testing.assert_array_equal(r.q, traj.q[::k])
        assert r.rate_hz == traj.rate_hz / k
        if "time" in traj.meta:
            np.testing.assert_array_equal(r.meta["time"], t[::k])
        return
    assert r.rate_hz == rate and r.meta["resampled_from_hz"] == traj.rate_hz
    n = len(r)
    grid = r.meta["time"] if "time" in traj.meta else t[0] + np.arange(n) / rate
    assert grid.shape == (n,) and r.q.shape == (n, 2) and np.isfinite(r.q).all()
    # t0 + i / rate: each stamp within an ulp of the exact one, each step within two (derived)
    tol = 4 * float(np.spacing(np.abs(grid).max()))
    assert grid[0] == t[0]
    np.testing.assert_allclose(np.diff(grid), 1 / rate, rtol=0, atol=tol)
    # the last stamp is inside the recording (up to the 1e-9 of a sample interval the code allows in its
    # floors, derived from resample.py) and no whole step short of its end (a native step of the uniform grid
    # it interpolates from, plus one of the new rate)
    slack = 1e-9 * (1 / rate + 1 / traj.rate_hz) + tol
    assert grid[-1] <= t[-1] + slack
    assert grid[-1] > t[-1] - 1 / traj.rate_hz - 1 / rate - slack


# ---------------------------------------------------------------- ddq: exactness and the spec

RATES = st.floats(50.0, 1000.0)


def coefficients(top):
    """Reals in [-top, top], 0 or at least 1e-3 in size: a relative error bound means nothing for a
    subnormal slope (hypothesis found 2e-309, whose roundings are all relative error)."""
    return st.just(0.0) | st.floats(1e-3, top) | st.floats(-top, -1e-3)


@FAST
@given(st.data())
def test_savgol_is_exact_on_polynomials_of_its_order(data):
    """A local polynomial of order ORDER fitted over the window (the ends too: mode="interp") reproduces any
    dq polynomial of degree <= ORDER, so its derivative is exact. Measured on 3,000 random cases (order 1-4,
    3-31 samples, 50-1000 Hz, coefficients in [-1, 1] of t / span): error <= 3.9e-13 x max|dq| / span;
    1e-10 leaves a margin of 250."""
    order = data.draw(st.integers(1, 4))
    rate = data.draw(RATES)
    w = data.draw(st.integers(order + 2, 31).map(lambda x: x + 1 - x % 2))  # odd
    est = DdqEstimator("savgol", order=order, window_s=w / rate)
    assert est.samples(rate) == w
    T = data.draw(st.integers(w, 200))
    deg = data.draw(st.integers(0, order))
    c = np.array(data.draw(st.lists(st.lists(coefficients(1.0), min_size=3, max_size=3),
                                    min_size=deg + 1, max_size=deg + 1)))
    t = np.arange(T) / rate
    span = t[-1]
    x = t[:, None] / span
    dq = sum(c[k] * x ** k for k in range(deg + 1)) + 0 * x
    ddq = sum(k * c[k] * x ** (k - 1) / span for k in range(1, deg + 1)) + 0 * x
    got = est.estimate(dq, rate_hz=rate)
    assert np.abs(got - ddq).max() <= 1e-10 * np.abs(dq).max() / span


@FAST
@given(RATES, st.integers(5, 300), st.data())
def test_spline_and_central_are_exact_on_straight_lines(rate, T, data):
    """dq = a + b t: the smoothing spline's penalty on f'' is zero for a line, so the line itself is its
    minimiser; central differences of a line are b, and a low-pass of a constant keeps it. Exact but for
    rounding, which a low cutoff at a high rate amplifies (poles near 1, a stiff spline solve). Measured worst,
    of |b| + |a| rate, over 2,500 log-uniform cases and the grid 50/123/488/1000 Hz x cutoff 0.5, 0.7, 1, 2,
    5 Hz, 0.2 and 0.45 x rate x 5-300 rows: spline 8.4e-6 (1000 Hz, 0.5 Hz, 20 rows), central 3.3e-11
    (1000 Hz, 0.5 Hz, 50 rows); bounds 1e-4 and 1e-9, about 10 and 30 times those."""
    cutoff = data.draw(st.floats(0.5, 0.45 * rate))
    a = np.array(data.draw(st.lists(coefficients(1.0), min_size=3, max_size=3)))
    b = np.array(data.draw(st.lists(coefficients(5.0), min_size=3, max_size=3)))
    t = np.arange(T) / rate
    scale = np.abs(b).max() + np.abs(a).max() * rate
    for method, bound in (("spline", 1e-4), ("central", 1e-9)):
        got = DdqEstimator(method, cutoff_hz=cutoff).estimate(a + b * t[:, None], rate_hz=rate)
        assert np.abs(got - b).max() <= bound * scale, method


POSITIVE = st.floats(min_value=0.0, exclude_min=True, allow_nan=False, allow_infinity=False)
ESTIMATORS = (st.builds(lambda o, w: DdqEstimator("savgol", order=o, window_s=w), st.integers(1, 50), POSITIVE)
              | st.builds(lambda m, c: DdqEstimator(m, cutoff_hz=c), st.sampled_from(["spline", "central"]), POSITIVE))


@settings(FAST, max_examples=100)
@given(ESTIMATORS)
def test_a_spec_reads_back_as_the_estimator_it_was_written_from(est):
    spec = str(est)
    assert parse_ddq(spec) == est and str(parse_ddq(spec)) == spec  # exact: the shortest text that reads back
    assert DdqEstimator.from_dict(est.to_dict()) == est
    assert parse_ddq(f"  {spec.replace(':', ' : ')} ") == est  # spaces around the fields are allowed
    value = est.window_s if est.method == "savgol" else est.cutoff_hz
    assert value is not None and math.isfinite(value) and float(spec.rsplit(":", 1)[1]) == value
