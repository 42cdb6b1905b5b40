"""The hybrid's linear residual stage: ridge regression on physically motivated window features.

Between the prior and the network, ``tau ~ prior + Phi(window) W + network``. The features
``Phi`` of a window centred on sample c (all joints, shape (p,) with p = n (5 + L - 1) + 1):

- the prior torque at c (n), N m: lets the stage rescale or mix the prior's joints;
- q[c], dq[c] (n each): offsets, gravity and viscous errors the prior misses;
- tanh(dq[c] / v) for v in ``TANH_VELOCITIES`` (n each): Coulomb-like friction, two smoothings;
- dq[c + k] - dq[c] for k = -h..h, k != 0 (n (L - 1)): the velocity history, which spans the
  window's acceleration estimates (a Savitzky-Golay ddq is a fixed combination of them), the
  series-elastic and filter lags;
- 1: the bias.

The fit uses only sufficient statistics that add over disjoint data, like the identification
(prior/statistics.py): per group g (a file, or a client) ``G_g = Phi^T Phi`` (p, p),
``H_g = Phi^T r`` (p, n), ``E_g = r^T r`` per joint (n,) and the count, with r = tau - prior.
``solve_stage`` sums the groups, scales every non-bias column by its standard deviation and
solves ``(G + lambda N D^2) W = H`` per joint, ``lambda`` chosen per joint from ``RIDGE_GRID`` by
leave-one-group-out cross-validation on the same statistics (each fold's squared error is
``E_g - 2 w^T H_g + w^T G_g w``); a single group gets ``DEFAULT_RIDGE``. Federated, each client's
statistics are one group: the server's solve equals the centralised one on the same groups.

``residual_scale`` is the RMS per joint of what the stage leaves (computed from the same
statistics): the network's target is that remainder divided by it, so it starts near unit scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ifl_hybrid.errors import ConfigError, DataFormatError

TANH_VELOCITIES = (0.02, 0.2)
"""rad/s: the smoothings of the two Coulomb-like features tanh(dq / v)."""
RIDGE_GRID = tuple(float(x) for x in np.logspace(-8, 0, 17))
"""Candidate ridges (per sample, on standardised columns), chosen per joint by cross-validation."""
DEFAULT_RIDGE = 1e-4
"""The ridge when there is a single group (no cross-validation possible)."""
CHUNK = 8192
"""Windows per block of feature rows (bounds the memory: CHUNK x p doubles)."""


def n_stage_features(n: int, window: int) -> int:
    """p: the number of stage features for n joints and ``window``-sample windows."""
    return n * (3 + len(TANH_VELOCITIES) + window - 1) + 1


def stage_features(q: np.ndarray, dq: np.ndarray, prior: np.ndarray, centres: np.ndarray, window: int) -> np.ndarray:
    """Features (N, p) of the windows centred on ``centres`` (N,) of the row arrays q, dq, prior (R, n)."""
    h = window // 2
    c = np.asarray(centres, dtype=np.int64)
    dqc = dq[c]
    parts = [prior[c], q[c], dqc] + [np.tanh(dqc / v) for v in TANH_VELOCITIES]
    parts += [dq[c + k] - dqc for k in range(-h, h + 1) if k != 0]
    parts.append(np.ones((c.shape[0], 1)))
    return np.concatenate([np.asarray(a, dtype=np.float64) for a in parts], axis=1)


def stage_torque(q: np.ndarray, dq: np.ndarray, prior: np.ndarray, centres: np.ndarray, window: int,
                 coef: np.ndarray) -> np.ndarray:
    """The stage's torque ``Phi @ coef`` at the windows centred on ``centres`` (N,), (N, n), N m, in blocks of
    ``CHUNK`` windows."""
    out = [stage_features(q, dq, prior, centres[i:i + CHUNK], window) @ coef for i in range(0, len(centres), CHUNK)]
    return np.concatenate(out) if out else np.zeros((0, coef.shape[1]))


@dataclass(frozen=True, eq=False)
class StageStatistics:
    """Per group: ``gram`` (K, p, p), ``moment`` (K, p, n), ``energy`` (K, n), ``count`` (K,)."""

    gram: np.ndarray
    moment: np.ndarray
    energy: np.ndarray
    count: np.ndarray

    @property
    def groups(self) -> int:
        """K, the number of groups (files or clients)."""
        return int(self.count.shape[0])

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The statistics as named arrays (for a Flower ArrayRecord)."""
        return {"gram": self.gram, "moment": self.moment, "energy": self.energy, "count": self.count}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> StageStatistics:
        """From ``to_arrays``; DataFormatError when an array is missing or the shapes disagree."""
        try:
            g, m, e, c = (np.asarray(arrays[k], dtype=np.float64) for k in ("gram", "moment", "energy", "count"))
        except KeyError as exc:
            raise DataFormatError(f"linear-stage statistics: missing array {exc}") from None
        k, p = g.shape[0], g.shape[1]
        if g.shape != (k, p, p) or m.shape[:2] != (k, p) or e.shape != (k, m.shape[2]) or c.shape != (k,):
            raise DataFormatError(f"linear-stage statistics: inconsistent shapes gram {g.shape}, moment {m.shape}, "
                                  f"energy {e.shape}, count {c.shape}")
        return cls(g, m, e, c)

    @staticmethod
    def concat(parts: Sequence[StageStatistics]) -> StageStatistics:
        """The groups of several statistics side by side (e.g. every client's)."""
        if not parts:
            raise ConfigError("no linear-stage statistics to combine")
        shapes = {(p.gram.shape[1:], p.moment.shape[2]) for p in parts}
        if len(shapes) != 1:
            raise ConfigError(f"linear-stage statistics of different shapes: {sorted(shapes)}")
        return StageStatistics(*(np.concatenate([getattr(p, k) for p in parts])
                                 for k in ("gram", "moment", "energy", "count")))


