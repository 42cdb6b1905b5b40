"""The rigid-body torque regressor and the arm's base inertial parameters.

RNEA is linear in the links' inertial parameters: ``tau = Y(q, dq, ddq) pi`` with ``Y``
of shape (n, 10 n) (Pinocchio's ``computeJointTorqueRegressor`` on the arm's reduced
model) and ``pi`` the *standard parameters*, ten per body in Pinocchio's order
(``Inertia.toDynamicParameters``): mass m (kg), first moments m c_x, m c_y, m c_z
(kg m) and the inertia tensor about the joint frame's origin I_xx, I_xy, I_yy, I_xz,
I_yz, I_zz (kg m^2). Body i is the one moved by joint i (with every locked link below
it merged in).

Not every standard parameter changes the torques (the first link's mass on a vertical
axis does nothing), and some act only in fixed combinations. The *base parameters*
are the independent combinations: a column-pivoted QR of ``Y`` stacked over many
random states within the joint limits (seeded, so every client and the server choose
the same ones) picks ``nb`` independent columns, and every dependent column is a fixed
combination of them, ``Y_d = Y_b K``. Hence ``Y pi = Y_b beta`` with
``beta = pi_b + K pi_d``: base parameter ``e0.Izz`` is the standard parameter of that
name with the dependent parameters regrouped into it. On the Baxter arm nb = 43 of 70.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ifl_hybrid.robot import Arm

INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""The ten standard parameters of a body, in Pinocchio's order (kg, kg m, kg m^2)."""
REFERENCE_STATES = 256
"""Random states the base parameters (and the ridge's parameter scales) are computed on."""
REFERENCE_SEED = 2019
REFERENCE_SPEED = 1.0
"""Reference states: dq uniform in +-min(this, velocity limit), rad/s."""
REFERENCE_ACCELERATION = 3.0
"""Reference states: ddq uniform in +-this, rad/s^2."""
BASE_RANK_TOLERANCE = 1e-8
"""A pivoted column is independent when its |R_ii| exceeds this fraction of |R_00|."""


def standard_parameters(model: pin.Model) -> np.ndarray:
    """The model's standard inertial parameters, shape (10 n,), body by body."""
    return np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)])


def standard_parameter_names(arm: Arm) -> tuple[str, ...]:
    """``<joint>.<parameter>`` for every standard parameter, shape (10 n,)."""
    return tuple(f"{j}.{p}" for j in arm.short_joint_names for p in INERTIAL_NAMES)


