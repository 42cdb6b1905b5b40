"""The hybrid's linear residual stage: its ridge from statistics against a direct solve, its
cross-validation against a brute-force one, federated (one group per client) equal to centralised,
and a hybrid that starts exactly at prior + stage, in torch and in CasADi."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ifl_hybrid.data.windows import PreparedTrajectory, WindowSet, make_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import HybridModel, ModelConfig, build_model, paper_scaling
from ifl_hybrid.models.linear_stage import (
    RIDGE_GRID,
    StageStatistics,
    n_stage_features,
    solve_stage,
    stage_features,
    stage_statistics,
)
from ifl_hybrid.training import TrainConfig, train_local


def _prior(ws: WindowSet) -> np.ndarray:
    assert ws.prior is not None
    return ws.prior


def _hybrid(*args, **kwargs) -> HybridModel:
    model = build_model(*args, **kwargs)
    assert isinstance(model, HybridModel)
    return model


def _trajectories(count: int = 3, T: int = 160, seed: int = 0) -> list[PreparedTrajectory]:
    """Smooth motions whose torque is the prior plus a residual linear in the stage's features plus noise."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        t = np.arange(T) / 100.0
        phase = rng.uniform(0, 2 * np.pi, 7)
        q = 0.5 * np.sin(1.1 * t[:, None] + phase)
        dq = 0.55 * np.cos(1.1 * t[:, None] + phase)
        prior = 6 * np.sin(q)
        tau = prior + 0.8 * dq + 0.3 * np.tanh(dq / 0.02) + 0.2 + rng.normal(0, 0.05, q.shape)
        out.append(PreparedTrajectory(f"f{i}", q, dq, tau, 100.0, prior))
    return out


def test_features_by_hand() -> None:
    ws = make_windows(_trajectories(1, 40), 5)
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres[:2], 5)
    assert phi.shape == (2, n_stage_features(7, 5)) == (2, 7 * (3 + 2 + 4) + 1)
    c = ws.centres[1]
    row = phi[1]
    np.testing.assert_array_equal(row[:7], _prior(ws)[c])
    np.testing.assert_array_equal(row[14:21], ws.dq[c])
    np.testing.assert_allclose(row[21:28], np.tanh(ws.dq[c] / 0.02))
    np.testing.assert_allclose(row[35:42], ws.dq[c - 2] - ws.dq[c])          # k = -2, the first history block
    np.testing.assert_allclose(row[-8:-1], ws.dq[c + 2] - ws.dq[c])          # k = +2, the last
    assert row[-1] == 1.0


def test_ridge_from_statistics_equals_a_direct_solve() -> None:
    ws = make_windows(_trajectories(), 25)
    groups = np.zeros(len(ws), np.int64)
    stats = stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25)
    lam = 1e-3
    fit = solve_stage(stats, ridge_grid=(lam,))          # one group: DEFAULT_RIDGE, so give the grid's only value
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres, 25)
    r = ws.tau[ws.centres] - _prior(ws)[ws.centres]
    sd = phi.std(0)
    sd[-1] = 0.0
    N = phi.shape[0]
    # the same problem as stacked rows: [phi; sqrt(lam N) diag(sd)] w = [r; 0]
    from ifl_hybrid.models.linear_stage import DEFAULT_RIDGE

    aug = np.vstack([phi, np.sqrt(DEFAULT_RIDGE * N) * np.diag(np.where(sd > 0, sd, 0.0))])
    direct = np.linalg.lstsq(aug, np.vstack([r, np.zeros((phi.shape[1], 7))]), rcond=None)[0]
    # near-collinear history columns leave the coefficients ill-conditioned (normal equations vs QR differ
    # by ~2e-7 in them); the fitted torques are what is determined
    fitted, want = phi @ fit.coef, phi @ direct
    print("stage fit vs direct: max", np.abs(fitted - want).max(), "N m")
    np.testing.assert_allclose(fitted, want, atol=1e-7)
    assert np.allclose(fit.residual_scale, np.sqrt(((r - phi @ fit.coef) ** 2).mean(0)), rtol=1e-8)
    assert np.all(fit.residual_scale < 0.3 * fit.rms_before)                # the stage learns the linear part
    assert np.isnan(fit.cv_rms).all()


