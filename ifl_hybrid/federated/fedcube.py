"""FedCube and FedCubeNQ client weights from bounding-cube overlap (the paper's equation 4).

For the C clients sampled in a round, with cubes C_c (min corner, max corner; m):

    s_c = - sum_{j != c} v(C_c intersect C_j) / v(C_c)          (<= 0; 0 = overlaps nobody)

The scores are normalised min-max over that round's clients from (-inf, 0] onto
[low, high] = [0.1, 1]: the most overlapped client gets ``low``, the least
overlapped ``high``. FedCube (with Q) multiplies each by the client's number of
training samples; FedCubeNQ does not. Weights are then divided by their sum.

Defined edge cases: no overlap at all, or all scores equal -> equal weights
(before the sample factor); two clients with identical cubes stay two clients;
a cube that is not finite, inverted, or of zero volume is rejected with an
``InvalidCubeError`` naming the client. The published code divides by 9 where it
should multiply by 0.9, so its weights lie in [0.1, 0.1 + 1/9]: pass
``high=REFERENCE_CODE_HIGH`` to reproduce it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ifl_hybrid.cubes import BoundingCube
from ifl_hybrid.errors import ConfigError, InvalidCubeError

PAPER_LOW, PAPER_HIGH = 0.1, 1.0
REFERENCE_CODE_HIGH = 0.1 + 1.0 / 9.0
"""The upper end of the published code's range ((x - min) / (max - min) / 9 + 0.1)."""


def _as_cubes(cubes: np.ndarray | Sequence[BoundingCube], labels: Sequence[str] | None) -> list[BoundingCube]:
    if isinstance(cubes, np.ndarray) or (len(cubes) and not isinstance(cubes[0], BoundingCube)):
        arr = np.asarray(cubes, dtype=float)
        if arr.ndim != 3 or arr.shape[1:] != (2, 3):
            raise InvalidCubeError(f"cubes must have shape (C, 2, 3) (min corner, max corner), got {arr.shape}")
        names = list(labels) if labels is not None else [f"client {i}" for i in range(arr.shape[0])]
        out = [BoundingCube(a[0], a[1], names[i]) for i, a in enumerate(arr)]
    else:
        out = list(cubes)
    for cube in out:
        cube.validate()
    return out


def overlap_scores(cubes: np.ndarray | Sequence[BoundingCube], labels: Sequence[str] | None = None) -> np.ndarray:
    """s_c = -sum_{j != c} v(C_c and C_j) / v(C_c) for each client, shape (C,), each <= 0."""
    cs = _as_cubes(cubes, labels)
    vols = np.array([c.volume for c in cs])
    C = len(cs)
    inter = np.zeros((C, C))
    for a in range(C):
        for b in range(a + 1, C):
            inter[a, b] = inter[b, a] = cs[a].intersection_volume(cs[b])
    return -inter.sum(axis=1) / vols


def normalise_scores(scores: np.ndarray, low: float = PAPER_LOW, high: float = PAPER_HIGH) -> np.ndarray:
    """Min-max map of the round's scores onto [low, high] (most overlapped -> low); equal if all equal."""
    s = np.asarray(scores, dtype=float)
    if not (0 < low <= high):
        raise ConfigError(f"FedCube range must satisfy 0 < low <= high, got low={low}, high={high}")
    lo, hi = float(s.min()), float(s.max())
    if hi - lo <= 1e-12 * max(1.0, abs(lo)):
        return np.full_like(s, high)
    return low + (s - lo) / (hi - lo) * (high - low)


def fedcube_weights(
    cubes: np.ndarray | Sequence[BoundingCube],
    samples: Sequence[float] | np.ndarray | None = None,
    low: float = PAPER_LOW,
    high: float = PAPER_HIGH,
    labels: Sequence[str] | None = None,
) -> np.ndarray:
    """Aggregation weights of a round's clients, shape (C,), summing to 1.

    Args:
        cubes: (C, 2, 3) array (min corner, max corner per client; m) or BoundingCubes.
        samples: training samples per client for FedCube (with Q); None for FedCubeNQ.
        low: lower end of the normalisation range (paper and published code: 0.1).
        high: upper end of the normalisation range (paper: 1; published code: 0.1 + 1/9).
        labels: client names for error messages (default "client <i>").
    """
    t = normalise_scores(overlap_scores(cubes, labels), low, high)
    if samples is not None:
        q = np.asarray(samples, dtype=float)
        if q.shape != t.shape or np.any(q <= 0) or not np.all(np.isfinite(q)):
            raise ConfigError(f"samples must be {t.shape[0]} positive counts, got {np.asarray(samples).tolist()}")
        t = t * q
    return t / t.sum()
