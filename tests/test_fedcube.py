"""FedCube / FedCubeNQ weights against numbers worked by hand (the paper's equation 4)."""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.errors import InvalidCubeError
from ifl_hybrid.federated import REFERENCE_CODE_HIGH, fedcube_weights, overlap_scores


def cube(lo, hi):
    return [lo, hi]


# A = [0,1]^3, B = A shifted 0.5 in x, C far away, D identical to A.
FOUR = np.array([
    cube([0, 0, 0], [1, 1, 1]),
    cube([0.5, 0, 0], [1.5, 1, 1]),
    cube([5, 5, 5], [6, 6, 6]),
    cube([0, 0, 0], [1, 1, 1]),
], dtype=float)


def test_fedcubenq_four_cubes_by_hand():
    # overlaps: A-B 0.5, A-D 1, B-D 0.5, C none; volumes 1.
    # s = [-(0.5 + 1), -(0.5 + 0.5), 0, -(1 + 0.5)] = [-1.5, -1, 0, -1.5]
    np.testing.assert_allclose(overlap_scores(FOUR), [-1.5, -1.0, 0.0, -1.5])
    # min-max onto [0.1, 1]: -1.5 -> 0.1, 0 -> 1, -1 -> 0.1 + 0.9 * 0.5 / 1.5 = 0.4; sum 1.6
    np.testing.assert_allclose(fedcube_weights(FOUR), np.array([0.1, 0.4, 1.0, 0.1]) / 1.6)


def test_fedcube_with_samples_by_hand():
    samples = [100, 200, 50, 100]
    raw = np.array([0.1, 0.4, 1.0, 0.1]) * samples  # 10, 80, 50, 10 -> sum 150
    np.testing.assert_allclose(fedcube_weights(FOUR, samples), raw / 150)


def test_reference_code_range():
    # the published code's range [0.1, 0.1 + 1/9]: B gets 0.1 + (1/3) / 9
    w = fedcube_weights(FOUR, high=REFERENCE_CODE_HIGH)
    raw = np.array([0.1, 0.1 + 1 / 27, 0.1 + 1 / 9, 0.1])
    np.testing.assert_allclose(w, raw / raw.sum())


def test_volume_normalisation_is_per_client():
    # a small cube inside a big one: small is fully overlapped (s = -1), big only by 1/8 (s = -0.125)
    cubes = np.array([cube([0, 0, 0], [2, 2, 2]), cube([0, 0, 0], [1, 1, 1])], float)
    np.testing.assert_allclose(overlap_scores(cubes), [-1 / 8, -1.0])
    np.testing.assert_allclose(fedcube_weights(cubes), np.array([1.0, 0.1]) / 1.1)


def test_edge_cases():
    apart = np.array([cube([0, 0, 0], [1, 1, 1]), cube([2, 2, 2], [3, 3, 3]), cube([4, 0, 0], [5, 1, 1])], float)
    np.testing.assert_allclose(fedcube_weights(apart), [1 / 3, 1 / 3, 1 / 3])
    same = np.array([cube([0, 0, 0], [1, 1, 1])] * 2, float)
    w = fedcube_weights(same)
    assert w.shape == (2,)  # identical cubes are kept, one weight per client
    np.testing.assert_allclose(w, [0.5, 0.5])
    # touching faces do not overlap
    touch = np.array([cube([0, 0, 0], [1, 1, 1]), cube([1, 0, 0], [2, 1, 1])], float)
    np.testing.assert_allclose(overlap_scores(touch), [0, 0])


@pytest.mark.parametrize("bad, why", [
    (cube([0, 0, 0], [1, 0, 1]), "axis y"),
    (cube([0, 0, 0], [-1, 1, 1]), "axis x"),
    (cube([0, 0, np.nan], [1, 1, 1]), "not finite"),
])
def test_degenerate_cube_rejected_naming_the_client(bad, why):
    cubes = np.array([cube([0, 0, 0], [1, 1, 1]), bad], float)
    with pytest.raises(InvalidCubeError, match=f"robot-b.*{why}"):
        fedcube_weights(cubes, labels=["robot-a", "robot-b"])
