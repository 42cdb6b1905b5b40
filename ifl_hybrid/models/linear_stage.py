"""The hybrid's linear residual stage: ridge regression on physically motivated window features.

Between the prior and the network, ``tau ~ prior + Phi(window) W + network``. The features
``Phi`` of a window centred on sample c (all joints, shape (p,), ``n_stage_features``):

- the prior torque at c (n), N m: lets the stage rescale or mix the prior's joints;
- the joint angles at c (``angles``): ``none``: no angle features (0), configuration-dependent
  errors left to the prior's identification and to the network; ``sincos``: sin q[c], cos q[c]
  (2 n): gravity-, spring- and offset-like errors as the bounded functions of q they physically
  are; ``linear``: q[c] (n), which a held-out motion outside the training workspace extrapolates
  without bound;
- dq[c] (n): viscous errors the prior misses;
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

*Robust fit* (``robust_stage``, ``model.stage-huber-passes``): Huber's loss by iteratively reweighted
least squares. Each pass weighs every window and joint by ``min(1, delta_j / |r_j - Phi w_j|)`` around
the previous pass's coefficients (``delta_j`` = ``stage-huber-delta`` x the plain fit's residual RMS
of joint j, fixed) and solves again from the weighted statistics, which are per joint (``G`` (K, n,
p, p), the counts (K, n): the sums of the weights), with the same ridge cross-validation. The
figures (``rms_before``, ``residual_scale``) stay the plain, unweighted RMS: the final coefficients
evaluated on the plain statistics. Federated, each pass is one more round-0 query that carries the
current coefficients; the clients return their statistics reweighted around them.

``residual_scale`` is the RMS per joint of what the stage leaves (computed from the same
statistics): the network's target is that remainder divided by it, so it starts near unit scale.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ifl_hybrid.errors import ConfigError, DataFormatError

STAGE_ANGLES = ("none", "sincos", "linear")
"""How the stage reads the joint angles (``model.stage-angles``): not at all, as sin q and cos q, or q itself."""
TANH_VELOCITIES = (0.02, 0.2)
"""rad/s: the smoothings of the two Coulomb-like features tanh(dq / v)."""
RIDGE_GRID = tuple(float(x) for x in np.logspace(-8, 0, 17))
"""Candidate ridges (per sample, on standardised columns), chosen per joint by cross-validation."""
DEFAULT_RIDGE = 1e-4
"""The ridge when there is a single group (no cross-validation possible)."""
CHUNK = 8192
"""Windows per block of feature rows (bounds the memory: CHUNK x p doubles)."""


def check_stage_angles(angles: str) -> None:
    """ConfigError naming ``model.stage-angles`` unless ``angles`` is one of ``STAGE_ANGLES``."""
    if angles not in STAGE_ANGLES:
        raise ConfigError(f"model.stage-angles: unknown form {angles!r}; forms: {', '.join(STAGE_ANGLES)}")


def angle_features(qc: Any, angles: str, sin: Callable[[Any], Any] = np.sin,
                   cos: Callable[[Any], Any] = np.cos) -> list[Any]:
    """The angle feature blocks of the form ``angles`` at the centre angles ``qc``: [sin, cos], [q] or [];
    ``sin`` / ``cos`` those of the array library (numpy here, CasADi in control/casadi_model.py)."""
    check_stage_angles(angles)
    if angles == "sincos":
        return [sin(qc), cos(qc)]
    return [qc] if angles == "linear" else []


def n_stage_features(n: int, window: int, angles: str = "linear") -> int:
    """p: the number of stage features for n joints, ``window``-sample windows and the ``angles`` form."""
    return n * (2 + len(angle_features(0.0, angles)) + len(TANH_VELOCITIES) + window - 1) + 1


def stage_features(q: np.ndarray, dq: np.ndarray, prior: np.ndarray, centres: np.ndarray, window: int,
                   angles: str = "linear") -> np.ndarray:
    """Features (N, p) of the windows centred on ``centres`` (N,) of the row arrays q, dq, prior (R, n)."""
    check_stage_angles(angles)
    h = window // 2
    c = np.asarray(centres, dtype=np.int64)
    dqc = dq[c]
    qc = np.asarray(q[c], dtype=np.float64)
    parts = [prior[c], *angle_features(qc, angles)]
    parts += [dqc] + [np.tanh(dqc / v) for v in TANH_VELOCITIES]
    parts += [dq[c + k] - dqc for k in range(-h, h + 1) if k != 0]
    parts.append(np.ones((c.shape[0], 1)))
    return np.concatenate([np.asarray(a, dtype=np.float64) for a in parts], axis=1)


def stage_torque(q: np.ndarray, dq: np.ndarray, prior: np.ndarray, centres: np.ndarray, window: int,
                 coef: np.ndarray, angles: str = "linear") -> np.ndarray:
    """The stage's torque ``Phi @ coef`` at the windows centred on ``centres`` (N,), (N, n), N m, in blocks of
    ``CHUNK`` windows."""
    out = [stage_features(q, dq, prior, centres[i:i + CHUNK], window, angles) @ coef
           for i in range(0, len(centres), CHUNK)]
    return np.concatenate(out) if out else np.zeros((0, coef.shape[1]))


@dataclass(frozen=True, eq=False)
class StageStatistics:
    """Per group: ``gram`` (K, p, p), ``moment`` (K, p, n), ``energy`` (K, n), ``count`` (K,); weighted
    (a robust pass), per joint: ``gram`` (K, n, p, p) and ``count`` (K, n), the sums of the weights."""

    gram: np.ndarray
    moment: np.ndarray
    energy: np.ndarray
    count: np.ndarray

    @property
    def groups(self) -> int:
        """K, the number of groups (files or clients)."""
        return int(self.count.shape[0])

    @property
    def weighted(self) -> bool:
        """Whether the statistics are a robust pass's, weighted per joint."""
        return self.gram.ndim == 4

    def joint(self, j: int) -> StageStatistics:
        """Joint j's statistics alone (one target column), unweighted in form."""
        if not self.weighted:
            return StageStatistics(self.gram, self.moment[:, :, j:j + 1], self.energy[:, j:j + 1], self.count)
        return StageStatistics(self.gram[:, j], self.moment[:, :, j:j + 1], self.energy[:, j:j + 1], self.count[:, j])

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
        k, p = m.shape[0], m.shape[1]
        n = m.shape[2] if m.ndim == 3 else -1
        plain = g.shape == (k, p, p) and c.shape == (k,)
        weighted = g.shape == (k, n, p, p) and c.shape == (k, n)
        if not (plain or weighted) or m.shape != (k, p, n) or e.shape != (k, n):
            raise DataFormatError(f"linear-stage statistics: inconsistent shapes gram {g.shape}, moment {m.shape}, "
                                  f"energy {e.shape}, count {c.shape}")
        return cls(g, m, e, c)

    @staticmethod
    def concat(parts: Sequence[StageStatistics]) -> StageStatistics:
        """The groups of several statistics side by side (e.g. every client's)."""
        if not parts:
            raise ConfigError("no linear-stage statistics to combine")
        shapes = {(p.gram.shape[1:], p.moment.shape[2], p.count.shape[1:]) for p in parts}
        if len(shapes) != 1:
            raise ConfigError(f"linear-stage statistics of different shapes: {sorted(shapes)}")
        return StageStatistics(*(np.concatenate([getattr(p, k) for p in parts])
                                 for k in ("gram", "moment", "energy", "count")))


