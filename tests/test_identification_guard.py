"""Identification never worse than its start: per-joint weighting, ridge by CV, the per-joint guard."""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np
import pytest
from test_identification import FC, FV, _vector, sines, traj_of

from ifl_hybrid.control.casadi_model import prior_function
from ifl_hybrid.control.pinocchio_callbacks import RneaCallback
from ifl_hybrid.control.symbolic_rnea import rnea_function
from ifl_hybrid.errors import ConfigError, UnknownJointError
from ifl_hybrid.prior import (
    IdentificationStatistics,
    IdentifiedPrior,
    RigidBodyPrior,
    S1Spring,
    fit_identified_prior,
    identification_statistics,
    solve_identification,
)
from ifl_hybrid.prior.design import COULOMB_SMOOTHING, identification_design
from ifl_hybrid.prior.solve import solve_weighted
from ifl_hybrid.prior.statistics import friction_statistics

NOISE = np.array([1.0, 2.0, 0.5, 0.5, 0.05, 0.05, 0.02])
"""Per-joint noise (N m), as unequal as the real arm's residuals (s1 large, wrists small)."""


def nominal_torque(arm, q, dq, ddq):
    """The nominal prior (URDF RNEA, Rethink spring) plus known friction, (T, n) N m."""
    return RigidBodyPrior(arm, S1Spring()).torque(q, dq, ddq) + FV * dq + FC * np.tanh(dq / COULOMB_SMOOTHING)


def test_weighted_solve_equals_lstsq_on_weighted_rows(left_arm, plant):
    # No spring: the problem is linear, so numpy's lstsq on the stacked, weighted rows (and the ridge's
    # rows) is an independent computation of each pass.
    rng = np.random.default_rng(11)
    q, dq, ddq = sines(left_arm, 800, seed=12)
    tau = RigidBodyPrior(plant).torque(q, dq, ddq) + FV * dq + rng.normal(size=q.shape) * NOISE
    traj = traj_of(left_arm, q, dq, ddq, tau)
    design = identification_design(left_arm, "identified-rbd", spring=False)
    stats = identification_statistics(left_arm, [traj], "identified-rbd", spring=False)
    A, b = design.design_matrix(q, dq, ddq), design.target(q, dq, ddq, tau)  # (T, n, p), (T, n)
    ridge = 0.1
    prior_rows = np.sqrt(ridge) * np.diag(design.scales)
    w = np.ones(left_arm.n)
    for passes in range(3):
        rows = np.concatenate([np.sqrt(w[j]) * A[:, j] for j in range(left_arm.n)] + [prior_rows])
        rhs = np.concatenate([np.sqrt(w[j]) * b[:, j] for j in range(left_arm.n)] + [prior_rows @ design.nominal])
        c = np.linalg.lstsq(rows, rhs, rcond=None)[0]
        sol, weights = solve_weighted(design, stats, ridge, passes)
        np.testing.assert_allclose(weights, w, rtol=1e-9)
        # measured: 2e-10 of the largest coefficient (normal equations against QR, condition ~1e5)
        np.testing.assert_allclose(sol.coefficients, c, rtol=0, atol=1e-7 * np.abs(c).max())
        r = np.sum((np.einsum("tjp,p->tj", A, c) - b) ** 2, axis=0)
        w = r.mean() / r
    assert weights.max() / weights.min() > 100  # the noise's spread, so the test weighs something


