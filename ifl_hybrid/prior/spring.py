"""Baxter's s1 gravity-assist spring.

Each Baxter shoulder carries a passive extension spring between the upper
shoulder and a 30 mm lever on the s1 joint; it holds part of the arm's weight,
and the measured or commanded s1 effort leaves its torque out. The model is
the one Rethink Robotics' simulation used and that the paper's published code
repeats: a linear spring of stiffness ``k`` (N/mm) and free length ``l0`` (mm),
anchored at ``(anchor_z, anchor_x)`` (mm) from the s1 axis, attached at radius
``lever`` (mm) on the joint. For joint angle q (rad):

    a(q) = anchor_z - lever sin q,   b(q) = anchor_x + lever cos q
    L(q) = sqrt(a^2 + b^2)           spring length, mm
    F(q) = k (L - l0)                spring force, N
    tau_spring(q) = -lever * F * sin(atan(a / b) + q) / 1000     N m

``tau_spring`` is the torque the spring applies to the s1 joint, in the joint's
sign convention. With the default parameters it is about -33 N m at q = 0, the
same sign as the gravity torque there (about -56 N m on the nominal URDF), so
the spring carries more than half of the outstretched arm. The motor (the
recorded effort) supplies the rest: ``tau_cmd = rnea - tau_spring``.

Parameters (``k = 9.6 N/mm``, ``l0 = 165 mm``, ``lever = 30 mm``,
``anchor_z = 270 mm``, ``anchor_x = 69 mm``) are the Rethink model's, as listed
in the paper's reference implementation (see docs/prior.md). The identified
prior refits stiffness and an angle offset on data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class S1Spring:
    """The s1 gravity spring; lengths in mm, stiffness in N/mm, offset in rad."""

    k: float = 9.6
    l0: float = 165.0
    lever: float = 30.0
    anchor_z: float = 270.0
    anchor_x: float = 69.0
    offset: float = 0.0

    def torque(self, q_s1: np.ndarray) -> np.ndarray:
        """Spring torque on s1, same shape as ``q_s1`` (rad), N m."""
        q = np.asarray(q_s1, dtype=float) + self.offset
        a = self.anchor_z - self.lever * np.sin(q)
        b = self.anchor_x + self.lever * np.cos(q)
        force = self.k * (np.hypot(a, b) - self.l0)
        return -self.lever * force * np.sin(np.arctan(a / b) + q) / 1000.0

    def torque_per_stiffness(self, q_s1: np.ndarray) -> np.ndarray:
        """The derivative d tau / d k: the spring torque is linear in k (used by the identification)."""
        unit = S1Spring(1.0, self.l0, self.lever, self.anchor_z, self.anchor_x, self.offset)
        return unit.torque(q_s1)

    def torque_offset_derivative(self, q_s1: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """The derivative d tau / d offset, by central differences (rad^-1 N m)."""
        plus = S1Spring(self.k, self.l0, self.lever, self.anchor_z, self.anchor_x, self.offset + eps)
        minus = S1Spring(self.k, self.l0, self.lever, self.anchor_z, self.anchor_x, self.offset - eps)
        return (plus.torque(q_s1) - minus.torque(q_s1)) / (2 * eps)
