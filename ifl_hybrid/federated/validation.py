"""Server-side checks of a client's reply before it may enter a round's aggregate (no Flower here).

A reply is rejected, never repaired; the round goes on with the others. ``check_update``
returns ``None`` for a good reply or a ``Rejection`` (client, kind, reason); the kinds:

- ``error``: the client raised (Flower's error reply); ``crash``: its process died
  (the simulation's Ray actor; Flower reports a ``RayActorError``); ``timeout``: no reply
  within ``round-timeout`` (a dropout or straggler) - these three come from ``server_app.py``;
- ``format``: a record the server needs is missing or malformed (no ``arrays``, ``cube``, ...);
- ``names``, ``shape``, ``dtype``: the arrays' names, shapes or dtypes differ from the global model's;
- ``non-finite``: an array holds NaN or inf;
- ``norm``: the update ``||w - w_global||_2`` (over all arrays) exceeds ``max-update-norm``;
- ``windows``: the reported number of training windows is not a positive integer;
- ``cube-non-finite``, ``cube-inverted`` (min >= max on an axis), ``cube-volume`` (below
  ``cube-min-volume``), ``cube-outside`` (not inside the arm's reachable box).

The reachable box (``reachable_box``) is the bounding box of the tip's forward kinematics
over ``REACH_SAMPLES`` joint configurations drawn uniformly (seeded) inside the joint
limits, grown by ``REACH_MARGIN`` on every side: no honest cube, the bounding box of
positions the arm reached, can leave it.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

REJECTION_KINDS = ("error", "crash", "timeout", "format", "names", "shape", "dtype", "non-finite", "norm",
                   "windows", "cube-non-finite", "cube-inverted", "cube-volume", "cube-outside")
REACH_SAMPLES = 50_000
REACH_MARGIN = 0.05
"""m: the reachable box is the sampled FK box grown by 5 cm per side (sampling misses the extremes by mm)."""


@dataclass(frozen=True)
class Rejection:
    """A reply left out of a round: which client, the kind (one of ``REJECTION_KINDS``), why."""

    client: str
    kind: str
    reason: str

    def __str__(self) -> str:
        return f"{self.client} ({self.kind}): {self.reason}"


def update_norm(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray]) -> float:
    """||w - w_ref||_2 over all arrays (float64), the arrays' names and shapes assumed equal."""
    return float(np.sqrt(sum(float(np.sum((np.asarray(arrays[k], np.float64) - np.asarray(v, np.float64)) ** 2))
                             for k, v in reference.items())))


def check_arrays(arrays: Mapping[str, Any], reference: Mapping[str, np.ndarray],
                 max_update_norm: float = 0.0) -> tuple[str, str] | None:
    """(kind, reason) if the arrays do not fit the global model ``reference``, else None.

    Names (the same set), then per array shape, dtype and finite values, then the
    update norm when ``max_update_norm`` > 0.
    """
    got, want = set(arrays), set(reference)
    if got != want:
        extra, missing = sorted(got - want), sorted(want - got)
        parts = ([f"missing {', '.join(missing)}"] if missing else []) + ([f"unknown {', '.join(extra)}"]
                                                                          if extra else [])
        return "names", "arrays " + "; ".join(parts)
    for k, ref in reference.items():
        a = arrays[k]
        if not isinstance(a, np.ndarray):
            return "dtype", f"array {k!r} is a {type(a).__name__}, not an ndarray"
        if a.shape != np.shape(ref):
            return "shape", f"array {k!r} has shape {a.shape}, the global model {np.shape(ref)}"
        if a.dtype != np.asarray(ref).dtype:
            return "dtype", f"array {k!r} has dtype {a.dtype}, the global model {np.asarray(ref).dtype}"
        if not np.all(np.isfinite(a)):
            n = int(np.size(a) - np.count_nonzero(np.isfinite(a)))
            return "non-finite", f"array {k!r} holds {n} non-finite value(s)"
    if max_update_norm > 0:
        norm = update_norm(arrays, reference)
        if not norm <= max_update_norm:
            return "norm", f"update norm {norm:.4g} exceeds max-update-norm {max_update_norm:g}"
    return None


