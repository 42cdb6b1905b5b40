"""Sufficient statistics of the identification's least-squares problem, for federation.

Stacking the design rows ``A`` (design.py) and targets ``b`` of every sample and joint,
the least-squares problem depends on the data only through, per joint j,

    G_j = A_j^T A_j  (p, p),   h_j = A_j^T b_j  (p,),   e_j = b_j^T b_j  (N^2 m^2),

and the sample count. These add over disjoint data: a robot sends its statistics, the
server sums them and solves (``solve_identification``), the same computation as fitting
on the pooled data. ``G`` is a Gram matrix of regressor columns: second moments of the
excitation (and, through the bias columns of ones, first moments such as the mean
velocity), not the trajectories; ``h`` correlates those columns with the torque (the
bias columns: the torque's sum); ``e`` is the torque energy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.prior.design import IdentificationDesign, check_kind, identification_design
from ifl_hybrid.prior.regressor import arm_fingerprint
from ifl_hybrid.robot import Arm

CHUNK_SAMPLES = 2048
"""Samples per block of design rows (bounds the memory: block x n x p doubles)."""
FORMAT = "ifl_hybrid.identification-statistics/1"


@dataclass(frozen=True, eq=False)
class IdentificationStatistics:
    """A^T A, A^T b and b^T b of one kind on one arm, per joint.

    Attributes:
        kind: ``identified`` or ``identified-rbd``.
        arm_name, joint_names, arm_fingerprint: the arm identity (fingerprint: its nominal dynamics).
        columns: column names, shape (p,).
        gram: per-joint ``A_j^T A_j``, shape (n, p, p).
        moment: per-joint ``A_j^T b_j``, shape (n, p), N m x column units.
        energy: per-joint ``b_j^T b_j``, shape (n,), N^2 m^2.
        samples: number of samples (rows per joint).
        files: sources of the trajectories, for the fit report.
    """

    kind: str
    arm_name: str
    joint_names: tuple[str, ...]
    arm_fingerprint: str
    columns: tuple[str, ...]
    gram: np.ndarray
    moment: np.ndarray
    energy: np.ndarray
    samples: int
    files: tuple[str, ...] = ()

    def identity(self) -> str:
        """What the statistics are and whose arm, for messages."""
        return f"{self.kind} statistics of arm {self.arm_name} ({self.arm_fingerprint})"

    def check_compatible(self, other: IdentificationStatistics) -> None:
        """ConfigError unless both are statistics of the same kind, arm and columns."""
        if self.kind != other.kind:
            raise ConfigError(f"cannot combine identification statistics of kinds {self.kind!r} and {other.kind!r}")
        if (self.arm_name, self.joint_names, self.arm_fingerprint) != (
                other.arm_name, other.joint_names, other.arm_fingerprint):
            raise ConfigError(
                f"cannot combine identification statistics of arm {self.arm_name} (joints "
                f"{', '.join(self.joint_names)}, dynamics {self.arm_fingerprint}) and arm {other.arm_name} "
                f"(joints {', '.join(other.joint_names)}, dynamics {other.arm_fingerprint})")
        if self.columns != other.columns:
            diff = sorted(set(self.columns) ^ set(other.columns)) or ["(order)"]
            raise ConfigError(f"cannot combine {self.kind} statistics with different columns: {', '.join(diff[:5])}")

    def __add__(self, other: IdentificationStatistics) -> IdentificationStatistics:
        if not isinstance(other, IdentificationStatistics):
            return NotImplemented
        self.check_compatible(other)
        return IdentificationStatistics(
            self.kind, self.arm_name, self.joint_names, self.arm_fingerprint, self.columns,
            self.gram + other.gram, self.moment + other.moment, self.energy + other.energy,
            self.samples + other.samples, self.files + other.files)

    def __radd__(self, other: object) -> IdentificationStatistics:
        if other == 0:  # sum() starts from 0
            return self
        return NotImplemented

    def squared_residuals(self, coefficients: np.ndarray) -> np.ndarray:
        """Per joint, |A_j c - b_j|^2 of the column weights ``c`` (p,) on these data, shape (n,), N^2 m^2:
        ``c^T G_j c - 2 c^T h_j + e_j`` from the statistics alone (clipped at 0 against rounding)."""
        c = np.asarray(coefficients, dtype=float)
        sq = np.einsum("p,jpq,q->j", c, self.gram, c) - 2 * self.moment @ c + self.energy
        return np.maximum(sq, 0.0)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The numbers, as plain float64 arrays: ``gram`` (n, p, p), ``moment`` (n, p), ``energy`` (n,)."""
        return {"gram": np.array(self.gram), "moment": np.array(self.moment), "energy": np.array(self.energy)}

    def to_meta(self) -> dict[str, Any]:
        """Everything else, JSON-able."""
        return {"format": FORMAT, "kind": self.kind, "arm": self.arm_name, "joints": list(self.joint_names),
                "arm_fingerprint": self.arm_fingerprint, "columns": list(self.columns),
                "samples": int(self.samples), "files": list(self.files)}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> IdentificationStatistics:
        """Rebuild from ``to_arrays()`` and ``to_meta()``; ConfigError on a malformed pair."""
        if meta.get("format") != FORMAT:
            raise ConfigError(f"identification statistics: format {meta.get('format')!r}, expected {FORMAT!r}")
        try:
            n, p = len(meta["joints"]), len(meta["columns"])
            gram, moment, energy = (np.asarray(arrays[k], dtype=np.float64) for k in ("gram", "moment", "energy"))
            kind, samples = check_kind(str(meta["kind"])), int(meta["samples"])
        except KeyError as exc:
            raise ConfigError(f"identification statistics: missing {exc.args[0]!r}") from exc
        for name, a, shape in (("gram", gram, (n, p, p)), ("moment", moment, (n, p)), ("energy", energy, (n,))):
            if a.shape != shape:
                raise ConfigError(f"identification statistics: {name} has shape {a.shape}, expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"identification statistics: {name} holds non-finite values")
        if samples < 0:
            raise ConfigError(f"identification statistics: negative sample count {samples}")
        return cls(kind, str(meta["arm"]), tuple(meta["joints"]), str(meta["arm_fingerprint"]),
                   tuple(meta["columns"]), gram, moment, energy, samples, tuple(meta.get("files", ())))


def empty_statistics(design: IdentificationDesign) -> IdentificationStatistics:
    """Zero statistics of a design (the neutral element of ``+``)."""
    arm, p = design.arm, len(design.columns)
    return IdentificationStatistics(design.kind, arm.name, tuple(arm.joint_names), arm_fingerprint(arm),
                                    design.columns, np.zeros((arm.n, p, p)), np.zeros((arm.n, p)),
                                    np.zeros(arm.n), 0)


def friction_statistics(stats: IdentificationStatistics, base_nominal: np.ndarray) -> IdentificationStatistics:
    """The ``identified`` statistics implied by ``identified-rbd`` ones: the base parameters held at
    their nominal values ``base_nominal`` (B,) (the URDF's, so ``Y_b beta = RNEA``), the target becomes
    ``tau - Y_b beta``: G_rr, h_r - G_rb beta, e - 2 beta^T h_b + beta^T G_bb beta. Exact up to rounding,
    so a friction-only model is fitted and scored from the rigid-body statistics, federated or not."""
    if stats.kind != "identified-rbd":
        raise ConfigError(f"friction statistics come from identified-rbd statistics, not {stats.kind}")
    beta = np.asarray(base_nominal, dtype=float)
    nb = len(beta)
    G_rb = stats.gram[:, nb:, :nb]
    moment = stats.moment[:, nb:] - G_rb @ beta
    energy = (stats.energy - 2 * stats.moment[:, :nb] @ beta
              + np.einsum("p,jpq,q->j", beta, stats.gram[:, :nb, :nb], beta))
    return IdentificationStatistics("identified", stats.arm_name, stats.joint_names, stats.arm_fingerprint,
                                    stats.columns[nb:], np.array(stats.gram[:, nb:, nb:]), moment, energy,
                                    stats.samples, stats.files)


def _states(arm: Arm, traj: Trajectory) -> tuple[np.ndarray, ...]:
    """q, dq, ddq, tau of a trajectory in the arm's joint order, each (T, n); non-finite values refused."""
    cols = trajectory_columns(arm, traj)
    t = traj.with_accelerations()
    assert t.ddq is not None
    out = tuple(np.asarray(x[:, cols], dtype=float) for x in (t.q, t.dq, t.ddq, t.tau))
    for what, x in zip(("q", "dq", "ddq", "tau"), out, strict=True):
        bad = ~np.isfinite(x)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise DataFormatError(f"{traj.source}: non-finite value in {what}_{arm.short_joint_names[col]} "
                                  f"at row {row}: identification needs finite data")
    return out


RowWeights = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``weights(q, dq, ddq, tau) -> w``: a weight per sample and joint, shape (T, n), for states of shape (T, n)."""


def statistics_of_design(design: IdentificationDesign, trajectories: Sequence[Trajectory],
                         weights: RowWeights | None = None) -> IdentificationStatistics:
    """The statistics of ``trajectories`` under ``design`` (see ``identification_statistics``); with
    ``weights``, of the weighted problem: ``G_j = A_j^T W_j A_j``, ``h_j = A_j^T W_j b_j``, ``e_j = b_j^T W_j b_j``
    (the robust fit's reweighting, identified.py)."""
    stats = empty_statistics(design)
    gram, moment, energy = stats.gram.copy(), stats.moment.copy(), stats.energy.copy()
    samples = 0
    for traj in trajectories:
        q, dq, ddq, tau = _states(design.arm, traj)
        for start in range(0, len(q), CHUNK_SAMPLES):
            rows = slice(start, start + CHUNK_SAMPLES)
            A = design.design_matrix(q[rows], dq[rows], ddq[rows])
            b = design.target(q[rows], dq[rows], ddq[rows], tau[rows])
            w = None if weights is None else _checked_weights(weights(q[rows], dq[rows], ddq[rows], tau[rows]), b)
            for j in range(design.arm.n):
                Aw = A[:, j] if w is None else A[:, j] * w[:, j, None]
                gram[j] += Aw.T @ A[:, j]
                moment[j] += Aw.T @ b[:, j]
                energy[j] += b[:, j] @ (b[:, j] if w is None else w[:, j] * b[:, j])
        samples += len(q)
    return IdentificationStatistics(stats.kind, stats.arm_name, stats.joint_names, stats.arm_fingerprint,
                                    stats.columns, gram, moment, energy, samples,
                                    tuple(t.source for t in trajectories))


def _checked_weights(w: np.ndarray, b: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    if w.shape != b.shape or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ConfigError(f"identification row weights must be finite and >= 0 with shape {b.shape}, got shape "
                          f"{w.shape}")
    return w


def identification_statistics(arm: Arm, trajectories: Sequence[Trajectory], kind: str = "identified",
                              spring: bool | None = None, weights: RowWeights | None = None
                              ) -> IdentificationStatistics:
    """A^T A, A^T b, b^T b of the identification of ``kind`` over ``trajectories``.

    Args:
        arm: the nominal arm (every client and the server must load the same one).
        trajectories: the client's data; ddq comes from ``traj.with_accelerations()``.
        kind: ``identified`` or ``identified-rbd``.
        spring: model Baxter's s1 spring (default: for a registry Baxter arm).
        weights: a weight per sample and joint (``RowWeights``; None: every row weighs 1).
    """
    if not trajectories:
        raise DataFormatError("identification needs at least one training trajectory (--fit-on)")
    return statistics_of_design(identification_design(arm, kind, spring), trajectories, weights)