def stage_statistics(q: np.ndarray, dq: np.ndarray, tau: np.ndarray, prior: np.ndarray, centres: np.ndarray,
                     groups: np.ndarray, window: int, angles: str = "linear",
                     around: StageWeighting | None = None) -> StageStatistics:
    """The statistics of the windows ``centres`` (N,) with group labels ``groups`` (N,) (0..K-1); with
    ``around``, a robust pass's, weighted per joint by Huber's weights around its coefficients."""
    c, g = np.asarray(centres, np.int64), np.asarray(groups, np.int64)
    n, p = tau.shape[1], n_stage_features(tau.shape[1], window, angles)
    k = int(g.max()) + 1 if g.size else 0
    if around is not None:
        around.check(p, n)
    gram = np.zeros((k, p, p) if around is None else (k, n, p, p))
    moment, energy = np.zeros((k, p, n)), np.zeros((k, n))
    count = np.zeros(k if around is None else (k, n))
    for i in range(0, c.shape[0], CHUNK):
        cc, gg = c[i:i + CHUNK], g[i:i + CHUNK]
        phi = stage_features(q, dq, prior, cc, window, angles)
        r = np.asarray(tau[cc], np.float64) - np.asarray(prior[cc], np.float64)
        w = None if around is None else around.weights(phi, r)
        for grp in np.unique(gg):
            m = gg == grp
            if w is None:
                gram[grp] += phi[m].T @ phi[m]
                moment[grp] += phi[m].T @ r[m]
                energy[grp] += (r[m] ** 2).sum(0)
                count[grp] += m.sum()
                continue
            wm = w[m]
            for j in range(n):
                gram[grp, j] += (phi[m] * wm[:, j:j + 1]).T @ phi[m]
            moment[grp] += np.einsum("np,nj->pj", phi[m], wm * r[m])
            energy[grp] += (wm * r[m] ** 2).sum(0)
            count[grp] += wm.sum(0)
    if not np.all(np.isfinite(gram)) or not np.all(np.isfinite(moment)):
        raise DataFormatError("linear-stage statistics: a non-finite feature or residual in the training windows")
    return StageStatistics(gram, moment, energy, count)


