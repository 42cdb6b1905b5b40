"""The identified priors: the rigid-body model plus friction, bias and spring, fitted by least squares.

Two kinds, one code path (design.py gives the model, statistics.py the data's sufficient
statistics, solve.py the solver):

- ``identified``: RNEA on the nominal URDF kept fixed, per joint a viscous coefficient
  (N m s/rad), a tanh(dq / 0.02) Coulomb level (N m) and a torque bias (N m), and for
  Baxter's s1 the gravity spring's stiffness (N/mm) and angle offset (rad) in place of the bias.
- ``identified-rbd`` (as Gaz et al. 2019 for the Panda): the same, plus the arm's base
  inertial parameters (regressor.py) fitted with a ridge toward the nominal URDF's.

``fit_identified_prior(arm, trajectories, kind)`` is
``solve_identification([identification_statistics(arm, trajectories, kind)], arm, kind)``:
a federated fit (statistics per robot, summed on the server) is the same computation.

*Robust fit* (``huber_passes`` > 0, ``robust_identification``): Huber's loss instead of least squares,
by iteratively reweighted least squares. Each pass weighs every sample and joint by
``min(1, delta_j / |r|)``, ``r`` the residual of the previous pass's prior and ``delta_j`` fixed by the
plain fit (``HUBER_DELTA`` x its residual RMS), and solves again from the weighted statistics: a
contact spike or a mislabelled stretch of a recording pulls the fit linearly, not quadratically.
Federated, each pass is one more round-0 query: the server sends the current fit, every client
returns the weighted statistics of its data around it.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError, DataFormatError, UnknownJointError
from ifl_hybrid.prior.design import COULOMB_SMOOTHING, IdentificationDesign, check_kind, identification_design
from ifl_hybrid.prior.guard import check_folds, choose_ridge, fit_at_ridge, guard_choice, held_out_rms
from ifl_hybrid.prior.regressor import arm_fingerprint, arm_with_parameters, standard_parameters
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.solve import UNEXCITED_RESOLUTION, nominal_coefficients, solve_weighted
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.prior.statistics import (
    IdentificationStatistics,
    RowWeights,
    friction_statistics,
    statistics_of_design,
)
from ifl_hybrid.robot import Arm

__all__ = ["COULOMB_SMOOTHING", "DEFAULT_RIDGE", "HUBER_DELTA", "IdentifiedPrior", "fit_identified_prior",
           "huber_weights", "robust_identification", "solve_identification"]

HUBER_DELTA = 0.5
"""The robust fit's default Huber threshold per joint (``prior.huber-delta``), in units of that joint's residual
RMS under the plain fit:
a row whose residual exceeds it weighs delta / |r| (chosen on the real training files' CV folds,
studies/identification_cv: 0.5 and 1.0 within 0.3 %, 0.5 the better on both sets)."""
DEFAULT_RIDGE = 0.1
"""Weight of the nominal values, in reference samples (solve.py); chosen by leave-one-file-out
on the real training files (docs/prior.md)."""
FORMAT = "ifl_hybrid.identified-prior/1"
GUARD_LABELS = {"identified": "friction-only (prior kind identified)"}
"""How the guard's warning names a simpler model it keeps at a joint (the others by their kind: nominal)."""


