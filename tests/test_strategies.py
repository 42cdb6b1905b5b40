"""The four strategies and the round plan as plain functions, against numbers worked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.config.federation import STRATEGIES
from ifl_hybrid.errors import ConfigError, InvalidCubeError
from ifl_hybrid.federated.strategies import (
    ClientUpdate,
    aggregate,
    aggregation_weights,
    client_seed,
    sample_clients,
    segments_used,
    selection_counts,
    server_step,
    weighted_average,
)

# A = [0,1]^3, B = A shifted 0.5 in x, C far away, D identical to A (as in test_fedcube.py):
# overlaps A-B 0.5, A-D 1, B-D 0.5 -> s = [-1.5, -1, 0, -1.5] -> T = [0.1, 0.4, 1, 0.1].
FOUR = np.array([[[0, 0, 0], [1, 1, 1]], [[0.5, 0, 0], [1.5, 1, 1]], [[5, 5, 5], [6, 6, 6]],
                 [[0, 0, 0], [1, 1, 1]]], dtype=float)
T = np.array([0.1, 0.4, 1.0, 0.1])
WINDOWS = [100, 200, 50, 150]


def update(i: int, value: float, windows: int, cube: np.ndarray) -> ClientUpdate:
    arrays = {"w": np.full((2, 2), value, np.float32), "b": np.array([value, -value], np.float32)}
    return ClientUpdate(f"c{i}", i, arrays, windows, cube)


def test_fedavg_by_hand():
    # windows 100, 300 -> weights 1/4, 3/4; w = 1/4 * 1 + 3/4 * 5 = 4
    ups = [update(0, 1.0, 100, FOUR[0]), update(1, 5.0, 300, FOUR[2])]
    agg = aggregate("fedavg", ups)
    np.testing.assert_array_equal(agg.weights, [0.25, 0.75])
    np.testing.assert_array_equal(agg.arrays["w"], np.full((2, 2), 4.0, np.float32))
    np.testing.assert_array_equal(agg.arrays["b"], np.array([4.0, -4.0], np.float32))
    assert agg.arrays["w"].dtype == np.float32 and agg.clients == ("c0", "c1")


def test_fedprox_aggregates_like_fedavg():
    # FedProx differs on the clients (the proximal term), not in the aggregation
    np.testing.assert_array_equal(aggregation_weights("fedprox", WINDOWS), np.array(WINDOWS) / 500)
    np.testing.assert_array_equal(aggregation_weights("fedprox", WINDOWS), aggregation_weights("fedavg", WINDOWS))


def test_fedcube_and_fedcubenq_by_hand():
    np.testing.assert_allclose(aggregation_weights("fedcubenq", WINDOWS, FOUR), T / 1.6)
    # with Q: T * Q = 10, 80, 50, 15 -> sum 155
    np.testing.assert_allclose(aggregation_weights("fedcube", WINDOWS, FOUR), np.array([10, 80, 50, 15]) / 155)
    # through aggregate: client values 1, 2, 3, 4 -> FedCubeNQ (0.1 + 0.8 + 3 + 0.4) / 1.6 = 2.6875
    ups = [update(i, float(i + 1), WINDOWS[i], FOUR[i]) for i in range(4)]
    agg = aggregate("fedcubenq", ups)
    np.testing.assert_allclose(agg.arrays["w"], 2.6875, rtol=1e-7)
    # FedAvg on the same: (100 + 400 + 150 + 600) / 500 = 2.5
    np.testing.assert_allclose(aggregate("fedavg", ups).arrays["w"], 2.5, rtol=1e-7)


def test_aggregation_does_not_depend_on_reply_order():
    rng = np.random.default_rng(0)
    ups = [ClientUpdate(f"c{i}", i, {"w": rng.standard_normal((5, 3)).astype(np.float32)}, WINDOWS[i], FOUR[i])
           for i in range(4)]
    a = aggregate("fedcubenq", ups)
    b = aggregate("fedcubenq", ups[::-1])
    np.testing.assert_array_equal(a.arrays["w"], b.arrays["w"])
    np.testing.assert_array_equal(a.weights, b.weights)


def test_bad_inputs():
    with pytest.raises(ConfigError, match="unknown strategy 'fedsgd'"):
        aggregation_weights("fedsgd", WINDOWS)
    with pytest.raises(ConfigError, match="c1 did not"):
        aggregation_weights("fedavg", [10, 0], labels=["c0", "c1"])
    with pytest.raises(ConfigError, match="needs each client's bounding cube"):
        aggregation_weights("fedcubenq", WINDOWS)
    flat = FOUR.copy()
    flat[2, 1, 2] = flat[2, 0, 2]
    with pytest.raises(InvalidCubeError, match="c2: cube has zero or negative extent on axis z"):
        aggregate("fedcube", [update(i, 1.0, WINDOWS[i], flat[i]) for i in range(4)])
    with pytest.raises(ConfigError, match="shapes"):
        weighted_average([{"w": np.zeros(2)}, {"w": np.zeros(3)}], [0.5, 0.5])
    with pytest.raises(ConfigError, match="sent arrays"):
        weighted_average([{"w": np.zeros(2)}, {"v": np.zeros(2)}], [0.5, 0.5])
    assert set(STRATEGIES) == {"fedavg", "fedprox", "fedcube", "fedcubenq"}


def test_sampling_is_seeded_sorted_and_distinct():
    a = sample_clients(18, 4, seed=0, server_round=1)
    np.testing.assert_array_equal(a, sample_clients(18, 4, seed=0, server_round=1))
    assert a.shape == (4,) and len(set(a.tolist())) == 4 and np.all(np.diff(a) > 0) and a.max() < 18
    rounds = {tuple(sample_clients(18, 4, 0, r)) for r in range(1, 30)}
    assert len(rounds) > 20
    assert any(not np.array_equal(sample_clients(18, 4, 0, r), sample_clients(18, 4, 1, r)) for r in (1, 2, 3))
    with pytest.raises(ConfigError, match=r"clients per round must be in \[1, 3\]"):
        sample_clients(3, 4, 0, 1)
    assert client_seed(0, 3, 5) == client_seed(0, 3, 5) != client_seed(0, 3, 6)


def test_online_segment_counts_follow_the_sampling_history():
    n, k = 18, 4
    counts = selection_counts(n, k, 0, 10)
    assert counts.sum() == 40
    by_hand = np.zeros(n, int)
    for r in range(1, 11):
        by_hand[sample_clients(n, k, 0, r)] += 1
    np.testing.assert_array_equal(counts, by_hand)
    np.testing.assert_array_equal(segments_used(n, k, 0, 10, segments=2), np.minimum(by_hand, 2))


# ---------------------------------------------------------------------- robust aggregation, DP
def test_weighted_median_and_trimmed_mean_by_hand():
    from ifl_hybrid.federated.strategies import weighted_median, weighted_trimmed_mean

    x = np.array([[1.0, 10.0], [2.0, -1.0], [3.0, 0.0], [100.0, 1.0]])
    eq = np.full(4, 0.25)
    # equal weights: numpy's median; column 0: (2 + 3) / 2, column 1: (0 + 1) / 2
    np.testing.assert_allclose(weighted_median(x, eq), [2.5, 0.5])
    np.testing.assert_allclose(weighted_median(x, eq), np.median(x, axis=0))
    # weights 0.1, 0.2, 0.3, 0.4: column 0 sorted 1, 2, 3, 100 -> cumulative .1 .3 .6 1 -> 3
    # column 1 sorted -1 (.2), 0 (.3), 1 (.4), 10 (.1) -> cumulative .2 .5: exactly half -> (0 + 1) / 2
    np.testing.assert_allclose(weighted_median(x, np.array([0.1, 0.2, 0.3, 0.4])), [3.0, 0.5])
    # trim 0.25 of 4: drop one each end; column 0 keeps 2 (w .2) and 3 (w .3): (0.4 + 0.9) / 0.5 = 2.6
    # column 1 keeps 0 (w .3) and 1 (w .4): 0.4 / 0.7
    np.testing.assert_allclose(weighted_trimmed_mean(x, np.array([0.1, 0.2, 0.3, 0.4]), 0.25), [2.6, 0.4 / 0.7])
    np.testing.assert_allclose(weighted_trimmed_mean(x, eq, 0.0), x.mean(axis=0))
    with pytest.raises(ConfigError, match="trim must be"):
        weighted_trimmed_mean(x, eq, 0.5)


def test_robust_aggregation_resists_one_poisoned_client():
    ups = [update(i, v, 100, FOUR[i]) for i, v in enumerate([1.0, 1.2, 0.8, -50.0])]
    mean = aggregate("fedavg", ups).arrays["w"]
    med = aggregate("fedavg", ups, robust="median").arrays["w"]
    trim = aggregate("fedavg", ups, robust="trimmed-mean").arrays["w"]
    np.testing.assert_allclose(mean, np.full((2, 2), (1 + 1.2 + 0.8 - 50) / 4))
    np.testing.assert_allclose(med, np.full((2, 2), 0.9))  # (0.8 + 1.0) / 2
    np.testing.assert_allclose(trim, np.full((2, 2), 0.9))  # drops -50 and 1.2
    with pytest.raises(ConfigError, match="unknown robust 'krum'"):
        aggregate("fedavg", ups, robust="krum")


def test_server_side_clipping():
    from ifl_hybrid.federated.strategies import clip_update

    ref = {"w": np.zeros((2, 2), np.float32), "b": np.zeros(2, np.float32)}
    a = {"w": np.full((2, 2), 3.0, np.float32), "b": np.array([4.0, 0.0], np.float32)}  # norm sqrt(36 + 16)
    c = clip_update(a, ref, 1.0)
    norm = np.sqrt(sum(float(np.sum(v.astype(float) ** 2)) for v in c.values()))
    assert norm == pytest.approx(1.0, rel=1e-6) and c["w"].dtype == np.float32
    np.testing.assert_allclose(c["b"], [4 / np.sqrt(52), 0], rtol=1e-6)
    assert clip_update(a, ref, 100.0)["w"][0, 0] == 3.0  # under the bound: unchanged
    # every clipped update's norm is <= clip
    ups = [update(i, v, 100, FOUR[i]) for i, v in enumerate([0.1, 2.0, -3.0, 40.0])]
    zero = {k: np.zeros_like(v) for k, v in ups[0].arrays.items()}
    clean = aggregate("fedavg", ups, reference=zero, dp_clip=0.5)
    assert max(clean.update_norms) == pytest.approx(np.sqrt(6) * 40, rel=1e-6)
    assert np.max(np.abs(clean.arrays["w"])) <= 0.5


def test_frozen_arrays_are_kept_as_the_server_fixed_them():
    """A hybrid's linear stage is fixed by the server: whatever clients send, it stays bitwise, unclipped."""
    ref = {"w": np.zeros((2, 2), np.float32), "stage": np.array([0.1, 0.2, 0.3])}
    ups = [ClientUpdate(f"c{i}", i, {"w": np.full((2, 2), float(i), np.float32),
                                     "stage": ref["stage"] + (1e-3 if i == 1 else 0.0)}, 100, FOUR[i])
           for i in range(3)]
    agg = aggregate("fedavg", ups, reference=ref, frozen=["stage"], dp_clip=0.5)
    np.testing.assert_array_equal(agg.arrays["stage"], ref["stage"])
    assert np.abs(agg.arrays["w"]).max() <= 0.5 + 1e-7 and agg.arrays["w"].max() > 0  # the others averaged, clipped
    with pytest.raises(ConfigError, match="frozen array"):
        aggregate("fedavg", ups, frozen=["stage"])


