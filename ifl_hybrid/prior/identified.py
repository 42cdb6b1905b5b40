"""The identified prior: the nominal rigid-body model plus a friction and spring fit.

The classical identification an engineer runs first. The rigid-body part
(RNEA on the nominal URDF) is kept fixed; per joint j a viscous coefficient
``fv_j`` (N m s/rad), a Coulomb level ``fc_j`` (N m) and a constant torque bias
``b_j`` (N m, sensor offset) are fitted, and for Baxter's s1 the gravity spring's
stiffness ``k`` (N/mm) and angle offset ``delta`` (rad):

    tau_j = rnea_j + fv_j dq_j + fc_j tanh(dq_j / v_c) + b_j          (joints but s1)
    tau_s1 = rnea_s1 + fv dq_s1 + fc tanh(dq_s1 / v_c) - tau_spring(q_s1; k, delta)

On s1 the spring's angle offset takes the place of the bias (the two are nearly
collinear). The spring torque is linear in ``k``; its offset enters linearised,
``tau_spring(q; k, delta + d) ~ k u(q; delta) + k d u'(q; delta)`` with ``u`` the
torque per unit stiffness, so each step is one linear least-squares problem
(parameters ``k`` and ``k d``), repeated about the updated offset (Gauss-Newton).
The other joints are one linear least-squares problem each. ``v_c`` = 0.02 rad/s
smooths the Coulomb sign around zero velocity.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import DataFormatError
from ifl_hybrid.prior.rnea import RigidBodyPrior, trajectory_columns
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm

COULOMB_SMOOTHING = 0.02
"""v_c in rad/s: tanh(dq / v_c) stands for sign(dq)."""
SPRING_FIT_ITERATIONS = 30
"""Gauss-Newton steps of the s1 spring offset (each limited to 0.1 rad)."""


@dataclass
class IdentifiedPrior:
    """Rigid-body RNEA plus fitted friction, bias and (Baxter) s1 spring.

    Attributes:
        arm: the arm (nominal URDF).
        viscous, coulomb, bias: per-joint parameters, shape (n,).
        spring: the fitted s1 spring (None for arms without one).
    """

    arm: Arm
    viscous: np.ndarray
    coulomb: np.ndarray
    bias: np.ndarray
    spring: S1Spring | None = None
    name: str = "identified"
    fit_info: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._rigid = RigidBodyPrior(self.arm, self.spring, self.name)

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Identified torque, shape (T, n), N m."""
        tau = self._rigid.torque(q, dq, ddq)
        dq = np.asarray(dq, dtype=float)
        return tau + self.viscous * dq + self.coulomb * np.tanh(dq / COULOMB_SMOOTHING) + self.bias

    def torque_trajectory(self, traj: Trajectory) -> np.ndarray:
        cols = trajectory_columns(self.arm, traj)
        t = traj.with_accelerations()
        assert t.ddq is not None
        return self.torque(t.q[:, cols], t.dq[:, cols], t.ddq[:, cols])

    def parameters(self) -> dict[str, object]:
        """The fitted values, per joint name, for reports."""
        names = self.arm.short_joint_names
        out: dict[str, object] = {
            "viscous_Nms_per_rad": dict(zip(names, self.viscous.tolist(), strict=True)),
            "coulomb_Nm": dict(zip(names, self.coulomb.tolist(), strict=True)),
            "bias_Nm": dict(zip(names, self.bias.tolist(), strict=True)),
        }
        if self.spring is not None:
            out["s1_spring"] = {"k_N_per_mm": self.spring.k, "offset_rad": self.spring.offset}
        out.update(self.fit_info)
        return out


def fit_identified_prior(arm: Arm, trajectories: Sequence[Trajectory], spring: bool | None = None) -> IdentifiedPrior:
    """Fit friction, bias and (for Baxter) the s1 spring by linear least squares.

    Args:
        arm: the arm with its nominal URDF.
        trajectories: training trajectories (their ddq is derived from dq when absent).
        spring: fit the s1 spring term (default: for a registry Baxter arm).
    """
    if not trajectories:
        raise DataFormatError("identification needs at least one training trajectory (--fit-on)")
    use_spring = arm.has_s1_spring if spring is None else spring
    rigid = RigidBodyPrior(arm, None)
    q_all, dq_all, res_all = [], [], []
    for traj in trajectories:
        cols = trajectory_columns(arm, traj)
        t = traj.with_accelerations()
        assert t.ddq is not None
        q, dq, ddq = t.q[:, cols], t.dq[:, cols], t.ddq[:, cols]
        q_all.append(q)
        dq_all.append(dq)
        res_all.append(t.tau[:, cols] - rigid.torque(q, dq, ddq))
    q, dq, res = np.concatenate(q_all), np.concatenate(dq_all), np.concatenate(res_all)
    n = arm.n
    viscous, coulomb, bias = np.zeros(n), np.zeros(n), np.zeros(n)
    s1 = arm.short_joint_names.index("s1") if use_spring else -1
    base = S1Spring()
    fitted_spring: S1Spring | None = None
    for j in range(n):
        friction = [dq[:, j], np.tanh(dq[:, j] / COULOMB_SMOOTHING)]
        if j != s1:
            A = np.stack(friction + [np.ones(len(dq))], axis=1)
            theta, *_ = np.linalg.lstsq(A, res[:, j], rcond=None)
            viscous[j], coulomb[j], bias[j] = theta
            continue
        # s1: residual = -tau_spring(q; k, delta) + friction. The spring offset stands for
        # the constant term (no separate bias). Gauss-Newton on delta: each step is a linear
        # least-squares problem in (k, k * d_delta), re-linearised about the current delta.
        delta = 0.0
        for _ in range(SPRING_FIT_ITERATIONS):
            unit = S1Spring(1.0, base.l0, base.lever, base.anchor_z, base.anchor_x, delta)
            A = np.stack(friction + [-unit.torque(q[:, j]), -unit.torque_offset_derivative(q[:, j])], axis=1)
            theta, *_ = np.linalg.lstsq(A, res[:, j], rcond=None)
            k = float(theta[2])
            step = float(np.clip(theta[3] / k, -0.1, 0.1)) if k != 0 else 0.0
            delta += step
            if abs(step) < 1e-6:
                break
        viscous[j], coulomb[j] = theta[:2]
        fitted_spring = S1Spring(k, base.l0, base.lever, base.anchor_z, base.anchor_x, delta)
    info = {"fit_samples": int(len(q)), "fit_files": [t.source for t in trajectories]}
    return IdentifiedPrior(arm, viscous, coulomb, bias, fitted_spring, fit_info=info)