@dataclass
class IdentifiedPrior:
    """A fitted prior: rigid body (nominal, or with identified inertias) plus friction, bias and spring.

    Attributes:
        arm: the nominal arm it was fitted on.
        viscous, coulomb, bias: per-joint parameters, shape (n,): N m s/rad, N m, N m.
        spring: the fitted s1 spring (None for arms without one).
        name: ``identified`` or ``identified-rbd``.
        fit_info: the fit report (samples, files, condition number, unexcited parameters, ...).
        inertial: ``identified-rbd``: the standard inertial parameters of the rigid body,
            shape (10 n,) (regressor.py), else None (the nominal URDF's).
        base: ``identified-rbd``: the fitted base parameters by name, for reports.
        nominal_rigid: ``identified-rbd`` with the guard: the joints (short names) whose rigid-body
            torque is the nominal URDF's (the guard kept the nominal or friction-only model there).
    """

    arm: Arm
    viscous: np.ndarray
    coulomb: np.ndarray
    bias: np.ndarray
    spring: S1Spring | None = None
    name: str = "identified"
    fit_info: dict[str, Any] = field(default_factory=dict)
    inertial: np.ndarray | None = None
    base: dict[str, float] | None = None
    nominal_rigid: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        body = self.arm if self.inertial is None else arm_with_parameters(self.arm, self.inertial)
        self._rigid = RigidBodyPrior(body, self.spring, self.name)
        self.nominal_rigid = tuple(self.nominal_rigid)
        unknown = [j for j in self.nominal_rigid if j not in self.arm.short_joint_names]
        if unknown:
            raise UnknownJointError(f"identified prior: nominal_rigid names joint {unknown[0]!r}, not a joint of "
                                    f"arm {self.arm.name} ({', '.join(self.arm.short_joint_names)})")
        self._nominal_mask = np.isin(self.arm.short_joint_names, self.nominal_rigid)
        self._nominal = RigidBodyPrior(self.arm, self.spring, self.name) if self.inertial is not None else None

    @property
    def nominal_mask(self) -> np.ndarray | None:
        """Joints whose rigid-body torque is the nominal URDF's (bool, (n,)), or None when none is."""
        return self._nominal_mask if self._nominal is not None and self._nominal_mask.any() else None

    @property
    def rigid(self) -> RigidBodyPrior:
        """Its rigid-body part: RNEA on its body (the fitted inertial parameters, or the nominal URDF's) minus
        the fitted s1 spring; ``torque`` adds the friction and bias terms to it."""
        return self._rigid

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Identified torque, shape (T, n), N m, for q, dq, ddq of shape (T, n)."""
        tau = self._rigid.torque(q, dq, ddq)
        mask = self.nominal_mask
        if mask is not None:
            assert self._nominal is not None
            tau[:, mask] = self._nominal.torque(q, dq, ddq)[:, mask]
        dq = np.asarray(dq, dtype=float)
        return tau + self.viscous * dq + self.coulomb * np.tanh(dq / COULOMB_SMOOTHING) + self.bias

    def torque_trajectory(self, traj: Trajectory) -> np.ndarray:
        """Identified torque along a trajectory in the arm's joint order, shape (T, n), N m."""
        cols = trajectory_columns(self.arm, traj)
        t = traj.with_accelerations()
        assert t.ddq is not None
        return self.torque(t.q[:, cols], t.dq[:, cols], t.ddq[:, cols])

    def parameters(self) -> dict[str, object]:
        """The fitted values, per joint name, and the fit report, for reports."""
        names = self.arm.short_joint_names
        out: dict[str, object] = {
            "kind": self.name,
            "viscous_Nms_per_rad": dict(zip(names, self.viscous.tolist(), strict=True)),
            "coulomb_Nm": dict(zip(names, self.coulomb.tolist(), strict=True)),
            "bias_Nm": dict(zip(names, self.bias.tolist(), strict=True)),
        }
        if self.spring is not None:
            out["s1_spring"] = {"k_N_per_mm": self.spring.k, "offset_rad": self.spring.offset}
        if self.base is not None:
            out["base_parameters"] = dict(self.base)
        out.update(self.fit_info)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-able; ``IdentifiedPrior.from_dict(arm, d)`` rebuilds it exactly."""
        return {
            "format": FORMAT, "kind": self.name, "arm": self.arm.name, "joints": list(self.arm.joint_names),
            "arm_fingerprint": arm_fingerprint(self.arm),
            "viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(), "bias": self.bias.tolist(),
            "spring": asdict(self.spring) if self.spring is not None else None,
            "inertial": self.inertial.tolist() if self.inertial is not None else None,
            "base": dict(self.base) if self.base is not None else None,
            "nominal_rigid": list(self.nominal_rigid),
            "fit_info": self.fit_info,
        }

    @classmethod
    def from_dict(cls, arm: Arm, d: Mapping[str, Any]) -> IdentifiedPrior:
        """Rebuild from ``to_dict()``; ConfigError if it was fitted on another arm."""
        if d.get("format") != FORMAT:
            raise ConfigError(f"identified prior: format {d.get('format')!r}, expected {FORMAT!r}")
        mine = (arm.name, list(arm.joint_names), arm_fingerprint(arm))
        theirs = (d.get("arm"), list(d.get("joints", [])), d.get("arm_fingerprint"))
        if mine != theirs:
            raise ConfigError(
                f"identified prior fitted on arm {theirs[0]} (joints {', '.join(theirs[1])}, dynamics {theirs[2]}) "
                f"cannot be used on arm {mine[0]} (joints {', '.join(mine[1])}, dynamics {mine[2]})")
        spring = S1Spring(**d["spring"]) if d.get("spring") is not None else None
        inertial = np.array(d["inertial"], dtype=float) if d.get("inertial") is not None else None
        return cls(arm, np.array(d["viscous"], dtype=float), np.array(d["coulomb"], dtype=float),
                   np.array(d["bias"], dtype=float), spring, check_kind(str(d["kind"])),
                   dict(d.get("fit_info", {})), inertial, dict(d["base"]) if d.get("base") is not None else None,
                   tuple(d.get("nominal_rigid", ())))


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _unexcited_warning(kind: str, names: list[str], base: tuple[str, ...], samples: int, count: int) -> str:
    by_joint: dict[str, list[str]] = {}
    for name in names:
        joint, what = name.split(".", 1)
        by_joint.setdefault(joint, []).append(f"base parameter {what}" if name in base else what)
    parts = [f"joint {j} ({', '.join(w)})" for j, w in by_joint.items()]
    few = f"only {samples} samples for {count} parameters; " if samples < 10 * count else ""
    return (f"{kind}: {few}the data hardly excite {'; '.join(parts)}: the ridge keeps "
            f"{'it' if len(names) == 1 else 'them'} near the nominal value (data resolution < {UNEXCITED_RESOLUTION})")


def _checked_statistics(stats_list: Sequence[IdentificationStatistics], arm: Arm, kind: str | None,
                        ridge: float, weighting: int) -> tuple[IdentificationStatistics, IdentificationDesign]:
    """The summed statistics and their design, after checking the arguments."""
    if not stats_list:
        raise DataFormatError("identification needs the statistics of at least one training trajectory")
    if not (isinstance(ridge, int | float) and math.isfinite(ridge) and ridge >= 0):
        raise ConfigError(f"ridge must be a finite number >= 0, got {ridge!r}")
    if isinstance(weighting, bool) or not isinstance(weighting, int) or weighting < 0:
        raise ConfigError(f"weighting must be a whole number of reweighting passes >= 0, got {weighting!r}")
    stats = sum(stats_list[1:], stats_list[0])
    if kind is not None and check_kind(kind) != stats.kind:
        raise ConfigError(f"asked to solve a {kind} identification from {stats.kind} statistics")
    if (arm.name, tuple(arm.joint_names), arm_fingerprint(arm)) != (
            stats.arm_name, stats.joint_names, stats.arm_fingerprint):
        raise ConfigError(f"{stats.identity()} cannot be solved on arm {arm.name} ({arm_fingerprint(arm)})")
    design = identification_design(arm, stats.kind, spring=any(c.startswith("s1.spring_u") for c in stats.columns))
    if design.columns != stats.columns:
        raise ConfigError(f"{stats.identity()}: its columns differ from this toolkit's {stats.kind} design")
    if stats.samples == 0:
        raise DataFormatError("identification statistics hold no samples")
    return stats, design


def _solved_prior(design: IdentificationDesign, stats: IdentificationStatistics, ridge: float, weighting: int,
                  warn: bool = True, physical: bool = False) -> IdentifiedPrior:
    """The prior of the (weighted) ridge solution on ``stats``, with its fit report."""
    arm = design.arm
    sol, weights = solve_weighted(design, stats, float(ridge), weighting, physical)
    names = design.parameter_names
    values = dict(zip(names, sol.theta.tolist(), strict=True))
    unexcited = [n for n, r in zip(names, sol.resolution, strict=True) if r < UNEXCITED_RESOLUTION]
    if unexcited and warn:
        base_names = design.base.names if design.base is not None else ()
        warnings.warn(_unexcited_warning(stats.kind, unexcited, base_names, stats.samples, len(names)), stacklevel=3)
    sq = stats.squared_residuals(sol.coefficients)
    joints = arm.short_joint_names
    viscous, coulomb, bias = (np.array([values.get(f"{j}.{w}", 0.0) for j in joints])
                              for w in ("viscous", "coulomb", "bias"))
    spring = S1Spring(values["s1.spring_k"], offset=values["s1.spring_offset"]) if design.spring else None
    inertial, base = None, None
    if design.base is not None:
        beta = sol.theta[: len(design.base.names)]
        inertial = sol.inertial if sol.inertial is not None else design.base.standard(beta,
                                                                                          standard_parameters(arm.model))
        base = dict(zip(design.base.names, beta.tolist(), strict=True))
    info: dict[str, Any] = {
        "fit_samples": int(stats.samples), "fit_files": list(stats.files), "ridge": float(ridge),
        "parameter_count": len(names),
        "condition_number": _finite_or_none(sol.condition),
        "condition_number_regularised": _finite_or_none(sol.condition_regularised),
        "unexcited_parameters": unexcited,
        "unexcited_joints": sorted({u.split(".", 1)[0] for u in unexcited}, key=joints.index),
        "rms_residual_Nm": {j: float(np.sqrt(sq[i] / stats.samples)) for i, j in enumerate(joints)},
    }
    if sol.inertial is not None:
        info["physical"] = True
    if weighting:
        info["weighting_passes"] = int(weighting)
        info["joint_weights"] = dict(zip(joints, weights.tolist(), strict=True))
    if design.spring:
        info["spring_offset_at_bound"] = sol.offset_at_bound
        if sol.offset_at_bound and warn:
            warnings.warn(f"{stats.kind}: the s1 spring offset {values['s1.spring_offset']:+.2f} rad lies on the "
                          "bound of the fitted range", stacklevel=3)
    return IdentifiedPrior(arm, viscous, coulomb, bias, spring, stats.kind, info, inertial, base)


def _candidate_fits(design: IdentificationDesign, weighting: int,
                    physical: bool = False) -> dict[str, Callable[..., np.ndarray]]:
    """The guard's candidates (guard.CANDIDATES) as ``fit(train_stats, ridge) -> c`` in ``design``'s columns."""
    def full(s: IdentificationStatistics, r: float) -> np.ndarray:
        return solve_weighted(design, s, r, weighting, physical)[0].coefficients

    nominal = nominal_coefficients(design)
    fits: dict[str, Callable[..., np.ndarray]] = {"nominal": lambda s, r: nominal, design.kind: full}
    if design.base is not None:
        friction = identification_design(design.arm, "identified", design.spring)
        beta = design.nominal[: len(design.base.names)]

        def friction_only(s: IdentificationStatistics, r: float) -> np.ndarray:
            c = solve_weighted(friction, friction_statistics(s, beta), r, weighting)[0].coefficients
            return np.concatenate([beta, c])

        fits["identified"] = friction_only
    return fits


def _guarded(full: IdentifiedPrior, friction: IdentifiedPrior | None, choice: list[str]) -> IdentifiedPrior:
    """``full`` with, per joint, the friction, bias (s1: spring) and rigid body of the chosen candidate."""
    viscous, coulomb, bias = full.viscous.copy(), full.coulomb.copy(), full.bias.copy()
    spring = full.spring
    joints = full.arm.short_joint_names
    for j, c in enumerate(choice):
        if c == full.name:
            continue
        src = friction if c == "identified" and friction is not None else full
        nominal = c == "nominal"
        viscous[j], coulomb[j], bias[j] = (0.0, 0.0, 0.0) if nominal else (src.viscous[j], src.coulomb[j], src.bias[j])
        if spring is not None and joints[j] == "s1":
            spring = S1Spring() if nominal else src.spring
    rigid_nominal = tuple(j for j, c in zip(joints, choice, strict=True) if c != full.name) \
        if full.inertial is not None else ()
    return IdentifiedPrior(full.arm, viscous, coulomb, bias, spring, full.name, dict(full.fit_info), full.inertial,
                           full.base, rigid_nominal)


def solve_identification(stats_list: Sequence[IdentificationStatistics], arm: Arm, kind: str | None = None,
                         ridge: float = DEFAULT_RIDGE, *, weighting: int = 0, ridge_cv: bool = False,
                         guard: bool = False, physical: bool = False) -> IdentifiedPrior:
    """Solve the identification from summed statistics (one robot's, or many robots').

    Args:
        stats_list: statistics of one kind on this arm (``identification_statistics``); with ``ridge_cv``
            or ``guard`` each element is one cross-validation fold (a file's, a client's files').
        arm: the nominal arm the statistics were computed with.
        kind: expected kind (default: the statistics').
        ridge: weight of the nominal values, in reference samples (>= 0; 0: plain least squares).
        weighting: passes of per-joint reweighting by the inverse mean squared residual (0: every
            joint's rows weigh the same; solve.py).
        ridge_cv: choose the ridge of guard.RIDGE_GRID by leave-one-fold-out (``ridge`` is then unused).
        guard: per joint, keep the nominal or friction-only model where the fit loses to it on the
            leave-one-fold-out folds (guard.py), with a warning naming the joint.
        physical: ``identified-rbd``: the bodies' inertial parameters physically consistent (physical.py;
            positive mass, positive-definite pseudo-inertia); the friction-only kind has none to constrain.
    """
    stats, design = _checked_statistics(stats_list, arm, kind, ridge, weighting)
    physical = bool(physical) and design.base is not None
    folds = list(stats_list)
    if (ridge_cv or guard) and len(folds) < 2:  # one file or one client: nothing to cross-validate on
        warnings.warn(f"{stats.kind}: the guard and the ridge by cross-validation need at least 2 files (or "
                      f"clients); with {len(folds)} the full fit is kept at the default ridge", UserWarning,
                      stacklevel=2)
        ridge_cv = guard = False
    if ridge_cv or guard:
        check_folds(folds, f"{stats.kind} {'guard' if guard else 'ridge by cross-validation'}")
    candidates = _candidate_fits(design, weighting, physical)
    fits = candidates if guard else {stats.kind: candidates[stats.kind]}
    ridges = {name: float(ridge) for name in fits}
    scores: dict[str, dict[str, float]] = {}
    if ridge_cv:
        for name in fits:
            if name != "nominal":
                ridges[name], scores[name] = choose_ridge(folds, fits[name])
    prior = _solved_prior(design, stats, ridges[stats.kind], weighting, physical=physical)
    if ridge_cv:
        prior.fit_info["ridge_cv_mean_rms_Nm"] = scores[stats.kind]
    if not guard:
        return prior
    rms = {name: held_out_rms(folds, functools.partial(fit_at_ridge, fit, ridges[name])) for name, fit in fits.items()}
    choice = guard_choice(rms)
    joints = arm.short_joint_names
    friction = None
    if design.base is not None and "identified" in choice:
        beta = design.nominal[: len(design.base.names)]
        friction = _solved_prior(identification_design(arm, "identified", design.spring),
                                 friction_statistics(stats, beta), ridges["identified"], weighting, warn=False)
    kept = [(j, c) for j, c in zip(joints, choice, strict=True) if c != stats.kind]
    if kept:
        parts = [f"joint {j} keeps the {GUARD_LABELS.get(c, c)} model (held-out RMS {rms[c][i]:.3f} N m against "
                 f"{rms[stats.kind][i]:.3f} for the fit)" for i, (j, c) in enumerate(zip(joints, choice, strict=True))
                 if c != stats.kind]
        warnings.warn(f"{stats.kind}: on {len(folds)} leave-one-fold-out folds the fit is worse than a simpler "
                      f"model at {len(kept)} joint(s): {'; '.join(parts)}", stacklevel=2)
        prior = _guarded(prior, friction, choice)
    prior.fit_info["guard"] = {
        "folds": len(folds), "choice": dict(zip(joints, choice, strict=True)),
        "held_out_rms_Nm": {name: dict(zip(joints, v.tolist(), strict=True)) for name, v in rms.items()},
        "ridges": ridges}
    return prior


def huber_weights(prior: IdentifiedPrior) -> RowWeights:
    """The row weights of the next robust pass around ``prior`` (whose ``fit_info`` holds the thresholds,
    ``huber_delta_Nm``): ``min(1, delta_j / |tau_j - prior_j|)`` per sample and joint (Huber's loss by
    iteratively reweighted least squares: rows within delta of the fit weigh 1, outliers delta / |r|)."""
    delta = np.array([prior.fit_info["huber_delta_Nm"][j] for j in prior.arm.short_joint_names])

    def weights(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        r = np.abs(tau - prior.torque(q, dq, ddq))
        return np.minimum(1.0, delta / np.maximum(r, 1e-300))

    return weights


def robust_identification(first: IdentifiedPrior, refit: Callable[[IdentifiedPrior], IdentifiedPrior], *,
                          huber_passes: int = 0, huber_delta: float = HUBER_DELTA) -> IdentifiedPrior:
    """Huber's loss by ``huber_passes`` of iteratively reweighted least squares from the plain fit ``first``.

    The thresholds are fixed by the plain fit, ``huber_delta`` x each joint's residual RMS
    (``fit_info["rms_residual_Nm"]``), and travel in the fit report; ``refit(prior)`` solves the
    identification (same options) from the statistics weighted by ``huber_weights(prior)``: in one
    process, or the clients' weighted statistics, one query per pass (a federated fit equals the pooled one).
    The keyword options are ``PriorConfig.robust_options``.
    """
    passes = huber_passes
    if isinstance(passes, bool) or not isinstance(passes, int) or passes < 0:
        raise ConfigError(f"prior.huber-passes must be a whole number of passes >= 0, got {passes!r}")
    if passes == 0:
        return first
    joints = first.arm.short_joint_names
    delta = {j: huber_delta * float(first.fit_info["rms_residual_Nm"][j]) for j in joints}
    prior = first
    for k in range(passes):
        prior.fit_info["huber_delta_Nm"] = delta
        prior.fit_info["huber_passes"] = k
        prior = refit(prior)
    prior.fit_info["huber_delta_Nm"], prior.fit_info["huber_passes"] = delta, passes
    return prior


def fit_identified_prior(arm: Arm, trajectories: Sequence[Trajectory], kind: str = "identified",
                         spring: bool | None = None, ridge: float = DEFAULT_RIDGE, *, weighting: int = 0,
                         ridge_cv: bool = False, guard: bool = False, physical: bool = False,
                         huber_passes: int = 0, huber_delta: float = HUBER_DELTA) -> IdentifiedPrior:
    """Fit an identified prior on training trajectories (their ddq is derived from dq when absent).

    Args:
        arm: the arm with its nominal URDF.
        trajectories: training trajectories.
        kind: ``identified`` (friction, bias, spring on the nominal RNEA) or ``identified-rbd``
            (plus the base inertial parameters).
        spring: fit the s1 spring term (default: for a registry Baxter arm).
        ridge: weight of the nominal values, in reference samples (solve.py).
        weighting: passes of per-joint reweighting (``solve_identification``).
        ridge_cv: choose the ridge by leave-one-fold-out; each trajectory is one fold (leave-one-file-out),
            as each file of a federated client is.
        guard: per joint, keep a simpler model where the fit loses on those folds (``solve_identification``).
        physical: physically consistent bodies (``identified-rbd``; ``solve_identification``).
        huber_passes: passes of Huber reweighting after the plain fit (``robust_identification``; 0: least squares).
        huber_delta: the Huber threshold, x each joint's residual RMS under the plain fit.
    """
    if not trajectories:
        raise DataFormatError("identification needs at least one training trajectory (--fit-on)")
    design = identification_design(arm, kind, spring)
    groups = [[t] for t in trajectories] if ridge_cv or guard else [list(trajectories)]

    def solve(weights: RowWeights | None) -> IdentifiedPrior:
        stats_list = [statistics_of_design(design, g, weights) for g in groups]
        return solve_identification(stats_list, arm, kind, ridge, weighting=weighting, ridge_cv=ridge_cv, guard=guard,
                                    physical=physical)

    return robust_identification(solve(None), lambda prior: solve(huber_weights(prior)), huber_passes=huber_passes,
                                 huber_delta=huber_delta)
