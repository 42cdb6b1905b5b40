"""Physically consistent identification: pseudo-inertias, the log-det divergence, the convex fit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_identification import plant_torque, sines, traj_of

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior import fit_identified_prior, identification_statistics, solve_identification, standard_parameters
from ifl_hybrid.prior.choice import PriorConfig
from ifl_hybrid.prior.physical import _divergence, is_physical, physical_fit, pseudo_inertias
from ifl_hybrid.prior.regressor import base_parameters


def _by_hand(p: np.ndarray) -> np.ndarray:
    """The pseudo-inertia from its definition: Sigma = tr(I)/2 1 - I, h = m c (Wensing et al. 2017)."""
    m, h = p[0], p[1:4]
    inertia = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    J = np.zeros((4, 4))
    J[:3, :3] = np.trace(inertia) / 2 * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def test_pseudo_inertia_by_hand_and_what_is_physical(left_arm):
    pi = standard_parameters(left_arm.model)
    J = pseudo_inertias(pi)
    for b in range(left_arm.n):
        np.testing.assert_allclose(J[b], _by_hand(pi[10 * b:10 * b + 10]), rtol=0, atol=1e-15)
    assert is_physical(pi).all()  # the URDF's bodies
    bad = pi.copy()
    bad[10 * 2] = -0.5  # negative mass
    bad[10 * 4 + 4] = bad[10 * 4 + 6] + bad[10 * 4 + 9] + 0.1  # w0: Ixx > Iyy + Izz, a triangle inequality broken
    assert is_physical(bad).tolist() == [True, True, False, True, False, True, True]


def test_divergence_gradient_and_hessian_by_finite_differences(left_arm):
    pi0 = standard_parameters(left_arm.model)
    J0_inv = np.linalg.inv(pseudo_inertias(pi0))
    rng = np.random.default_rng(5)
    v = rng.normal(size=pi0.shape) * np.maximum(np.abs(pi0), 1e-3)
    t = 0.1
    while not is_physical(pi0 + t * v).all():  # a point inside, away from the URDF
        t /= 2
    pi = pi0 + t * v
    at = _divergence(pseudo_inertias(pi), J0_inv)
    assert at is not None
    value, grad, hess = at
    zero = _divergence(pseudo_inertias(pi0), J0_inv)
    assert zero is not None and abs(zero[0]) < 1e-12 and np.abs(zero[1]).max() < 1e-9  # zero, and flat, at the URDF
    assert value > 0
    for k in rng.choice(len(pi), 12, replace=False):
        e = np.zeros_like(pi)
        e[k] = 1e-6 * max(abs(pi[k]), 1e-3)
        up, down = _divergence(pseudo_inertias(pi + e), J0_inv), _divergence(pseudo_inertias(pi - e), J0_inv)
        assert up is not None and down is not None
        fd = (up[0] - down[0]) / (2 * e[k])
        assert fd == pytest.approx(grad[k], rel=1e-5, abs=1e-6)
        np.testing.assert_allclose((up[1] - down[1]) / (2 * e[k]), hess[:, k], rtol=1e-4,
                                   atol=1e-4 * np.abs(hess).max())
    assert _divergence(pseudo_inertias(-pi0), J0_inv) is None  # outside: no value


def test_physical_fit_is_physical_and_optimal_among_physical_bodies(left_arm, plant):
    # Torques of an impossible arm (e0's inertia breaks a triangle inequality): the least-squares fit
    # copies it, the physical fit cannot; it must be physical, beat the URDF's bodies (the start) and be
    # a minimum: no nearby physical point does better (the problem is convex, so it is the minimum).
    from ifl_hybrid.prior.design import identification_design
    from ifl_hybrid.prior.regressor import arm_with_parameters
    from ifl_hybrid.prior.solve import _Problem

    pi_true = standard_parameters(plant.model).copy()
    b = 10 * 2
    pi_true[b + 4] = pi_true[b + 6] + pi_true[b + 9] + 0.05  # Ixx > Iyy + Izz
    assert not is_physical(pi_true)[2]
    impossible = arm_with_parameters(left_arm, pi_true)
    q, dq, ddq = sines(left_arm, 1500, seed=21)
    traj = traj_of(left_arm, q, dq, ddq, plant_torque(impossible, q, dq, ddq))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = fit_identified_prior(left_arm, [traj], kind="identified-rbd", ridge=0.1)
        phys = fit_identified_prior(left_arm, [traj], kind="identified-rbd", ridge=0.1, physical=True)
    assert phys.inertial is not None and is_physical(phys.inertial).all()
    assert phys.fit_info["physical"] is True and "physical" not in plain.fit_info
    err_plain = np.sqrt(np.mean((plain.torque(q, dq, ddq) - traj.tau) ** 2))
    err_phys = np.sqrt(np.mean((phys.torque(q, dq, ddq) - traj.tau) ** 2))
    assert err_plain < 0.01 < err_phys  # only the plain fit copies the impossible arm (measured 0.0036, 0.043 N m)

    # optimality: the objective at the fit against random physical points around it
    design = identification_design(left_arm, "identified-rbd")
    stats = identification_statistics(left_arm, [traj], "identified-rbd")
    problem = _Problem(design, stats.gram.sum(0), stats.moment.sum(0), float(stats.energy.sum()), 0.1)
    assert phys.spring is not None and design.base is not None
    delta = phys.spring.offset
    base = design.base
    s = problem.scale
    nb = len(base.names)
    S, g, _ = problem.reduced_base(delta)
    pi0 = standard_parameters(left_arm.model)
    J0_inv = np.linalg.inv(pseudo_inertias(pi0))
    P = base.projection

    def F(pi):
        d = _divergence(pseudo_inertias(pi), J0_inv)
        xb = (P @ pi - base.nominal) * s[:nb]
        return np.inf if d is None else float(xb @ S @ xb - 2 * g @ xb) + 0.1 * d[0]

    best = physical_fit(S, g, P, base.nominal, s[:nb], pi0, 0.1)
    np.testing.assert_allclose(best, phys.inertial, rtol=1e-9, atol=1e-12)
    f = F(best)
    assert f < F(pi0)
    rng = np.random.default_rng(3)
    for scale in (1e-6, 1e-4, 1e-2):
        for _ in range(20):
            assert F(best + scale * rng.normal(size=best.shape) * np.maximum(np.abs(best), 1e-3)) >= f - 1e-9 * abs(f)


def test_physical_fit_keeps_a_physical_truth(left_arm, plant):
    # The as-built arm is physical: with noise-free data the constraint does not bind and the physical
    # fit reproduces its torques as the plain one does.
    q, dq, ddq = sines(left_arm, 2000, seed=22)
    traj = traj_of(left_arm, q, dq, ddq, plant_torque(plant, q, dq, ddq))
    phys = fit_identified_prior(left_arm, [traj], kind="identified-rbd", ridge=1e-4, physical=True)
    qh, dqh, ddqh = sines(left_arm, 500, seed=23)
    err = np.abs(phys.torque(qh, dqh, ddqh) - plant_torque(plant, qh, dqh, ddqh)).max()
    assert err < 1e-3, err
    assert phys.inertial is not None and phys.base is not None and is_physical(phys.inertial).all()
    np.testing.assert_allclose(base_parameters(left_arm).project(phys.inertial), np.array(list(phys.base.values())),
                               rtol=1e-9, atol=1e-12)  # the reported base parameters are the bodies'


def test_physical_federated_equals_centralised_and_bad_input(left_arm, valencia_training):
    groups = [valencia_training[0:2], valencia_training[2:4], valencia_training[4:6]]
    stats = [identification_statistics(left_arm, g, "identified-rbd") for g in groups]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        federated = solve_identification(stats, left_arm, "identified-rbd", physical=True)
        central = fit_identified_prior(left_arm, valencia_training, kind="identified-rbd", physical=True)
    assert central.inertial is not None and is_physical(central.inertial).all()
    traj = valencia_training[0]
    tau = central.torque_trajectory(traj)
    np.testing.assert_allclose(federated.torque_trajectory(traj), tau, rtol=0, atol=1e-9 * np.abs(tau).max())
    with pytest.raises(ConfigError, match="needs a ridge > 0"):
        fit_identified_prior(left_arm, valencia_training[:2], kind="identified-rbd", ridge=0.0, physical=True)
    with pytest.raises(ConfigError, match=r"prior\.physical must be true or false"):
        PriorConfig(physical="yes")  # type: ignore[arg-type]
    # the friction-only kind has no bodies to constrain: the same fit
    a = fit_identified_prior(left_arm, valencia_training[:2], kind="identified", physical=True)
    b = fit_identified_prior(left_arm, valencia_training[:2], kind="identified")
    np.testing.assert_array_equal(a.viscous, b.viscous)


def test_a_urdf_body_that_is_not_physical_is_named(left_arm):
    pi0 = standard_parameters(left_arm.model).copy()
    pi0[10 * 5] = -1.0
    nb = len(base_parameters(left_arm).names)
    with pytest.raises(ConfigError, match="body of joint w1 is not physical"):
        physical_fit(np.eye(nb), np.zeros(nb), base_parameters(left_arm).projection, np.zeros(nb), np.ones(nb), pi0,
                     0.1, left_arm.short_joint_names)
