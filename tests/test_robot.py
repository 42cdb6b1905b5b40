"""The arm model: FK against yourdfpy, batched dynamics against per-sample Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from ifl_hybrid.errors import MissingDependencyError, UnknownJointError, UnknownRobotError
from ifl_hybrid.robot import ArmDescription, describe_robot, load_arm


@pytest.mark.parametrize("side", ["left", "right"])
def test_fk_matches_yourdfpy(side, left_arm, right_arm):
    arm = left_arm if side == "left" else right_arm
    urdf = yourdfpy.URDF.load(str(arm.urdf_path), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)
    rng = np.random.default_rng(1)
    q = rng.uniform(arm.q_lower, arm.q_upper, size=(120, arm.n))
    p = arm.fk(q)
    assert p.shape == (120, 3)
    for qi, pi in zip(q, p, strict=True):
        urdf.update_cfg(dict(zip(arm.joint_names, qi, strict=True)))
        T = urdf.get_transform(frame_to=arm.tip_frame, frame_from=arm.base_frame)
        np.testing.assert_allclose(pi, T[:3, 3], atol=1e-9, rtol=0)


def test_arm_chain_and_limits(left_arm, right_arm):
    assert left_arm.joint_names == tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    assert right_arm.short_joint_names == ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
    assert left_arm.base_frame == "left_arm_mount" and left_arm.tip_frame == "left_gripper"
    np.testing.assert_allclose(left_arm.effort_max, [50, 50, 50, 50, 15, 15, 15])
    np.testing.assert_allclose(left_arm.v_max, [1.5, 1.5, 1.5, 1.5, 4, 4, 4])
    assert left_arm.q_lower[1] == pytest.approx(-2.147) and left_arm.q_upper[3] == pytest.approx(2.618)
    # At q = 0 the arm is stretched out along the mount's x axis (about 1.25 m of reach).
    p0 = left_arm.fk(np.zeros((1, 7)))[0]
    assert 1.1 < p0[0] < 1.4 and abs(p0[1]) < 1e-9


def test_batched_rnea_matches_per_sample_and_mass_matrix(left_arm):
    arm = left_arm
    rng = np.random.default_rng(2)
    T = 150
    q = rng.uniform(arm.q_lower, arm.q_upper, size=(T, 7))
    dq = rng.normal(scale=1.0, size=(T, 7))
    ddq = rng.normal(scale=3.0, size=(T, 7))
    tau = arm.rnea(q, dq, ddq)
    M = arm.mass_matrix(q)
    h = arm.nonlinear_effects(q, dq)
    g = arm.gravity(q)
    data = arm.model.createData()
    for i in range(T):
        ref = pin.rnea(arm.model, data, q[i], dq[i], ddq[i])
        np.testing.assert_allclose(tau[i], ref, atol=1e-9, rtol=0)
        np.testing.assert_allclose(M[i] @ ddq[i] + h[i], tau[i], atol=1e-9, rtol=0)
        np.testing.assert_allclose(g[i], pin.computeGeneralizedGravity(arm.model, data, q[i]), atol=1e-9)
    np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_aba_inverts_rnea(left_arm):
    rng = np.random.default_rng(3)
    q = rng.uniform(left_arm.q_lower, left_arm.q_upper, size=(40, 7))
    dq = rng.normal(size=(40, 7))
    ddq = rng.normal(size=(40, 7))
    tau = left_arm.rnea(q, dq, ddq)
    np.testing.assert_allclose(left_arm.aba(q, dq, tau), ddq, atol=1e-8)


def test_position_jacobian_matches_finite_difference(left_arm):
    rng = np.random.default_rng(4)
    q = rng.uniform(left_arm.q_lower, left_arm.q_upper, size=7) * 0.8
    J = left_arm.position_jacobian(q)
    eps = 1e-6
    fd = np.stack([(left_arm.fk(q + eps * e)[0] - left_arm.fk(q - eps * e)[0]) / (2 * eps) for e in np.eye(7)], axis=1)
    np.testing.assert_allclose(J, fd, atol=1e-7)


def test_load_any_arm_by_path(left_arm):
    # The same URDF loaded as "any arm": a path, a chain and a tip frame.
    arm = load_arm(left_arm.urdf_path, joints=list(left_arm.joint_names[:4]), tip_frame="left_lower_elbow")
    assert arm.n == 4 and arm.base_frame == "left_arm_mount"
    q = np.array([[0.1, -0.3, 0.2, 0.5]])
    full = np.concatenate([q, np.zeros((1, 3))], axis=1)
    # the lower-elbow frame does not move with the wrist joints: its position matches the 7-joint arm's
    import pinocchio as pin2

    d = left_arm.model.createData()
    pin2.framesForwardKinematics(left_arm.model, d, full[0])
    world = d.oMf[left_arm.model.getFrameId("left_lower_elbow")].translation
    base = d.oMf[left_arm.base_id]
    np.testing.assert_allclose(arm.fk(q)[0], base.rotation.T @ (world - base.translation), atol=1e-12)


def test_bad_robot_inputs(left_arm, tmp_path):
    with pytest.raises(UnknownRobotError, match="unknown robot 'ur5'"):
        load_arm("ur5")
    with pytest.raises(UnknownRobotError, match="no side 'middle'"):
        describe_robot("baxter", "middle")
    with pytest.raises(UnknownJointError, match="left_s9"):
        load_arm(left_arm.urdf_path, joints=["left_s0", "left_s9"], tip_frame="left_gripper")
    with pytest.raises(UnknownJointError, match="tip frame 'nowhere'"):
        load_arm(left_arm.urdf_path, joints=["left_s0"], tip_frame="nowhere")
    with pytest.raises(UnknownJointError, match=r"joints=\[\.\.\.\]"):
        load_arm(left_arm.urdf_path)


def test_missing_example_robot_data_is_a_clear_error():
    desc = ArmDescription("baxter-left", "example-robot-data-not-installed", "baxter.urdf",
                          ("left_s0",), "left_gripper", "left_arm_mount")
    with pytest.raises(MissingDependencyError, match=r"example-robot-data-not-installed.*not installed"):
        desc.urdf_path()