def arm_fingerprint(arm: Arm) -> str:
    """A short digest of the arm's nominal dynamics (inertias and joint placements).

    Two arms of the same name and joints but different URDFs (nominal, as-built) differ here.
    """
    m = arm.model
    parts = [standard_parameters(m)]
    parts += [np.asarray(m.jointPlacements[i].homogeneous).ravel() for i in range(1, m.njoints)]
    text = ",".join(f"{x:.9g}" for x in np.concatenate(parts))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def torque_regressor(arm: Arm, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """Joint torque regressor ``Y``, shape (T, n, 10 n), for q, dq, ddq of shape (T, n).

    ``Y[t] @ standard_parameters(arm.model)`` is RNEA at sample t (N m). About 10-20 us a sample.
    """
    qs, vs, As = (np.ascontiguousarray(x, dtype=float) for x in (q, dq, ddq))
    model, data = arm.model, arm.model.createData()
    out = np.empty((qs.shape[0], arm.n, 10 * arm.n))
    for t in range(qs.shape[0]):
        out[t] = pin.computeJointTorqueRegressor(model, data, qs[t], vs[t], As[t])
    return out


def reference_states(arm: Arm, count: int = REFERENCE_STATES,
                     seed: int = REFERENCE_SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeded random states within the joint limits: q, dq, ddq, each of shape (count, n)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.q_lower, arm.q_upper, size=(count, arm.n))
    speed = np.minimum(REFERENCE_SPEED, arm.v_max)
    dq = rng.uniform(-speed, speed, size=(count, arm.n))
    ddq = rng.uniform(-REFERENCE_ACCELERATION, REFERENCE_ACCELERATION, size=(count, arm.n))
    return q, dq, ddq


@dataclass(frozen=True)
class BaseParameters:
    """The base inertial parameters of an arm: ``beta = pi[independent] + regroup @ pi[dependent]``.

    Attributes:
        names: one name per base parameter, shape (nb,): the standard parameter it is based on.
        independent: indices of those standard parameters, shape (nb,).
        dependent: indices of the other standard parameters, shape (10 n - nb,).
        regroup: ``K``, shape (nb, 10 n - nb): ``Y[:, dependent] = Y[:, independent] @ K``.
        nominal: beta of the arm's URDF, shape (nb,).
    """

    names: tuple[str, ...]
    independent: np.ndarray
    dependent: np.ndarray
    regroup: np.ndarray
    nominal: np.ndarray

    def project(self, pi: np.ndarray) -> np.ndarray:
        """Base parameters of standard parameters ``pi`` (10 n,), shape (nb,)."""
        return pi[self.independent] + self.regroup @ pi[self.dependent]

    @functools.cached_property
    def projection(self) -> np.ndarray:
        """``P``, shape (nb, 10 n): ``P @ pi`` is ``project(pi)`` (built once per arm's base parameters)."""
        P = np.zeros((len(self.names), len(self.independent) + len(self.dependent)))
        P[np.arange(len(self.names)), self.independent] = 1.0
        P[:, self.dependent] += self.regroup
        return P

    def standard(self, beta: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Standard parameters (10 n,) with base parameters ``beta``: the dependent ones kept at
        ``reference``'s values, the independent ones solved for. ``project`` of it is ``beta``."""
        pi = np.array(reference, dtype=float)
        pi[self.independent] = beta - self.regroup @ pi[self.dependent]
        return pi

    def regressor(self, arm: Arm, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Base regressor ``Y_b``, shape (T, n, nb): ``Y_b[t] @ beta`` is RNEA at sample t."""
        return torque_regressor(arm, q, dq, ddq)[:, :, self.independent]


def base_parameters(arm: Arm, count: int = REFERENCE_STATES, seed: int = REFERENCE_SEED) -> BaseParameters:
    """The arm's base parameters, from the regressor stacked over ``count`` seeded random states."""
    import scipy.linalg  # here: scipy.linalg costs 0.2 s at CLI start

    q, dq, ddq = reference_states(arm, count, seed)
    W = torque_regressor(arm, q, dq, ddq).reshape(count * arm.n, 10 * arm.n)
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > BASE_RANK_TOLERANCE * diag[0]))
    independent, dependent = perm[:rank], perm[rank:]
    regroup = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
    regroup[np.abs(regroup) < 1e-12 * max(1.0, float(np.abs(regroup).max(initial=0.0)))] = 0.0
    order = np.argsort(independent)  # report the base parameters body by body
    independent, regroup = independent[order], regroup[order]
    names = standard_parameter_names(arm)
    pi = standard_parameters(arm.model)
    nominal = pi[independent] + regroup @ pi[dependent]
    return BaseParameters(tuple(names[i] for i in independent), independent, dependent, regroup, nominal)


def arm_with_parameters(arm: Arm, pi: np.ndarray) -> Arm:
    """A copy of the arm whose bodies carry the standard parameters ``pi`` (10 n,).

    The parameters need not be physically consistent: RNEA is linear in them, so the
    copy's ``rnea`` is ``Y pi`` (batched and parallel, unlike the regressor).
    """
    model = pin.Model(arm.model)
    for i in range(1, model.njoints):
        model.inertias[i] = pin.Inertia.FromDynamicParameters(np.asarray(pi[10 * (i - 1):10 * i], dtype=float))
    return Arm(model, arm.joint_names, arm.tip_frame, arm.base_frame, arm.urdf_path, arm.name, arm.side)
