"""The analytic priors on the real Baxter URDF and the real recordings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ifl_hybrid.baseline_report import run_baseline
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.prior import RigidBodyPrior, S1Spring, fit_identified_prior
from ifl_hybrid.prior.identified import COULOMB_SMOOTHING
from ifl_hybrid.robot import RobotSpec


def test_spring_torque_worked_by_hand():
    # q = 0: a = 270 mm, b = 69 + 30 = 99 mm, L = sqrt(270^2 + 99^2), F = 9.6 (L - 165) N,
    # tau = -30 F sin(atan(270 / 99)) / 1000 N m
    L = math.hypot(270.0, 99.0)
    expected0 = -30.0 * 9.6 * (L - 165.0) * math.sin(math.atan(270.0 / 99.0)) / 1000.0
    assert S1Spring().torque(np.array(0.0)) == pytest.approx(expected0, rel=1e-12)
    assert expected0 == pytest.approx(-33.14, abs=0.01)
    q = -0.7
    a, b = 270 - 30 * math.sin(q), 69 + 30 * math.cos(q)
    tau = -30 * 9.6 * (math.hypot(a, b) - 165) * math.sin(math.atan(a / b) + q) / 1000
    assert S1Spring().torque(np.array(q)) == pytest.approx(tau, rel=1e-12)
    # linear in stiffness; offset derivative matches a finite difference
    np.testing.assert_allclose(S1Spring(k=4.8).torque(np.array([q])), 0.5 * S1Spring().torque(np.array([q])))
    d = S1Spring().torque_offset_derivative(np.array([q]))
    fd = (S1Spring(offset=1e-4).torque(np.array([q])) - S1Spring(offset=-1e-4).torque(np.array([q]))) / 2e-4
    np.testing.assert_allclose(d, fd, rtol=1e-6)


def test_prior_spring_subtracts_from_s1_only(left_arm):
    rng = np.random.default_rng(0)
    q = rng.uniform(left_arm.q_lower, left_arm.q_upper, size=(50, 7))
    dq, ddq = rng.normal(size=(50, 7)), rng.normal(size=(50, 7))
    plain = RigidBodyPrior(left_arm).torque(q, dq, ddq)
    spring = RigidBodyPrior(left_arm, S1Spring()).torque(q, dq, ddq)
    diff = plain - spring
    np.testing.assert_allclose(np.delete(diff, 1, axis=1), 0, atol=1e-12)
    np.testing.assert_allclose(diff[:, 1], S1Spring().torque(q[:, 1]), atol=1e-12)


def test_identification_recovers_known_friction_and_spring(left_arm):
    # Synthetic "measurements" made from the nominal model with known friction, bias and spring.
    rng = np.random.default_rng(5)
    T = 4000
    t = np.arange(T) / 100.0
    freqs = rng.uniform(0.1, 0.4, size=7)
    mid, amp = (left_arm.q_lower + left_arm.q_upper) / 2, 0.3 * (left_arm.q_upper - left_arm.q_lower) / 2
    q = mid + amp * np.sin(2 * np.pi * freqs * t[:, None])
    dq = amp * 2 * np.pi * freqs * np.cos(2 * np.pi * freqs * t[:, None])
    ddq = -amp * (2 * np.pi * freqs) ** 2 * np.sin(2 * np.pi * freqs * t[:, None])
    fv = np.array([0.5, 0.8, 0.3, 0.4, 0.1, 0.1, 0.05])
    fc = np.array([0.6, 1.0, 0.4, 0.5, 0.15, 0.1, 0.08])
    bias = np.array([0.2, 0.0, -0.3, 0.1, 0.05, -0.02, 0.01])
    true_spring = S1Spring(k=8.5, offset=0.05)
    tau = (RigidBodyPrior(left_arm, true_spring).torque(q, dq, ddq) + fv * dq + fc * np.tanh(dq / COULOMB_SMOOTHING)
           + bias)
    traj = Trajectory(q, dq, tau, 100.0, left_arm.short_joint_names, ddq=ddq, source="synthetic")
    ident = fit_identified_prior(left_arm, [traj], ridge=0.0)  # no pull toward the nominal values
    np.testing.assert_allclose(ident.viscous, fv, atol=1e-6)
    np.testing.assert_allclose(ident.coulomb, fc, atol=1e-6)
    np.testing.assert_allclose(np.delete(ident.bias, 1), np.delete(bias, 1), atol=1e-6)
    assert ident.spring is not None
    assert ident.spring.k == pytest.approx(8.5, rel=1e-5)
    assert ident.spring.offset == pytest.approx(0.05, abs=1e-6)
    np.testing.assert_allclose(ident.torque_trajectory(traj), tau, atol=1e-6)


def test_real_baseline_shows_what_a_rigid_body_prior_should(valencia_full, polydoros_full):
    for folder in (valencia_full, polydoros_full):
        res = run_baseline(RobotSpec("baxter", "left"), [folder], fit_on=[folder])
        m = res["models"]
        # s1 is offset by tens of N m without the spring model; the spring removes most of it
        assert m["prior"]["mae"]["s1"] > 15.0
        assert m["prior+spring"]["mae"]["s1"] < 0.4 * m["prior"]["mae"]["s1"]
        # the elbow joints follow the rigid-body prior closely
        assert m["prior+spring"]["r2"]["e1"] > 0.8
        assert m["prior"]["corr"]["e0"] > 0.85 and m["prior"]["corr"]["e1"] > 0.95
        # identification only improves on the nominal prior, everywhere
        assert m["identified"]["mean_mae"] < m["prior+spring"]["mean_mae"] < m["prior"]["mean_mae"]
        assert m["identified"]["r2_pooled"] > 0.85
        assert m["identified-rbd"]["mean_mae"] < m["identified"]["mean_mae"]  # in-sample, more parameters
        spring = res["identified_parameters"]["s1_spring"]
        assert 5.0 < spring["k_N_per_mm"] < 15.0  # the Rethink value is 9.6 N/mm