def check_cube(cube: Any, box: np.ndarray | None = None, min_volume: float = 0.0) -> tuple[str, str] | None:
    """(kind, reason) if a client's cube (2, 3) (min, max corners; m) is implausible, else None.

    Finite; min < max on each axis; volume >= ``min_volume`` (m^3); inside ``box`` (2, 3) when given.
    """
    try:
        c = np.asarray(cube, dtype=float).reshape(2, 3)
    except (TypeError, ValueError):
        return "format", f"cube is not a (2, 3) array of numbers: {cube!r}"
    if not np.all(np.isfinite(c)):
        return "cube-non-finite", f"cube corners are not finite ({c.tolist()})"
    bad = [ax for ax, e in zip("xyz", c[1] - c[0], strict=True) if not e > 0]
    if bad:
        return "cube-inverted", f"cube has min >= max on axis {', '.join(bad)} ({c.tolist()})"
    vol = float(np.prod(c[1] - c[0]))
    if vol < min_volume:
        return "cube-volume", f"cube volume {vol:.3g} m^3 is below cube-min-volume {min_volume:g} m^3"
    if box is not None and not (np.all(c[0] >= box[0]) and np.all(c[1] <= box[1])):
        return "cube-outside", (f"cube {np.round(c, 3).tolist()} m is not inside the arm's reachable box "
                                f"{np.round(box, 3).tolist()} m")
    return None


def check_windows(windows: Any) -> tuple[str, str] | None:
    """(kind, reason) unless the reported training windows are a positive integer."""
    if isinstance(windows, bool) or not isinstance(windows, int | np.integer) or windows < 1:
        return "windows", f"num-examples must be a positive integer, got {windows!r}"
    return None


def check_description(client: str, windows: Any, cube: Any, *, box: np.ndarray | None = None,
                      min_volume: float = 0.0, cubes: bool = True) -> Rejection | None:
    """The checks on what a reply says of its round besides its arrays: the windows, and (``cubes``: the cube
    strategies) the cube; None if they pass. A secure round checks its clients' descriptions with it."""
    found = check_windows(windows)
    if found is None and cubes:
        found = check_cube(cube, box, min_volume)
    return Rejection(client, *found) if found else None


def check_update(client: str, arrays: Mapping[str, Any], windows: Any, cube: Any,
                 reference: Mapping[str, np.ndarray], *, max_update_norm: float = 0.0,
                 box: np.ndarray | None = None, min_volume: float = 0.0, cubes: bool = True) -> Rejection | None:
    """Every check on one reply: its arrays (``check_arrays``), then ``check_description``; None if it passes."""
    found = check_arrays(arrays, reference, max_update_norm)
    if found:
        return Rejection(client, *found)
    return check_description(client, windows, cube, box=box, min_volume=min_volume, cubes=cubes)


def count_kinds(rejections: Sequence[Rejection]) -> dict[str, int]:
    """Rejections per kind, in ``REJECTION_KINDS`` order (only kinds that occurred)."""
    kinds = [r.kind for r in rejections]
    return {k: kinds.count(k) for k in REJECTION_KINDS if k in kinds}


def reachable_box(q_lower: np.ndarray, q_upper: np.ndarray, fk: Any, samples: int = REACH_SAMPLES,
                  margin: float = REACH_MARGIN, seed: int = 0) -> np.ndarray:
    """(2, 3) min/max corners (m) of the tip over ``samples`` uniform joint configurations in
    [q_lower, q_upper] (rad), grown by ``margin`` m; ``fk``: (N, n) rad -> (N, 3) m (``Arm.fk``)."""
    lo, hi = np.asarray(q_lower, float), np.asarray(q_upper, float)
    q = np.random.default_rng(seed).uniform(lo, hi, size=(int(samples), lo.shape[0]))
    p = np.asarray(fk(q), float)
    return np.stack([p.min(axis=0) - margin, p.max(axis=0) + margin])


@functools.lru_cache(maxsize=4)
def arm_reachable_box(robot: Any) -> np.ndarray:
    """``reachable_box`` of a ``RobotSpec``'s arm (cached per process: ~0.1 s for 50,000 configurations)."""
    from ifl_hybrid.federated.local import load_arm_cached

    arm = load_arm_cached(robot)
    return reachable_box(arm.q_lower, arm.q_upper, arm.fk)
