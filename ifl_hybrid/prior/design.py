"""The identification's least-squares design: its columns, target, nominal values and scales.

Both identification kinds model the torque of joint j at sample t as

    tau_j = rigid_j(q, dq, ddq) + fv_j dq_j + fc_j tanh(dq_j / v_c) + b_j
            - [j = s1] tau_spring(q_s1; k, delta)                         (N m)

- ``identified``: ``rigid`` is RNEA on the nominal URDF, kept fixed; the target is
  ``tau - RNEA``. Parameters: viscous ``fv_j`` (N m s/rad), Coulomb ``fc_j`` (N m),
  bias ``b_j`` (N m), and for Baxter's s1 the spring's stiffness k (N/mm) and angle
  offset delta (rad), which takes the place of s1's bias (the two are nearly collinear).
- ``identified-rbd``: ``rigid = Y_b(q, dq, ddq) beta`` with the base inertial parameters
  ``beta`` fitted as well (see regressor.py); the target is ``tau``.

The spring torque ``k u(q_s1 + delta)`` (``u``: torque per unit stiffness) is linear in k
but not in delta. So that the data enter as the statistics of one *linear* least-squares
problem, the spring's columns are ``-u(q_s1; delta_m)`` at ``SPRING_NODES`` Chebyshev
nodes delta_m spanning +-``SPRING_OFFSET_RANGE``: for any offset in that range
``u(q; delta) = sum_m L_m(delta) u(q; delta_m)`` (Lagrange interpolation in delta, within
3e-11 N m per N/mm on Baxter's s1 range), so the solver evaluates the problem at any
offset from the same A^T A, exactly (ifl_hybrid/prior/identified.py).

``v_c`` = 0.02 rad/s smooths the Coulomb sign around zero velocity.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev

from ifl_hybrid.errors import ConfigError, UnknownJointError
from ifl_hybrid.prior.regressor import BaseParameters, base_parameters, reference_states
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm

KINDS = ("identified", "identified-rbd")
"""The identification kinds: friction on the nominal RNEA, or the full rigid-body regressor too."""
COULOMB_SMOOTHING = 0.02
"""v_c in rad/s: tanh(dq / v_c) stands for sign(dq)."""
SPRING_OFFSET_RANGE = 0.6
"""The s1 spring's angle offset is fitted within +-this (rad)."""
SPRING_NODES = 13
"""Chebyshev nodes of the spring offset (columns of the statistics)."""


def check_kind(kind: str) -> str:
    """``kind`` when it is an identification kind, else ConfigError."""
    if kind not in KINDS:
        raise ConfigError(f"unknown identification kind {kind!r}; kinds: {', '.join(KINDS)}")
    return kind