def test_cross_validation_equals_brute_force_and_federated_equals_centralised() -> None:
    trajs = _trajectories(4, 140, seed=3)
    ws = make_windows(trajs, 25)
    starts = np.asarray([s[1] for s in ws.segments])
    groups = np.searchsorted(starts, ws.centres, side="right") - 1
    central = stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25)
    assert central.groups == 4
    grid = RIDGE_GRID[::4]
    fit = solve_stage(central, ridge_grid=grid)
    # brute force: per held-out file, the ridge fit on the other rows, scored on the file
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres, 25)
    r = ws.tau[ws.centres] - _prior(ws)[ws.centres]
    sd = np.sqrt(np.maximum((phi**2).mean(0) - phi.mean(0) ** 2, 0))
    sd[-1] = 0.0
    sse = np.zeros((len(grid), 7))
    for i, lam in enumerate(grid):
        for g in range(4):
            tr, te = groups != g, groups == g
            a = phi[tr].T @ phi[tr] + lam * tr.sum() * np.diag(np.where(sd > 0, sd, 1.0) ** 2 * (sd > 0))
            w = np.linalg.solve(a, phi[tr].T @ r[tr])
            sse[i] += ((r[te] - phi[te] @ w) ** 2).sum(0)
    want = [grid[j] for j in np.argmin(sse, 0)]
    assert fit.ridge.tolist() == want
    np.testing.assert_allclose(fit.cv_rms, np.sqrt(sse.min(0) / len(ws)), rtol=1e-6)
    # federated: each client's statistics one group, concatenated by the server, equal the central groups
    clients = [make_windows([t], 25) for t in trajs]
    parts = [stage_statistics(c.q, c.dq, c.tau, _prior(c), c.centres, np.zeros(len(c), np.int64), 25) for c in clients]
    fed = StageStatistics.concat(parts)
    again = StageStatistics.from_arrays(fed.to_arrays())
    fed_fit = solve_stage(again, ridge_grid=grid)
    assert fed_fit.ridge.tolist() == fit.ridge.tolist()
    np.testing.assert_allclose(fed_fit.coef, fit.coef, rtol=1e-9, atol=1e-12)


def test_hybrid_starts_at_prior_plus_stage_and_refuses_an_unfitted_stage(left_arm) -> None:
    s = paper_scaling(left_arm)
    trajs = _trajectories()
    ws = make_windows(trajs, 25)
    model = _hybrid(ModelConfig("hybrid", linear_stage=True), s, seed=1)
    with pytest.raises(ConfigError, match="not fitted"):
        model.encode(ws)
    fit = model.fit_stage(ws)
    assert fit.ridge.shape == (7,) and np.all(np.isfinite(fit.cv_rms))     # three files: CV chose the ridge
    pred = model.predict(ws)
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres, 25)
    np.testing.assert_allclose(pred.torque, _prior(ws)[ws.centres] + phi @ fit.coef, atol=1e-4)  # float32 base
    np.testing.assert_allclose(pred.prior, _prior(ws)[ws.centres], atol=1e-5)
    # the stage is a buffer: it is in the state dict (checkpoints, federated weights) and training leaves it
    assert {"stage_coef", "stage_scale"} <= set(model.state_dict())
    before = model.stage_coef.clone()
    train_local(model, ws, TrainConfig(epochs=1, batch_size=64, device="cpu"))
    assert torch.equal(model.stage_coef, before)
    plain = _hybrid(ModelConfig("hybrid"), s, seed=1)
    with pytest.raises(ConfigError, match="no linear stage"):
        plain.set_stage(fit)
