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
    StageWeighting,
    n_stage_features,
    plain_rms,
    robust_stage,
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


def _sinusoid(rng: np.random.Generator, T: int, amp: float, freq: float) -> tuple[np.ndarray, ...]:
    """q, dq (T, 7) of a sinusoid of ``amp`` rad at ``freq`` rad/s with random phases (100 Hz), and a
    prior torque 6 sin q."""
    t = np.arange(T) / 100.0
    phase = rng.uniform(0, 2 * np.pi, 7)
    q = amp * np.sin(freq * t[:, None] + phase)
    return q, amp * freq * np.cos(freq * t[:, None] + phase), 6 * np.sin(q)


def _trajectories(count: int = 3, T: int = 160, seed: int = 0) -> list[PreparedTrajectory]:
    """Smooth motions whose torque is the prior plus a residual linear in the stage's features plus noise."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        q, dq, prior = _sinusoid(rng, T, 0.5, 1.1)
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


def test_sincos_angles_by_hand() -> None:
    ws = make_windows(_trajectories(1, 40), 5)
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres[:2], 5, "sincos")
    assert phi.shape == (2, n_stage_features(7, 5, "sincos")) == (2, 7 * (4 + 2 + 4) + 1)
    c, row = ws.centres[1], phi[1]
    np.testing.assert_array_equal(row[:7], _prior(ws)[c])
    np.testing.assert_array_equal(row[7:14], np.sin(np.asarray(ws.q[c], np.float64)))
    np.testing.assert_array_equal(row[14:21], np.cos(np.asarray(ws.q[c], np.float64)))
    np.testing.assert_array_equal(row[21:28], ws.dq[c])
    np.testing.assert_allclose(row[-8:-1], ws.dq[c + 2] - ws.dq[c])
    with pytest.raises(ConfigError, match="stage-angles"):
        stage_features(ws.q, ws.dq, _prior(ws), ws.centres[:2], 5, "polar")


def test_angle_free_stage_by_hand() -> None:
    """``none``: the linear form without its q columns, every other column in the same order."""
    ws = make_windows(_trajectories(1, 40), 5)
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres[:2], 5, "none")
    assert phi.shape == (2, n_stage_features(7, 5, "none")) == (2, 7 * (2 + 2 + 4) + 1)
    linear = stage_features(ws.q, ws.dq, _prior(ws), ws.centres[:2], 5, "linear")
    np.testing.assert_array_equal(phi, np.delete(linear, np.s_[7:14], axis=1))


def _spiky(count: int = 4, T: int = 500, seed: int = 7) -> tuple[list[PreparedTrajectory], np.ndarray]:
    """Trajectories whose residual is linear in the sincos stage's features (the coefficients returned,
    (p, 7)) plus small noise, and large spikes on 3 % of the samples (contacts)."""
    rng = np.random.default_rng(seed)
    p = n_stage_features(7, 25, "sincos")
    truth = np.zeros((p, 7))
    truth[7:14] = 0.4 * np.eye(7)      # sin q
    truth[21:28] = 0.8 * np.eye(7)     # dq
    truth[-1] = 0.1
    out = []
    for i in range(count):
        q, dq, prior = _sinusoid(rng, T, 0.8, 1.3)
        tau = prior + 0.4 * np.sin(q) + 0.8 * dq + 0.1 + rng.normal(0, 0.02, q.shape)
        spikes = rng.random(q.shape) < 0.03
        tau = tau + spikes * rng.choice([-1.0, 1.0], q.shape) * rng.uniform(3, 6, q.shape)
        out.append(PreparedTrajectory(f"f{i}", q, dq, tau, 100.0, prior))
    return out, truth


def test_weighted_statistics_equal_hand_stacked_weighted_normal_equations() -> None:
    trajs, _ = _spiky(2, 120)
    ws = make_windows(trajs, 25)
    groups = ws.segment_groups()
    plain = stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25, "sincos")
    fit = solve_stage(plain)
    around = StageWeighting(fit.coef, 0.5 * fit.residual_scale)
    stats = stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25, "sincos", around)
    assert stats.weighted and stats.gram.shape == (2, 7, plain.gram.shape[1], plain.gram.shape[1])
    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres, 25, "sincos")
    r = np.asarray(ws.tau[ws.centres], np.float64) - np.asarray(_prior(ws)[ws.centres], np.float64)
    w = np.minimum(1.0, around.delta / np.abs(r - phi @ fit.coef))
    assert 0.01 < (w < 1).mean() < 0.9                                      # some windows are down-weighted
    for g in range(2):
        m = groups == g
        for j in (0, 6):
            np.testing.assert_allclose(stats.gram[g, j], (phi[m] * w[m, j:j + 1]).T @ phi[m], rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(stats.moment[g, :, j], phi[m].T @ (w[m, j] * r[m, j]), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(stats.count[g], w[m].sum(0), rtol=1e-12)
        np.testing.assert_allclose(stats.energy[g], (w[m] * r[m] ** 2).sum(0), rtol=1e-12)
    # thresholds so large that every weight is 1: the weighted statistics are the plain ones
    ones = stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25, "sincos",
                            StageWeighting(fit.coef, np.full(7, 1e9)))
    for j in range(7):
        np.testing.assert_allclose(ones.gram[:, j], plain.gram, rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(ones.count[:, j], plain.count)
    again = StageStatistics.from_arrays(stats.to_arrays())                  # the federated message's round trip
    assert again.weighted and np.array_equal(again.gram, stats.gram)
    with pytest.raises(ConfigError, match="shape"):
        stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres, groups, 25, "linear", around)


def test_robust_stage_resists_spikes_and_federated_equals_centralised() -> None:
    trajs, truth = _spiky()
    ws = make_windows(trajs, 25)
    groups = ws.segment_groups()

    def stats(around=None, sel=None):
        m = np.ones(len(ws), bool) if sel is None else groups == sel
        g = groups[m] if sel is None else np.zeros(m.sum(), np.int64)
        return stage_statistics(ws.q, ws.dq, ws.tau, _prior(ws), ws.centres[m], g, 25, "sincos", around)

    phi = stage_features(ws.q, ws.dq, _prior(ws), ws.centres, 25, "sincos")
    clean = phi @ truth
    fixed = (1e-4,)  # one ridge: the spikes' effect alone (cross-validated on spiky folds, the ridge shrinks both)
    err_plain = np.abs(phi @ solve_stage(stats(), fixed).coef - clean).mean()
    err_robust = np.abs(phi @ robust_stage(stats(), stats, huber_passes=3, ridge_grid=fixed).coef - clean).mean()
    print(f"stage vs the truth under spikes: least squares {err_plain:.4f}, Huber {err_robust:.4f} N m")
    assert err_robust < 0.2 * err_plain                                     # measured 0.078 -> 0.007
    plain = solve_stage(stats())
    robust = robust_stage(stats(), stats, huber_passes=3, huber_delta=0.5)
    assert robust.huber_passes == 3 and robust.huber_delta is not None
    np.testing.assert_allclose(robust.huber_delta, 0.5 * plain.residual_scale, rtol=1e-12)
    # the figures are plain: the final coefficients' unweighted RMS on the training windows, by hand
    r = ws.tau[ws.centres] - _prior(ws)[ws.centres]
    np.testing.assert_allclose(robust.residual_scale, np.sqrt(((r - phi @ robust.coef) ** 2).mean(0)), rtol=1e-7)
    np.testing.assert_allclose(robust.rms_before, plain.rms_before, rtol=1e-12)
    np.testing.assert_allclose(plain_rms(stats(), plain.coef), plain.residual_scale, rtol=1e-9)
    # federated: each client one group, every pass's statistics concatenated by the server
    def fed(around=None):
        return StageStatistics.concat([StageStatistics.from_arrays(stats(around, k).to_arrays()) for k in range(4)])

    fed_fit = robust_stage(fed(), fed, huber_passes=3, huber_delta=0.5)
    assert fed_fit.ridge.tolist() == robust.ridge.tolist()
    np.testing.assert_allclose(phi @ fed_fit.coef, phi @ robust.coef, rtol=0, atol=1e-9)
    with pytest.raises(ConfigError, match="stage-huber-passes"):
        robust_stage(stats(), stats, huber_passes=-1)
    with pytest.raises(ConfigError, match="malformed"):
        StageWeighting.from_dict({"coef": [[1.0]]})
    rt = StageWeighting.from_dict(json_round_trip(robust_stage(stats(), stats, huber_passes=1)))
    assert rt.coef.shape == robust.coef.shape


def json_round_trip(fit) -> dict:
    """A robust pass's weighting as the federated task carries it (JSON), back to a dict."""
    import json

    return json.loads(json.dumps(StageWeighting(fit.coef, fit.huber_delta).to_dict()))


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
    groups = ws.segment_groups()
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