@dataclass(frozen=True)
class IdentificationDesign:
    """Columns and prior of one kind on one arm.

    Attributes:
        kind: ``identified`` or ``identified-rbd``.
        arm: the nominal arm.
        spring: whether s1 carries the gravity spring (then no s1 bias).
        base: the base parameters (``identified-rbd``), else None.
        linear_names: the linearly entering parameters, shape (L,): base parameters, then
            ``<joint>.viscous``, ``<joint>.coulomb``, ``<joint>.bias`` per joint.
        nominal: their nominal values, shape (L,) (URDF base parameters; friction and bias 0).
        scales: the RMS of each parameter's column over seeded random states within the
            limits, shape (L,), N m per parameter unit: the ridge's parameter scales.
        nodes: spring offsets of the spring columns, shape (M,) rad (empty without spring).
        spring_nominal: (k, delta) of the Rethink spring model, N/mm and rad.
        spring_scales: scales of k and delta, like ``scales``.
    """

    kind: str
    arm: Arm
    spring: bool
    base: BaseParameters | None
    linear_names: tuple[str, ...]
    nominal: np.ndarray
    scales: np.ndarray
    nodes: np.ndarray
    spring_nominal: tuple[float, float]
    spring_scales: tuple[float, float]

    @property
    def s1(self) -> int:
        """Index of s1 in the arm's joints (-1 without spring)."""
        return self.arm.short_joint_names.index("s1") if self.spring else -1

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names of the statistics, shape (p,) = (L + M,)."""
        return self.linear_names + tuple(f"s1.spring_u({d:+.6f})" for d in self.nodes)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the solved parameters: the linear ones, then ``s1.spring_k``, ``s1.spring_offset``."""
        return self.linear_names + (("s1.spring_k", "s1.spring_offset") if self.spring else ())

    def friction_index(self, joint: int, what: str) -> int:
        """Column of ``<joint>.viscous`` / ``.coulomb`` / ``.bias`` (-1 when absent)."""
        name = f"{self.arm.short_joint_names[joint]}.{what}"
        return self.linear_names.index(name) if name in self.linear_names else -1

    def design_matrix(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """The regressor rows, shape (T, n, p): row (t, j) multiplies into joint j's torque."""
        T, n = q.shape
        A = np.zeros((T, n, len(self.columns)))
        nb = 0
        if self.base is not None:
            nb = len(self.base.names)
            A[:, :, :nb] = self.base.regressor(self.arm, q, dq, ddq)
        for j in range(n):
            A[:, j, self.friction_index(j, "viscous")] = dq[:, j]
            A[:, j, self.friction_index(j, "coulomb")] = np.tanh(dq[:, j] / COULOMB_SMOOTHING)
            b = self.friction_index(j, "bias")
            if b >= 0:
                A[:, j, b] = 1.0
        if self.spring:
            L = len(self.linear_names)
            for m, d in enumerate(self.nodes):
                A[:, self.s1, L + m] = -S1Spring(1.0, offset=float(d)).torque(q[:, self.s1])
        return A

    def target(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """What the columns explain, shape (T, n), N m: ``tau - RNEA`` (identified) or ``tau``."""
        return tau - self.arm.rnea(q, dq, ddq) if self.base is None else np.array(tau, dtype=float)

    def interpolation(self, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """Lagrange weights of the spring nodes at offset ``delta`` and their derivatives, shapes (M,).

        The solver calls this ~10^5 times per fit (offset search x weighting passes x CV folds): the
        Lagrange basis is inverted once per design (``_lagrange``) and the Chebyshev polynomials at
        ``delta`` come from their recurrence, the same operations as ``chebyshev.chebvander``."""
        coef, dcoef = self._lagrange
        t = _chebyshev_values(delta / SPRING_OFFSET_RANGE, len(self.nodes))
        return t @ coef, t[:-1] @ dcoef / SPRING_OFFSET_RANGE

    @functools.cached_property
    def _lagrange(self) -> tuple[np.ndarray, np.ndarray]:
        """Chebyshev coefficients of the nodes' Lagrange polynomials (column m: L_m) and of their
        derivatives, shapes (M, M) and (M - 1, M)."""
        M = len(self.nodes)
        coef = np.linalg.inv(chebyshev.chebvander(self.nodes / SPRING_OFFSET_RANGE, M - 1))
        return coef, chebyshev.chebder(coef, axis=0)


def _chebyshev_values(x: float, m: int) -> np.ndarray:
    """T_0(x) .. T_{m-1}(x), shape (m,), by the recurrence T_k = 2 x T_{k-1} - T_{k-2} (as chebvander)."""
    t = [1.0, float(x)][:m]
    x2 = 2.0 * float(x)
    for _ in range(2, m):
        t.append(t[-1] * x2 - t[-2])
    return np.asarray(t)


def identification_design(arm: Arm, kind: str, spring: bool | None = None) -> IdentificationDesign:
    """The design of ``kind`` on ``arm``; ``spring`` defaults to the Baxter registry arms."""
    check_kind(kind)
    use_spring = arm.has_s1_spring if spring is None else bool(spring)
    if use_spring and "s1" not in arm.short_joint_names:
        raise UnknownJointError(f"arm {arm.name} has no s1 joint for the gravity spring")
    base = base_parameters(arm) if kind == "identified-rbd" else None
    names = list(base.names) if base is not None else []
    nominal = list(base.nominal) if base is not None else []
    for j in arm.short_joint_names:
        extra = ("viscous", "coulomb") if use_spring and j == "s1" else ("viscous", "coulomb", "bias")
        names += [f"{j}.{w}" for w in extra]
        nominal += [0.0] * len(extra)
    M = SPRING_NODES if use_spring else 0
    nodes = np.sort(SPRING_OFFSET_RANGE * np.cos(np.pi * np.arange(M) / max(M - 1, 1)))
    rethink = S1Spring()
    design = IdentificationDesign(kind, arm, use_spring, base, tuple(names), np.array(nominal), np.ones(len(names)),
                                  nodes, (rethink.k, rethink.offset), (1.0, 1.0))
    # Parameter scales: the RMS of each column over seeded random states within the limits.
    q, dq, ddq = reference_states(arm)
    A = design.design_matrix(q, dq, ddq)
    rms = np.sqrt(np.mean(np.sum(A**2, axis=1), axis=0))
    scales = np.where(rms[: len(names)] > 0, rms[: len(names)], 1.0)
    spring_scales = (1.0, 1.0)
    if use_spring:
        q1 = q[:, design.s1]
        unit = S1Spring(1.0)
        spring_scales = (float(np.sqrt(np.mean(unit.torque(q1) ** 2))),
                         float(rethink.k * np.sqrt(np.mean(unit.torque_offset_derivative(q1) ** 2))))
    return IdentificationDesign(kind, arm, use_spring, base, tuple(names), np.array(nominal), scales, nodes,
                                (rethink.k, rethink.offset), spring_scales)