HUBER_DELTA = 0.5
"""The robust stage's default Huber threshold per joint (``model.stage-huber-delta``), in units of that
joint's residual RMS after the plain stage."""


@dataclass(frozen=True)
class StageWeighting:
    """A robust pass's weighting: Huber's weights ``min(1, delta_j / |r_j - Phi coef_j|)`` around the
    coefficients ``coef`` (p, n), thresholds ``delta`` (n,), N m."""

    coef: np.ndarray
    delta: np.ndarray

    def check(self, p: int, n: int) -> None:
        """ConfigError unless the weighting fits a stage of p features and n joints."""
        if np.shape(self.coef) != (p, n) or np.shape(self.delta) != (n,):
            raise ConfigError(f"linear stage: a robust pass around coefficients of shape {np.shape(self.coef)} and "
                              f"thresholds {np.shape(self.delta)}, the stage has ({p}, {n}) and ({n},)")
        if not (np.all(np.isfinite(self.coef)) and np.all(np.asarray(self.delta) > 0)):
            raise ConfigError("linear stage: a robust pass needs finite coefficients and thresholds > 0")

    def weights(self, phi: np.ndarray, r: np.ndarray) -> np.ndarray:
        """(N, n) weights of the rows ``phi`` (N, p) with residuals ``r`` (N, n)."""
        e = np.abs(r - phi @ self.coef)
        return np.minimum(1.0, np.asarray(self.delta)[None, :] / np.maximum(e, 1e-300))

    def to_dict(self) -> dict[str, list]:
        """JSON-able (floats round-trip exactly)."""
        return {"coef": np.asarray(self.coef, np.float64).tolist(),
                "delta": np.asarray(self.delta, np.float64).tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, list]) -> StageWeighting:
        """From ``to_dict``; ConfigError when malformed."""
        try:
            return cls(np.asarray(d["coef"], np.float64), np.asarray(d["delta"], np.float64))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"linear stage: a malformed robust pass ({type(exc).__name__}: {exc})") from None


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
    huber_passes: int = 0
    huber_delta: np.ndarray | None = None
    """The robust fit's passes and thresholds per joint (N m); None for a plain fit."""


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
    """Ridge coefficients of the stage from summed statistics, the ridge per joint by leave-one-group-out CV
    (weighted statistics: each joint from its own; the figures are then weighted RMS)."""
    if stats.weighted:
        fits = [solve_stage(stats.joint(j), ridge_grid) for j in range(stats.moment.shape[2])]
        def cat(k: str) -> np.ndarray:
            return np.concatenate([getattr(f, k) for f in fits], axis=-1)

        return StageFit(cat("coef"), cat("ridge"), cat("rms_before"), cat("residual_scale"), cat("cv_rms"))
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
    before = np.sqrt(E / total)
    return StageFit(coef, ridge, before, np.maximum(plain_rms(stats, coef), 1e-6), cv_rms)


def plain_rms(stats: StageStatistics, coef: np.ndarray) -> np.ndarray:
    """RMS per joint (n,), N m, of what coefficients ``coef`` (p, n) leave on plain statistics."""
    if stats.weighted:
        raise ConfigError("linear stage: plain figures need the unweighted statistics")
    G, H, E = stats.gram.sum(0), stats.moment.sum(0), stats.energy.sum(0)
    return np.sqrt(np.maximum(_sse(G, H, E, coef), 0.0) / stats.count.sum())


def robust_stage(plain: StageStatistics, reweigh: Callable[[StageWeighting], StageStatistics], *,
                 huber_passes: int = 0, huber_delta: float = HUBER_DELTA,
                 ridge_grid: Sequence[float] = RIDGE_GRID) -> StageFit:
    """The stage by Huber's loss: the plain fit of ``plain``, then ``huber_passes`` passes, each solving
    ``reweigh(weighting)`` (the same windows' statistics weighted around the previous pass). The
    thresholds are ``huber_delta`` x the plain fit's residual RMS per joint; the returned figures are
    plain (``rms_before``, ``residual_scale`` on ``plain``); ``ridge`` and ``cv_rms`` the last pass's."""
    if isinstance(huber_passes, bool) or int(huber_passes) != huber_passes or huber_passes < 0:
        raise ConfigError(f"model.stage-huber-passes must be an integer >= 0, got {huber_passes!r}")
    fit = solve_stage(plain, ridge_grid)
    if not huber_passes:
        return fit
    if not huber_delta > 0:
        raise ConfigError(f"model.stage-huber-delta must be > 0, got {huber_delta!r}")
    delta = float(huber_delta) * fit.residual_scale
    first = fit
    for _ in range(int(huber_passes)):
        fit = solve_stage(reweigh(StageWeighting(fit.coef, delta)), ridge_grid)
    return replace(fit, rms_before=first.rms_before, residual_scale=np.maximum(plain_rms(plain, fit.coef), 1e-6),
                   huber_passes=int(huber_passes), huber_delta=delta)