def test_server_momentum_step_by_hand():
    """FedAvgM: d = w_agg - w, v' = beta v + d, w' = w + lr v'; worked by hand with lr 0.5, beta 0.9."""
    ref = {"w": np.array([1.0, 2.0], np.float32), "stage": np.array([3.0], np.float32)}
    agg = {"w": np.array([2.0, 0.0], np.float32), "stage": np.array([9.0], np.float32)}
    # round 1, no velocity yet: v = d = [1, -2], w = [1, 2] + 0.5 [1, -2] = [1.5, 1]
    w1, v1 = server_step(ref, agg, {}, lr=0.5, momentum=0.9, frozen=("stage",))
    np.testing.assert_array_equal(v1["w"], [1.0, -2.0])
    np.testing.assert_array_equal(w1["w"], np.array([1.5, 1.0], np.float32))
    assert w1["w"].dtype == np.float32 and "stage" not in v1
    np.testing.assert_array_equal(w1["stage"], [3.0])  # frozen: the server's value, whatever was sent
    # round 2 from w1, aggregate [2, 2]: d = [0.5, 1], v = 0.9 [1, -2] + [0.5, 1] = [1.4, -0.8],
    # w = [1.5, 1] + 0.5 [1.4, -0.8] = [2.2, 0.6]
    w2, v2 = server_step(w1, {"w": np.array([2.0, 2.0], np.float32), "stage": w1["stage"]}, v1, lr=0.5,
                         momentum=0.9, frozen=("stage",))
    np.testing.assert_allclose(v2["w"], [1.4, -0.8], rtol=1e-12)
    np.testing.assert_allclose(w2["w"], [2.2, 0.6], rtol=1e-7)
    # lr 1, no momentum: the aggregate itself, no velocity
    same, none = server_step(ref, agg, v1, lr=1.0, momentum=0.0)
    assert none == {} and all(np.array_equal(same[k], agg[k]) for k in agg)
