"""Reply checks, cube plausibility, the forged-cube bound and fault injection, as plain functions."""

from __future__ import annotations

import numpy as np
import pytest

from ifl_hybrid.config.federation import parse_faults
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.faults import apply_fault, fault_for
from ifl_hybrid.federated.fedcube import fedcube_weights
from ifl_hybrid.federated.local import load_arm_cached
from ifl_hybrid.federated.strategies import CUBE_CAP, cap_weights
from ifl_hybrid.federated.validation import (
    REJECTION_KINDS,
    Rejection,
    arm_reachable_box,
    check_arrays,
    check_cube,
    check_update,
    check_windows,
    count_kinds,
    reachable_box,
    update_norm,
)
from ifl_hybrid.robot import RobotSpec

G = {"w": np.zeros((2, 3), np.float32), "b": np.zeros(3, np.float32)}


def good() -> dict[str, np.ndarray]:
    return {"w": np.full((2, 3), 0.5, np.float32), "b": np.ones(3, np.float32)}


def test_arrays_each_kind():
    assert check_arrays(good(), G) is None
    assert check_arrays({"w": good()["w"]}, G)[0] == "names"  # type: ignore[index]
    assert check_arrays({**good(), "x": G["b"]}, G) == ("names", "arrays unknown x")
    assert check_arrays({**good(), "w": np.zeros((3, 2), np.float32)}, G)[0] == "shape"  # type: ignore[index]
    assert check_arrays({**good(), "b": np.ones(3, np.float64)}, G)[0] == "dtype"  # type: ignore[index]
    assert check_arrays({**good(), "b": [1.0, 1.0, 1.0]}, G)[0] == "dtype"  # type: ignore[index]
    bad = good()
    bad["w"][1, 2] = np.inf
    assert check_arrays(bad, G) == ("non-finite", "array 'w' holds 1 non-finite value(s)")
    # ||update||^2 = 6 * 0.25 + 3 = 4.5
    assert update_norm(good(), G) == pytest.approx(np.sqrt(4.5))
    assert check_arrays(good(), G, max_update_norm=2.1)[0] == "norm"  # type: ignore[index]
    assert check_arrays(good(), G, max_update_norm=2.13) is None


def test_cube_each_kind():
    box = np.array([[-1.0, -1, -1], [1, 1, 1]])
    ok = np.array([[0.0, 0, 0], [0.2, 0.2, 0.1]])
    assert check_cube(ok, box, 1e-6) is None
    assert check_cube([[0, 0, np.nan], [1, 1, 1]])[0] == "cube-non-finite"  # type: ignore[index]
    assert check_cube([[0, 0, 0], [0.2, 0.2, 0.0]])[0] == "cube-inverted"  # type: ignore[index]
    assert check_cube([[0, 0.3, 0], [0.2, 0.2, 0.1]])[0] == "cube-inverted"  # type: ignore[index]
    assert check_cube([[0, 0, 0], [0.005, 0.005, 0.005]], box, 1e-6)[0] == "cube-volume"  # type: ignore[index]
    assert check_cube([[0.9, 0, 0], [1.1, 0.2, 0.1]], box, 1e-6)[0] == "cube-outside"  # type: ignore[index]
    assert check_cube("nonsense")[0] == "format"  # type: ignore[index]
    assert check_windows(10) is None and check_windows(0)[0] == "windows" and check_windows(2.5)[0] == "windows"  # type: ignore[index]
    rej = check_update("c3", good(), 10, [[0, 0, 0], [3, 3, 3]], G, box=box)
    assert rej == Rejection("c3", "cube-outside", rej.reason) and "c3 (cube-outside)" in str(rej)  # type: ignore[union-attr]
    assert check_update("c3", good(), 10, [[0, 0, 0], [3, 3, 3]], G, box=box, cubes=False) is None
    rs = [Rejection("a", "timeout", ""), Rejection("b", "non-finite", ""), Rejection("c", "timeout", "")]
    assert count_kinds(rs) == {"timeout": 2, "non-finite": 1} and set(count_kinds(rs)) <= set(REJECTION_KINDS)


def test_reachable_box_holds_the_arm_and_is_bounded():
    arm = load_arm_cached(RobotSpec())
    box = arm_reachable_box(RobotSpec())
    assert arm_reachable_box(RobotSpec()) is box  # cached
    # any joint configuration within the limits (new seed, joint-limit corners) lies inside
    q = np.random.default_rng(123).uniform(arm.q_lower, arm.q_upper, (2000, arm.n))
    q = np.vstack([q, arm.q_lower, arm.q_upper])
    p = arm.fk(q)
    assert np.all(p >= box[0]) and np.all(p <= box[1])
    # the Baxter arm reaches about 1.2 m from its shoulder: the box is a few metres wide
    assert np.all(box[1] - box[0] < 3.0) and np.all(box[1] - box[0] > 1.0)
    small = reachable_box(arm.q_lower, arm.q_upper, arm.fk, samples=500, margin=0.0, seed=1)
    assert np.all(small[0] >= box[0]) and np.all(small[1] <= box[1])


