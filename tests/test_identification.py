"""Identification with the full rigid-body regressor, and its federated statistics."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.prior import (
    IdentificationStatistics,
    IdentifiedPrior,
    RigidBodyPrior,
    S1Spring,
    base_parameters,
    fit_identified_prior,
    identification_statistics,
    solve_identification,
    standard_parameters,
)
from ifl_hybrid.prior.design import COULOMB_SMOOTHING

FV = np.array([0.5, 0.8, 0.3, 0.4, 0.1, 0.1, 0.05])
FC = np.array([0.6, 1.0, 0.4, 0.5, 0.15, 0.1, 0.08])
BIAS = np.array([0.2, 0.0, -0.3, 0.1, 0.05, -0.02, 0.01])
TRUE_SPRING = S1Spring(k=8.5, offset=0.1)


def sines(arm, T, seed, rate=100.0):
    """Sums of three sines per joint inside the joint limits: q, dq, ddq (T, n), exact derivatives."""
    rng = np.random.default_rng(seed)
    t = (np.arange(T) / rate)[:, None, None]
    freq = rng.uniform(0.1, 0.6, size=(1, arm.n, 3))
    phase = rng.uniform(0, 2 * np.pi, size=(1, arm.n, 3))
    mid, half = (arm.q_lower + arm.q_upper) / 2, (arm.q_upper - arm.q_lower) / 2
    amp = 0.8 * half[None, :, None] / 3 * rng.uniform(0.5, 1.0, size=(1, arm.n, 3))
    w = 2 * np.pi * freq
    q = mid + np.sum(amp * np.sin(w * t + phase), axis=2)
    dq = np.sum(amp * w * np.cos(w * t + phase), axis=2)
    ddq = -np.sum(amp * w**2 * np.sin(w * t + phase), axis=2)
    return q, dq, ddq


def plant_torque(plant, q, dq, ddq):
    """The 'measured' torque: the plant's RNEA, the s1 spring, friction and bias, (T, n) N m."""
    tau = RigidBodyPrior(plant, TRUE_SPRING).torque(q, dq, ddq)
    return tau + FV * dq + FC * np.tanh(dq / COULOMB_SMOOTHING) + BIAS * (np.arange(7) != 1)


def traj_of(arm, q, dq, ddq, tau, source="synthetic"):
    return Trajectory(q, dq, tau, 100.0, arm.short_joint_names, ddq=ddq, source=source)


def test_rbd_recovers_a_perturbed_plant_exactly(left_arm, plant):
    # Noise-free torques of the as-built arm (masses, centres of mass and inertias perturbed);
    # the identification only knows the nominal URDF.
    q, dq, ddq = sines(left_arm, 3000, seed=1)
    fit = fit_identified_prior(left_arm, [traj_of(left_arm, q, dq, ddq, plant_torque(plant, q, dq, ddq))],
                               kind="identified-rbd", ridge=0.0)
    qh, dqh, ddqh = sines(left_arm, 1000, seed=2)  # held-out states
    err = np.abs(fit.torque(qh, dqh, ddqh) - plant_torque(plant, qh, dqh, ddqh)).max()
    assert err < 1e-6, err
    nominal_err = np.abs(RigidBodyPrior(left_arm, TRUE_SPRING).torque(qh, dqh, ddqh)
                         - RigidBodyPrior(plant, TRUE_SPRING).torque(qh, dqh, ddqh)).max()
    assert nominal_err > 0.5  # the as-built arm is really different
    base = base_parameters(left_arm)
    true_beta = base.project(standard_parameters(plant.model))
    assert fit.base is not None
    np.testing.assert_allclose(list(fit.base.values()), true_beta, rtol=1e-5, atol=1e-7)
    assert fit.spring is not None and fit.spring.k == pytest.approx(8.5, rel=1e-7)
    assert fit.spring.offset == pytest.approx(0.1, abs=1e-8)
    np.testing.assert_allclose(fit.viscous, FV, atol=1e-7)
    assert fit.fit_info["unexcited_parameters"] == []


def test_noisy_error_falls_with_more_data(left_arm, plant):
    rng = np.random.default_rng(3)
    qh, dqh, ddqh = sines(left_arm, 1000, seed=4)
    truth = plant_torque(plant, qh, dqh, ddqh)
    errors = []
    for T in (300, 1200, 4800):
        q, dq, ddq = sines(left_arm, T, seed=5)
        tau = plant_torque(plant, q, dq, ddq) + rng.normal(scale=0.5, size=q.shape)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = fit_identified_prior(left_arm, [traj_of(left_arm, q, dq, ddq, tau)], kind="identified-rbd")
        errors.append(float(np.sqrt(np.mean((fit.torque(qh, dqh, ddqh) - truth) ** 2))))
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 0.1, errors


def _vector(p: IdentifiedPrior) -> list[np.ndarray]:
    assert p.spring is not None
    groups = [np.concatenate([p.viscous, p.coulomb, p.bias]), np.array([p.spring.k, p.spring.offset])]
    return groups + ([np.array(list(p.base.values()))] if p.base is not None else [])


