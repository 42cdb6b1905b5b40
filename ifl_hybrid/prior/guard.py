"""Choices made on leave-one-fold-out statistics: the ridge, and per joint which model to keep.

The folds are statistics of disjoint groups of training data (each file; federated: each
client's files, so the server receives one set of statistics per file). For fold k the model
is fitted on the sum of the other folds' statistics and scored on fold k's *own statistics*:
joint j's held-out squared error of column weights c is ``c^T G_kj c - 2 c^T h_kj + e_kj``
(statistics.py), so cross-validation needs no pass over the data and federates exactly (the
same sums, in the same order, on the server as centrally).

- **ridge by CV** (``ridge_cv``): the ridge of RIDGE_GRID with the lowest mean over the joints
  of the held-out RMS (N m), pooled over the folds.
- **guard** (``guard``): per joint, the candidate model with the lowest pooled held-out RMS among
  ``nominal`` (the URDF and the Rethink spring, nothing fitted), ``identified`` (friction, bias
  and spring on the nominal RNEA) and, for ``identified-rbd``, the full fit; a simpler model is
  kept on ties. The friction-only candidate of an ``identified-rbd`` fit comes from the same
  statistics with the base parameters held at the URDF's (``friction_statistics``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.statistics import IdentificationStatistics

RIDGE_GRID = (0.01, 0.1, 1.0, 10.0)
"""Ridges (reference samples, solve.py) that ``ridge_cv`` chooses from."""
CANDIDATES = ("nominal", "identified", "identified-rbd")
"""The guard's models, simplest first (the first of equal held-out errors is kept)."""

Fit = Callable[[IdentificationStatistics], np.ndarray]
"""Fits on training statistics, returns column weights c (p,) in the statistics' columns."""


def check_folds(folds: Sequence[IdentificationStatistics], what: str) -> None:
    """ConfigError unless there are at least two folds, each with samples."""
    if len(folds) < 2:
        raise ConfigError(f"{what} needs the statistics of at least 2 folds (files or clients), got {len(folds)}")
    empty = [i for i, f in enumerate(folds) if f.samples == 0]
    if empty:
        files = ", ".join(folds[empty[0]].files) or "no files"
        raise ConfigError(f"{what}: fold {empty[0]} ({files}) holds no samples")


def held_out_squares(folds: Sequence[IdentificationStatistics], fit: Fit) -> np.ndarray:
    """Per joint, the held-out squared error summed over the folds, shape (n,), N^2 m^2: fold k scored by
    ``fit`` on the sum of the other folds (summed in fold order)."""
    total = np.zeros(folds[0].gram.shape[0])
    for k, held in enumerate(folds):
        train = [f for i, f in enumerate(folds) if i != k]
        total += held.squared_residuals(fit(sum(train[1:], train[0])))
    return total


def held_out_rms(folds: Sequence[IdentificationStatistics], fit: Fit) -> np.ndarray:
    """Per joint, the pooled held-out RMS, shape (n,), N m."""
    return np.sqrt(held_out_squares(folds, fit) / sum(f.samples for f in folds))


def choose_ridge(folds: Sequence[IdentificationStatistics], fit_at: Callable[[IdentificationStatistics, float],
                 np.ndarray], grid: Sequence[float] = RIDGE_GRID) -> tuple[float, dict[str, float]]:
    """The ridge of ``grid`` with the lowest mean held-out RMS over the joints, and each ridge's mean (N m)."""
    scores = {float(r): float(np.mean(held_out_rms(folds, functools.partial(fit_at_ridge, fit_at, float(r)))))
              for r in grid}
    best = min(scores, key=lambda r: scores[r])  # the first (smallest) ridge of equal scores
    return best, {f"{r:g}": v for r, v in scores.items()}


def fit_at_ridge(fit_at: Callable[[IdentificationStatistics, float], np.ndarray], ridge: float,
                 stats: IdentificationStatistics) -> np.ndarray:
    """``fit_at(stats, ridge)``: a candidate fit at a fixed ridge (for functools.partial)."""
    return fit_at(stats, ridge)


def guard_choice(rms: dict[str, np.ndarray]) -> list[str]:
    """Per joint, the candidate (keys of ``rms``, in CANDIDATES order) with the lowest held-out RMS."""
    names = [c for c in CANDIDATES if c in rms]
    table = np.stack([rms[c] for c in names])  # (candidates, n)
    return [names[i] for i in np.argmin(table, axis=0)]