def test_weight_cap_by_hand_and_the_forged_cube_bound():
    # [0.7, 0.1, 0.1, 0.1] capped at 0.5: the excess 0.2 shared equally -> 0.5, 1/6, 1/6, 1/6
    np.testing.assert_allclose(cap_weights([0.7, 0.1, 0.1, 0.1], 0.5), [0.5, 1 / 6, 1 / 6, 1 / 6])
    # two over the cap: [0.45, 0.45, 0.06, 0.04] at 0.3 -> 0.3, 0.3, then 0.4 shared 0.06 : 0.04
    np.testing.assert_allclose(cap_weights([0.45, 0.45, 0.06, 0.04], 0.3), [0.3, 0.3, 0.24, 0.16])
    # a second pass: [0.6, 0.3, 0.1] at 0.4 -> 0.4, 0.45, 0.15 -> 0.4, 0.4, 0.2
    np.testing.assert_allclose(cap_weights([0.6, 0.3, 0.1], 0.4), [0.4, 0.4, 0.2])
    np.testing.assert_array_equal(cap_weights([0.25] * 4, 0.5), [0.25] * 4)
    with pytest.raises(ConfigError, match="cannot hold 4 weights"):
        cap_weights([0.25] * 4, 0.2)
    # the forged-cube attack: three overlapping honest cubes and one client claiming the whole
    # reachable box (overlaps everyone, overlapped by nobody relative to its volume)
    honest = np.array([[[0.0, 0, 0], [0.3, 0.3, 0.3]], [[0.1, 0, 0], [0.4, 0.3, 0.3]],
                       [[0.2, 0, 0], [0.5, 0.3, 0.3]]])
    box = arm_reachable_box(RobotSpec())
    cubes = np.concatenate([box[None], honest])
    w = fedcube_weights(cubes)
    assert w[0] > 2.5 / 4  # the paper's rule: the forger takes most of the average
    assert check_cube(cubes[0], box, 1e-6) is None  # and its cube is plausible
    capped = cap_weights(w, CUBE_CAP / 4)
    assert capped[0] == pytest.approx(CUBE_CAP / 4) and capped.sum() == pytest.approx(1.0)
    # the others keep their order
    assert np.all(np.diff(capped[1:]) == pytest.approx(np.diff(w[1:]) * (1 - capped[0]) / (1 - w[0])))


def test_fault_specs_and_their_effect():
    faults = parse_faults("3:2:nan, spiral_p15_t70_1:*:scale=-2,5:1:forged-cube")
    assert fault_for(faults, "x", 3, 2) == "nan" and fault_for(faults, "x", 3, 1) == ""
    assert fault_for(faults, "spiral_p15_t70_1", 9, 7) == "scale=-2"
    assert fault_for(faults, "y", 5, 1) == "forged-cube=3;0;0;0.02"
    for bad, msg in (("3:2", "not CLIENT:ROUND:KIND"), ("3:0:nan", "round must be"), ("3:1:melt", "unknown kind"),
                     ("3:1:scale=x", "not a number"), ("3:1:forged-cube=1;2", "forged-cube takes")):
        with pytest.raises(ConfigError, match=msg):
            parse_faults(bad)
    w, glob, cube = good(), G, np.array([[0.0, 0, 0], [0.1, 0.1, 0.1]])
    for spec, kind in (("nan", "non-finite"), ("shape", "shape"), ("names", "names"), ("dtype", "dtype")):
        arrays, _, _ = apply_fault(spec, w, 10, cube, glob)
        assert check_arrays(arrays, glob)[0] == kind  # type: ignore[index]
    arrays, _, _ = apply_fault("scale=-5", w, 10, cube, glob)
    np.testing.assert_allclose(arrays["b"], -5 * np.ones(3))
    _, windows, _ = apply_fault("windows=1000", w, 10, cube, glob)
    _, _, forged = apply_fault("forged-cube=0.1;0.2;0.3;0.01", w, 10, cube, glob)
    assert windows == 1000 and np.allclose(forged, [[0.1, 0.2, 0.3], [0.11, 0.21, 0.31]])
    with pytest.raises(RuntimeError, match="injected fault"):
        apply_fault("error", w, 10, cube, glob)
    assert apply_fault("", w, 10, cube, glob)[0] is w