def stage_statistics(q: np.ndarray, dq: np.ndarray, tau: np.ndarray, prior: np.ndarray, centres: np.ndarray,
                     groups: np.ndarray, window: int) -> StageStatistics:
    """The statistics of the windows ``centres`` (N,) with group labels ``groups`` (N,) (0..K-1)."""
    c, g = np.asarray(centres, np.int64), np.asarray(groups, np.int64)
    n, p = tau.shape[1], n_stage_features(tau.shape[1], window)
    k = int(g.max()) + 1 if g.size else 0
    gram, moment = np.zeros((k, p, p)), np.zeros((k, p, n))
    energy, count = np.zeros((k, n)), np.zeros(k)
    for i in range(0, c.shape[0], CHUNK):
        cc, gg = c[i:i + CHUNK], g[i:i + CHUNK]
        phi = stage_features(q, dq, prior, cc, window)
        r = np.asarray(tau[cc], np.float64) - np.asarray(prior[cc], np.float64)
        for grp in np.unique(gg):
            m = gg == grp
            gram[grp] += phi[m].T @ phi[m]
            moment[grp] += phi[m].T @ r[m]
            energy[grp] += (r[m] ** 2).sum(0)
            count[grp] += m.sum()
    if not np.all(np.isfinite(gram)) or not np.all(np.isfinite(moment)):
        raise DataFormatError("linear-stage statistics: a non-finite feature or residual in the training windows")
    return StageStatistics(gram, moment, energy, count)


@dataclass(frozen=True)
class StageFit:
    """The solved stage: ``coef`` (p, n), ``ridge`` per joint (n,), the RMS per joint of the residual
    before (``rms_before``) and after (``residual_scale``) the stage on the training data, N m, and the
    cross-validated RMS after it (``cv_rms``; NaN with a single group)."""

    coef: np.ndarray
    ridge: np.ndarray
    rms_before: np.ndarray
    residual_scale: np.ndarray
    cv_rms: np.ndarray


def _solve(gram: np.ndarray, moment: np.ndarray, d2: np.ndarray, lam: float, count: float) -> np.ndarray:
    a = gram + lam * count * np.diag(d2)
    try:
        return np.linalg.solve(a, moment)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(a, moment, rcond=None)[0]


def _sse(gram: np.ndarray, moment: np.ndarray, energy: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Squared error per joint of coefficients w (p, n) on statistics (G, H, E)."""
    return energy - 2 * np.einsum("pj,pj->j", w, moment) + np.einsum("pj,pq,qj->j", w, gram, w)


def solve_stage(stats: StageStatistics, ridge_grid: Sequence[float] = RIDGE_GRID) -> StageFit:
    """Ridge coefficients of the stage from summed statistics, the ridge per joint by leave-one-group-out CV."""
    total = stats.count.sum()
    if total < 2:
        raise DataFormatError("linear stage: fewer than 2 training windows")
    G, H, E = stats.gram.sum(0), stats.moment.sum(0), stats.energy.sum(0)
    mean = G[-1] / total                                   # the bias column holds the column sums
    var = np.maximum(np.diag(G) / total - mean**2, 0.0)
    d2 = np.where(var > 0, var, 1.0)
    d2[-1] = 0.0                                           # the bias is not pulled
    n = H.shape[1]
    if stats.groups >= 2:
        cv = np.zeros((len(ridge_grid), n))
        for i, lam in enumerate(ridge_grid):
            for g in range(stats.groups):
                cnt = total - stats.count[g]
                if cnt < 2 or stats.count[g] == 0:
                    continue
                w = _solve(G - stats.gram[g], H - stats.moment[g], d2, lam, cnt)
                cv[i] += np.maximum(_sse(stats.gram[g], stats.moment[g], stats.energy[g], w), 0.0)
        best = np.argmin(cv, axis=0)
        ridge = np.asarray([ridge_grid[b] for b in best])
        cv_rms = np.sqrt(cv[best, np.arange(n)] / total)
    else:
        ridge, cv_rms = np.full(n, DEFAULT_RIDGE), np.full(n, np.nan)
    coef = np.zeros_like(H)
    for lam in np.unique(ridge):
        cols = ridge == lam
        coef[:, cols] = _solve(G, H[:, cols], d2, float(lam), total)
    after = np.sqrt(np.maximum(_sse(G, H, E, coef), 0.0) / total)
    before = np.sqrt(E / total)
    return StageFit(coef, ridge, before, np.maximum(after, 1e-6), cv_rms)
