"""Error metrics of torque predictions, as the paper defines them.

All take ``target`` and ``prediction`` of shape (T, n) in N m.

- MAE per joint (the paper's equation 5) and its mean over joints.
- RMSE per joint.
- r^2 pooled over all joints around one global mean (the paper's equation 6):
  ``1 - sum (tau - tau_hat)^2 / sum (tau - mean(tau))^2``, the mean taken over
  all T x J target values. The sums of squares are around the *target*; the
  published PyTorch code swaps the two (a bug) and is not followed.
- r^2 per joint, the same formula on one column.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ifl_hybrid.errors import DataFormatError


def _check(target: np.ndarray, prediction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(target, dtype=float)
    p = np.asarray(prediction, dtype=float)
    if t.shape != p.shape or t.ndim != 2 or t.shape[0] == 0:
        raise DataFormatError(f"target and prediction must both be (T, n) with T >= 1; got {t.shape} and {p.shape}")
    return t, p


def mae(target: np.ndarray, prediction: np.ndarray) -> np.ndarray:
    """Mean absolute error per joint, shape (n,), N m (eq. 5)."""
    t, p = _check(target, prediction)
    return np.mean(np.abs(t - p), axis=0)


def rmse(target: np.ndarray, prediction: np.ndarray) -> np.ndarray:
    """Root mean squared error per joint, shape (n,), N m."""
    t, p = _check(target, prediction)
    return np.sqrt(np.mean((t - p) ** 2, axis=0))


def r2_pooled(target: np.ndarray, prediction: np.ndarray) -> float:
    """The paper's pooled coefficient of determination (eq. 6), around the target's global mean."""
    t, p = _check(target, prediction)
    ss_res = float(np.sum((t - p) ** 2))
    ss_tot = float(np.sum((t - t.mean()) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")


def r2_per_joint(target: np.ndarray, prediction: np.ndarray) -> np.ndarray:
    """r^2 of each joint around that joint's own mean, shape (n,)."""
    t, p = _check(target, prediction)
    ss_res = np.sum((t - p) ** 2, axis=0)
    ss_tot = np.sum((t - t.mean(axis=0)) ** 2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ss_tot > 0, 1.0 - ss_res / ss_tot, np.nan)


def correlation_per_joint(target: np.ndarray, prediction: np.ndarray) -> np.ndarray:
    """Pearson correlation of prediction and target per joint, shape (n,)."""
    t, p = _check(target, prediction)
    tc, pc = t - t.mean(axis=0), p - p.mean(axis=0)
    den = np.sqrt(np.sum(tc**2, axis=0) * np.sum(pc**2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, np.sum(tc * pc, axis=0) / den, np.nan)


def error_report(target: np.ndarray, prediction: np.ndarray, joint_names: Sequence[str]) -> dict[str, Any]:
    """One model's figures in the toolkit's JSON shape.

    ``{"mae": {joint: v}, "rmse": {joint: v}, "r2": {joint: v}, "corr": {joint: v},
    "mean_mae": v, "r2_pooled": v, "samples": T}``
    """
    m, r, q = mae(target, prediction), rmse(target, prediction), r2_per_joint(target, prediction)
    names = list(joint_names)
    if len(names) != m.shape[0]:
        raise DataFormatError(f"{len(names)} joint names for {m.shape[0]} columns")
    return {
        "mae": dict(zip(names, m.tolist(), strict=True)),
        "rmse": dict(zip(names, r.tolist(), strict=True)),
        "r2": dict(zip(names, q.tolist(), strict=True)),
        "corr": dict(zip(names, correlation_per_joint(target, prediction).tolist(), strict=True)),
        "mean_mae": float(m.mean()),
        "r2_pooled": r2_pooled(target, prediction),
        "samples": int(np.asarray(target).shape[0]),
    }