def test_weighting_helps_the_small_joints(left_arm, plant):
    # Unweighted, s1's large noise sets the shared base parameters; weighted, the wrists' rows count.
    rng = np.random.default_rng(13)
    q, dq, ddq = sines(left_arm, 1500, seed=14)
    truth = RigidBodyPrior(plant, S1Spring()).torque(q, dq, ddq) + FV * dq + FC * np.tanh(dq / COULOMB_SMOOTHING)
    traj = traj_of(left_arm, q, dq, ddq, truth + rng.normal(size=q.shape) * NOISE * 4)
    qh, dqh, ddqh = sines(left_arm, 1000, seed=15)
    held = RigidBodyPrior(plant, S1Spring()).torque(qh, dqh, ddqh) + FV * dqh + FC * np.tanh(dqh / COULOMB_SMOOTHING)
    err = {}
    for passes in (0, 2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = fit_identified_prior(left_arm, [traj], "identified-rbd", weighting=passes)
        err[passes] = np.sqrt(np.mean((fit.torque(qh, dqh, ddqh) - held) ** 2, axis=0))
        assert (fit.fit_info.get("weighting_passes", 0)) == passes
    wrists = slice(4, 7)
    assert err[2][wrists].mean() < 0.8 * err[0][wrists].mean(), err


def test_friction_statistics_equal_the_friction_kinds(left_arm, valencia_training):
    rbd = identification_statistics(left_arm, valencia_training[:2], "identified-rbd")
    direct = identification_statistics(left_arm, valencia_training[:2], "identified")
    design = identification_design(left_arm, "identified-rbd")
    derived = friction_statistics(rbd, design.nominal[: len(design.base.names)])  # type: ignore[union-attr]
    assert derived.columns == direct.columns and derived.kind == "identified"
    # the same columns summed in other blocks: measured 1.8e-13 relative (AVX-512)
    np.testing.assert_allclose(derived.gram, direct.gram, rtol=1e-11, atol=0)
    # Y_b beta_nominal against Pinocchio's RNEA, and e - 2 beta h + beta G beta against e: measured below
    diff_h = np.abs(derived.moment - direct.moment).max() / np.abs(direct.moment).max()
    diff_e = np.abs(derived.energy / direct.energy - 1).max()
    assert diff_h < 1e-9 and diff_e < 1e-9, (diff_h, diff_e)


def file_bias_data(arm, w2_bias, seed):
    """Files whose torque is the nominal prior plus friction and, at w2, a bias that differs per file
    (mean 0): a bias fitted on the other files is worse on the held-out one than none."""
    rng = np.random.default_rng(seed)
    trajs = []
    for i, bias in enumerate(w2_bias):
        q, dq, ddq = sines(arm, 600, seed=seed + i)
        tau = nominal_torque(arm, q, dq, ddq) + rng.normal(size=q.shape) * NOISE * 0.1
        tau[:, 6] += bias
        trajs.append(traj_of(arm, q, dq, ddq, tau, source=f"file{i}.csv"))
    return trajs


@pytest.mark.parametrize("kind", ["identified", "identified-rbd"])
def test_guard_keeps_nominal_where_the_fit_is_worse(left_arm, kind):
    trajs = file_bias_data(left_arm, [1.0, 1.0, -2.0], seed=20)
    with pytest.warns(UserWarning, match=r"joint w2 keeps the nominal model") as caught:
        guarded = fit_identified_prior(left_arm, trajs, kind, guard=True)
    assert not any("joint s0 keeps the nominal" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = fit_identified_prior(left_arm, trajs, kind)
    g = guarded.fit_info["guard"]
    assert g["choice"]["w2"] == "nominal" and g["choice"]["s0"] != "nominal" and g["folds"] == 3
    said = " ".join(str(w.message) for w in caught)  # each kept joint named with the model it keeps
    for j, c in g["choice"].items():
        if c != kind:
            label = "friction-only (prior kind identified)" if c == "identified" else c
            assert f"joint {j} keeps the {label} model" in said, (j, c, said)
    # independent of the statistics: leave-one-file-out by refitting on the files themselves
    held = {"fit": 0.0, "nominal": 0.0}
    for k, t in enumerate(trajs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = fit_identified_prior(left_arm, [x for i, x in enumerate(trajs) if i != k], kind)
        nominal = RigidBodyPrior(left_arm, S1Spring()).torque(t.q, t.dq, t.ddq)
        held["fit"] += float(np.sum((fit.torque(t.q, t.dq, t.ddq)[:, 6] - t.tau[:, 6]) ** 2))
        held["nominal"] += float(np.sum((nominal[:, 6] - t.tau[:, 6]) ** 2))
    samples = sum(len(t.q) for t in trajs)
    for name, key in (("fit", kind), ("nominal", "nominal")):
        np.testing.assert_allclose(g["held_out_rms_Nm"][key]["w2"], np.sqrt(held[name] / samples), rtol=1e-6)
    q, dq, ddq = sines(left_arm, 200, seed=30)
    tau_g, tau_p = guarded.torque(q, dq, ddq), plain.torque(q, dq, ddq)
    nominal = RigidBodyPrior(left_arm, S1Spring()).torque(q, dq, ddq)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        friction = fit_identified_prior(left_arm, trajs, "identified").torque(q, dq, ddq)
    chosen = {"nominal": nominal, "identified": friction, kind: tau_p}
    for j, name in enumerate(left_arm.short_joint_names):  # each joint: its chosen model's torque
        # measured: friction-only from the rbd statistics against the identified kind's own, 8e-12 N m
        np.testing.assert_allclose(tau_g[:, j], chosen[g["choice"][name]][:, j], rtol=0, atol=1e-8, err_msg=name)
    again = IdentifiedPrior.from_dict(left_arm, json.loads(json.dumps(guarded.to_dict())))
    np.testing.assert_array_equal(again.torque(q, dq, ddq), tau_g)
    kept = tuple(j for j, c in g["choice"].items() if c != kind)
    assert again.nominal_rigid == (kept if kind == "identified-rbd" else ())
    # the CasADi form (symbolic RNEA, and Pinocchio's as a callback) is the same guarded prior
    qw, dqw, ddqw = (np.repeat(x[:8, None, :], 25, axis=1) for x in (q, dq, ddq))  # (8, 25, n) windows
    for rnea in (rnea_function, RneaCallback):
        out = prior_function(guarded, rnea=rnea).evaluate(qw, dqw, ddqw)
        np.testing.assert_allclose(out["tau"], tau_g[:8], rtol=0, atol=1e-9)


def test_federated_equals_centralised_with_every_option(left_arm, valencia_training):
    # Each file is a fold centrally; federated, each client sends one set of statistics per file.
    kind = "identified-rbd"
    opts: dict[str, Any] = {"weighting": 2, "ridge_cv": True, "guard": True}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        central = fit_identified_prior(left_arm, valencia_training, kind, **opts)
        wire = [IdentificationStatistics.from_arrays(s.to_arrays(), json.loads(json.dumps(s.to_meta())))
                for s in (identification_statistics(left_arm, [t], kind) for t in valencia_training)]
        federated = solve_identification(wire, left_arm, kind, **opts)
    assert federated.fit_info["guard"]["choice"] == central.fit_info["guard"]["choice"]
    assert federated.fit_info["ridge"] == central.fit_info["ridge"]
    assert federated.nominal_rigid == central.nominal_rigid
    for fed, cen in zip(_vector(federated), _vector(central), strict=True):
        np.testing.assert_allclose(fed, cen, rtol=1e-9, atol=1e-9 * np.abs(cen).max())
    tau = central.torque_trajectory(valencia_training[0])
    np.testing.assert_allclose(federated.torque_trajectory(valencia_training[0]), tau, rtol=0,
                               atol=1e-9 * np.abs(tau).max())


def test_bad_options_are_named(left_arm, valencia_training):
    stats = identification_statistics(left_arm, valencia_training[:1], "identified")
    plain = solve_identification([stats], left_arm)
    # one file: nothing to cross-validate on; the full fit is kept, and a warning says so
    with pytest.warns(UserWarning, match="need at least 2 files"):
        one = solve_identification([stats], left_arm, guard=True)
    np.testing.assert_array_equal(one.viscous, plain.viscous)
    with pytest.warns(UserWarning, match="need at least 2 files"):
        one = solve_identification([stats], left_arm, ridge_cv=True)
    np.testing.assert_array_equal(one.viscous, plain.viscous)
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="weighting"):
            solve_identification([stats], left_arm, weighting=bad)  # type: ignore[arg-type]
    p = solve_identification([stats], left_arm)
    with pytest.raises(UnknownJointError, match="nominal_rigid names joint 'x9'"):
        IdentifiedPrior(left_arm, p.viscous, p.coulomb, p.bias, p.spring, nominal_rigid=("x9",))


# ----------------------------------------------------------------------------- the robust fit (Huber by IRLS)


def test_weighted_statistics_equal_the_weighted_rows(left_arm, plant):
    # An independent computation: the weighted normal equations stacked by hand from the design rows;
    # and weights of one give the unweighted statistics exactly (the same products).
    rng = np.random.default_rng(21)
    q, dq, ddq = sines(left_arm, 300, seed=22)
    tau = RigidBodyPrior(plant).torque(q, dq, ddq) + rng.normal(size=q.shape) * NOISE
    traj = traj_of(left_arm, q, dq, ddq, tau)
    design = identification_design(left_arm, "identified-rbd", spring=True)
    A, b = design.design_matrix(q, dq, ddq), design.target(q, dq, ddq, tau)
    W = rng.uniform(0, 1, size=b.shape)
    stats = identification_statistics(left_arm, [traj], "identified-rbd", weights=lambda q, dq, ddq, tau: W)
    np.testing.assert_allclose(stats.gram, np.einsum("tjp,tj,tjq->jpq", A, W, A), rtol=1e-12,
                               atol=1e-12 * np.abs(stats.gram).max())
    np.testing.assert_allclose(stats.moment, np.einsum("tjp,tj,tj->jp", A, W, b), rtol=1e-12,
                               atol=1e-12 * np.abs(stats.moment).max())
    np.testing.assert_allclose(stats.energy, np.einsum("tj,tj,tj->j", b, W, b), rtol=1e-12)
    plain = identification_statistics(left_arm, [traj], "identified-rbd")
    ones = identification_statistics(left_arm, [traj], "identified-rbd", weights=lambda q, dq, ddq, tau: 1 + 0 * tau)
    for a, c in zip(plain.to_arrays().values(), ones.to_arrays().values(), strict=True):
        np.testing.assert_array_equal(a, c)
    with pytest.raises(ConfigError, match="row weights"):
        identification_statistics(left_arm, [traj], "identified-rbd", weights=lambda q, dq, ddq, tau: -W)


def test_huber_passes_resist_torque_spikes(left_arm, plant):
    # 3 % of the samples carry a contact-like spike (8-20 N m on s0, e0, e1); the least-squares fit is
    # pulled towards them, Huber's loss much less: scored against the spike-free truth on other states.
    rng = np.random.default_rng(31)
    q, dq, ddq = sines(left_arm, 2000, seed=32)
    truth = nominal_torque(plant, q, dq, ddq)
    tau = truth + rng.normal(size=q.shape) * NOISE * 0.1
    spikes = rng.choice(len(q), size=60, replace=False)
    for j in (0, 2, 3):
        tau[spikes, j] += rng.choice([-1, 1], size=60) * rng.uniform(8, 20, size=60)
    traj = traj_of(left_arm, q, dq, ddq, tau)
    qt, dqt, ddqt = sines(left_arm, 500, seed=33)
    clean = nominal_torque(plant, qt, dqt, ddqt)
    errors = {}
    for passes in (0, 3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = fit_identified_prior(left_arm, [traj], "identified-rbd", huber_passes=passes)
        errors[passes] = float(np.mean(np.abs(fit.torque(qt, dqt, ddqt) - clean)))
        assert fit.fit_info.get("huber_passes", 0) == passes
    assert set(fit.fit_info["huber_delta_Nm"]) == set(left_arm.short_joint_names)
    # measured: 0.092 -> 0.011 N m (8x)
    assert errors[3] < 0.4 * errors[0], errors
    rebuilt = IdentifiedPrior.from_dict(left_arm, json.loads(json.dumps(fit.to_dict())))
    np.testing.assert_array_equal(rebuilt.torque(qt, dqt, ddqt), fit.torque(qt, dqt, ddqt))


def test_huber_passes_are_checked(left_arm):
    from ifl_hybrid.prior.choice import PriorConfig

    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match=r"prior\.huber-passes"):
            PriorConfig("identified-rbd", huber_passes=bad)  # type: ignore[arg-type]
    assert PriorConfig("identified-rbd", huber_passes=3).fit_options["huber_passes"] == 3
    assert "huber_passes" not in PriorConfig("identified-rbd", huber_passes=3).solve_options


def test_huber_delta_scales_the_thresholds(left_arm, plant):
    rng = np.random.default_rng(41)
    q, dq, ddq = sines(left_arm, 600, seed=42)
    tau = nominal_torque(plant, q, dq, ddq) + rng.normal(size=q.shape) * NOISE * 0.1
    traj = traj_of(left_arm, q, dq, ddq, tau)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = fit_identified_prior(left_arm, [traj], "identified-rbd")
        a, b = (fit_identified_prior(left_arm, [traj], "identified-rbd", huber_passes=1, huber_delta=d)
                for d in (0.5, 2.0))
    for j in left_arm.short_joint_names:  # the thresholds: delta x the plain fit's residual RMS, exactly
        assert a.fit_info["huber_delta_Nm"][j] == 0.5 * plain.fit_info["rms_residual_Nm"][j]
        assert b.fit_info["huber_delta_Nm"][j] == 2.0 * plain.fit_info["rms_residual_Nm"][j]
    assert not np.array_equal(a.torque(q, dq, ddq), b.torque(q, dq, ddq))
    from ifl_hybrid.prior.choice import PriorConfig

    with pytest.raises(ConfigError, match=r"prior\.huber-delta must be a number > 0"):
        PriorConfig("identified-rbd", huber_delta=0.0)