@pytest.mark.parametrize("kind", ["identified", "identified-rbd"])
def test_federated_equals_centralised(left_arm, valencia_training, kind):
    groups = [valencia_training[0:2], valencia_training[2:4], valencia_training[4:6]]
    stats = [identification_statistics(left_arm, g, kind) for g in groups]
    federated = solve_identification(stats, left_arm, kind)
    central = fit_identified_prior(left_arm, valencia_training, kind=kind)
    assert sum(stats).samples == central.fit_info["fit_samples"]  # type: ignore[union-attr]
    for fed, cen in zip(_vector(federated), _vector(central), strict=True):
        np.testing.assert_allclose(fed, cen, rtol=1e-9, atol=1e-9 * np.abs(cen).max())
    traj = valencia_training[0]
    tau = central.torque_trajectory(traj)
    np.testing.assert_allclose(federated.torque_trajectory(traj), tau, rtol=0, atol=1e-9 * np.abs(tau).max())
    # over the network: plain arrays plus JSON, and back
    wire = [IdentificationStatistics.from_arrays(s.to_arrays(), json.loads(json.dumps(s.to_meta()))) for s in stats]
    again = solve_identification(wire, left_arm, kind)
    for a, b in zip(_vector(again), _vector(federated), strict=True):
        np.testing.assert_array_equal(a, b)


def test_to_dict_round_trip_and_other_arm_refused(left_arm, right_arm, plant):
    q, dq, ddq = sines(left_arm, 1500, seed=6)
    traj = traj_of(left_arm, q, dq, ddq, plant_torque(plant, q, dq, ddq))
    qh, dqh, ddqh = sines(left_arm, 300, seed=7)
    for kind in ("identified", "identified-rbd"):
        fit = fit_identified_prior(left_arm, [traj], kind=kind)
        back = IdentifiedPrior.from_dict(left_arm, json.loads(json.dumps(fit.to_dict())))
        assert back.name == kind and back.fit_info == fit.fit_info
        np.testing.assert_allclose(back.torque(qh, dqh, ddqh), fit.torque(qh, dqh, ddqh), rtol=0, atol=1e-12)
        with pytest.raises(ConfigError, match=r"baxter-left.*baxter-right"):
            IdentifiedPrior.from_dict(right_arm, fit.to_dict())
        with pytest.raises(ConfigError, match="dynamics"):  # same name, other URDF
            IdentifiedPrior.from_dict(plant, fit.to_dict())
    report = fit.parameters()
    assert report["kind"] == "identified-rbd" and len(report["base_parameters"]) == 43  # type: ignore[arg-type]
    assert set(report["rms_residual_Nm"]) == set(left_arm.short_joint_names)  # type: ignore[call-overload]
    assert report["condition_number"] > 1 and report["fit_samples"] == 1500  # type: ignore[operator]


def test_unexcited_joint_warns_and_keeps_nominal(left_arm, plant):
    q, dq, ddq = sines(left_arm, 1500, seed=8)
    e1 = left_arm.short_joint_names.index("e1")
    q[:, e1], dq[:, e1], ddq[:, e1] = 0.8, 0.0, 0.0  # e1 never moves
    traj = traj_of(left_arm, q, dq, ddq, plant_torque(plant, q, dq, ddq))
    for kind in ("identified", "identified-rbd"):
        with pytest.warns(UserWarning, match=r"joint e1 \(viscous, coulomb\)"):
            fit = fit_identified_prior(left_arm, [traj], kind=kind)
        assert fit.viscous[e1] == 0.0 and fit.coulomb[e1] == 0.0  # nominal: no friction
        assert "e1" in fit.fit_info["unexcited_joints"]
        with pytest.raises(ConfigError, match=r"singular with ridge 0.*e1\.(viscous|coulomb)"):
            fit_identified_prior(left_arm, [traj], kind=kind, ridge=0.0)
    with pytest.warns(UserWarning, match="only 20 samples for 65 parameters"):
        fit_identified_prior(left_arm, [traj.slice(0, 20)], kind="identified-rbd")


def test_bad_input_is_named(left_arm, right_arm):
    q, dq, ddq = sines(left_arm, 200, seed=9)
    good = traj_of(left_arm, q, dq, ddq, left_arm.rnea(q, dq, ddq), source="robot7.csv")
    traj = traj_of(left_arm, q, dq, ddq, left_arm.rnea(q, dq, ddq), source="robot7.csv")
    traj.tau[17, 3] = np.nan  # arrays stay writable after the trajectory's own checks
    with pytest.raises(DataFormatError, match=r"robot7\.csv.*tau_e1 at row 17"):
        identification_statistics(left_arm, [traj], "identified")
    with pytest.raises(DataFormatError, match="at least one"):
        fit_identified_prior(left_arm, [])
    with pytest.raises(ConfigError, match="unknown identification kind 'rbd'"):
        identification_statistics(left_arm, [good], "rbd")
    with pytest.raises(ConfigError, match="ridge"):
        solve_identification([identification_statistics(left_arm, [good], "identified")],
                             left_arm, ridge=-1.0)


def test_statistics_of_different_kinds_or_arms_refuse_to_add(left_arm, right_arm):
    q, dq, ddq = sines(left_arm, 100, seed=10)
    left = traj_of(left_arm, q, dq, ddq, left_arm.rnea(q, dq, ddq))
    a = identification_statistics(left_arm, [left], "identified")
    b = identification_statistics(left_arm, [left], "identified-rbd")
    c = identification_statistics(right_arm, [traj_of(right_arm, q, dq, ddq, left.tau)], "identified")
    with pytest.raises(ConfigError, match="kinds 'identified' and 'identified-rbd'"):
        a + b
    with pytest.raises(ConfigError, match=r"arm baxter-left.*arm baxter-right"):
        sum([a, c])
    with pytest.raises(ConfigError, match="from identified statistics"):
        solve_identification([a], left_arm, "identified-rbd")
    with pytest.raises(ConfigError, match="cannot be solved on arm baxter-right"):
        solve_identification([a], right_arm)
    assert (a + a).samples == 200 and np.allclose((a + a).gram, 2 * a.gram)
