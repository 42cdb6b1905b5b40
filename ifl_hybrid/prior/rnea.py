"""The rigid-body prior: RNEA on the nominal URDF, optionally with Baxter's s1 spring.

``tau_prior(q, dq, ddq) = RNEA(q, dq, ddq) - tau_spring(q_s1)`` (the spring term
only for Baxter, when enabled): the torque the motors must supply according to
the nominal rigid-body model. Shapes (T, n), N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import UnknownJointError
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm


@dataclass
class RigidBodyPrior:
    """RNEA on a URDF, plus the s1 gravity spring when ``spring`` is given (Baxter)."""

    arm: Arm
    spring: S1Spring | None = None
    name: str = "prior"

    def __post_init__(self) -> None:
        self.s1_index: int | None = None
        if self.spring is not None:
            if "s1" not in self.arm.short_joint_names:
                raise UnknownJointError(f"arm {self.arm.name} has no s1 joint for the gravity spring")
            self.s1_index = self.arm.short_joint_names.index("s1")

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Prior torque, shape (T, n), N m, for q, dq, ddq of shape (T, n)."""
        tau = self.arm.rnea(q, dq, ddq)
        if self.spring is not None and self.s1_index is not None:
            tau[:, self.s1_index] -= self.spring.torque(np.asarray(q)[:, self.s1_index])
        return tau

    def torque_trajectory(self, traj: Trajectory) -> np.ndarray:
        """Prior torque along a trajectory in the arm's joint order, shape (T, n), N m."""
        cols = trajectory_columns(self.arm, traj)
        t = traj.with_accelerations()
        assert t.ddq is not None
        return self.torque(t.q[:, cols], t.dq[:, cols], t.ddq[:, cols])


def baxter_priors(arm: Arm) -> list[RigidBodyPrior]:
    """The two analytic priors of a Baxter arm: without and with the s1 spring."""
    return [RigidBodyPrior(arm, None, "prior"), RigidBodyPrior(arm, S1Spring(), "prior+spring")]
