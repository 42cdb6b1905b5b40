"""The prior is one choice everywhere (the ``[prior]`` table): which analytic model the hybrid adds to.

Kinds:

- ``nominal``: RNEA on the nominal URDF (plus Baxter's s1 spring when ``spring``);
- ``nominal-no-accel``: the same without its inertial term M(q) ddq (``QuasiStaticPrior``);
- ``identified``: nominal RNEA plus per-joint viscous, Coulomb and offset terms and the s1
  spring, fitted by least squares on the training data;
- ``identified-rbd``: base inertial parameters of the rigid-body regressor plus the same
  friction, offset and spring terms, fitted likewise.

An identified prior is fitted on the training data only (``fit_prior``; federated: summed
least-squares statistics, ``prior.identification_statistics``), and its fitted parameters
(``IdentifiedPrior.to_dict()``) travel with it: in the client's task, in the checkpoint.
``build_prior(arm, cfg, fit)`` rebuilds exactly the same prior from them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm
from ifl_hybrid.settings import setting
from ifl_hybrid.torque_model import TorqueModel

PRIOR_KINDS = ("nominal", "nominal-no-accel", "identified", "identified-rbd")
IDENTIFIED_KINDS = ("identified", "identified-rbd")


class QuasiStaticPrior(RigidBodyPrior):
    """The rigid-body prior without its inertial term: RNEA(q, dq, 0) (gravity, Coriolis,
    centrifugal) minus the spring. For recordings whose accelerations (differentiated
    velocities) are too noisy, or whose elastic joints decouple motor torque from link
    acceleration, for the inertial term to help."""

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Torque, N m, with ddq set to zero."""
        return super().torque(q, dq, np.zeros_like(np.asarray(ddq, dtype=float)))


@dataclass(frozen=True)
class PriorConfig:
    """Which prior (``kind``, one of PRIOR_KINDS), whether it has Baxter's s1 spring (arms with an s1 joint),
    and how an identified one is fitted (``solve_identification``): ``weighting`` passes of per-joint
    1/RMS reweighting, ``ridge_cv`` (the ridge by leave-one-file-out), ``guard`` (per joint, the
    nominal or friction-only model where the fit loses on those folds), ``physical`` (identified-rbd's bodies
    physically consistent, physical.py) and ``huber_passes`` (passes of Huber reweighting after the
    least-squares fit: a robust loss; identified.py)."""

    kind: str = setting("nominal", flag="--prior", choices=PRIOR_KINDS, help="the analytic prior (identified kinds "
                        "are fitted on the training data)")
    spring: bool = setting(True, negative="--no-spring", help="Baxter's s1 gravity spring in the prior")
    weighting: int = setting(0, flag="--weighting", help="identification: passes of per-joint 1/RMS reweighting")
    ridge_cv: bool = setting(False, flag="--ridge-cv", negative="--no-ridge-cv",
                             help="identification: the ridge chosen by leave-one-file-out CV")
    guard: bool = setting(False, flag="--guard", negative="--no-guard", help="identification: per joint, the nominal "
                          "or friction-only model where the fit loses on the folds")
    physical: bool = setting(False, flag="--physical", negative="--no-physical", help="identification "
                             "(identified-rbd): physically consistent bodies (positive mass, positive-definite "
                             "pseudo-inertia), nearest the URDF's by the log-det divergence")
    huber_passes: int = setting(0, flag="--huber-passes", help="identification: passes of Huber reweighting after "
                                "the least-squares fit (a robust loss; 0: least squares)")
    huber_delta: float = setting(0.5, flag="--huber-delta", help="identification: the Huber threshold, in units of "
                                 "each joint's residual RMS under the least-squares fit")

    def __post_init__(self) -> None:
        if self.kind not in PRIOR_KINDS:
            raise ConfigError(f"prior.kind: unknown prior {self.kind!r}; priors: {', '.join(PRIOR_KINDS)}")
        for name in ("spring", "ridge_cv", "guard", "physical"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"prior.{name.replace('_', '-')} must be true or false, got {getattr(self, name)!r}")
        if isinstance(self.huber_delta, bool) or not isinstance(self.huber_delta, int | float) or \
                not self.huber_delta > 0:
            raise ConfigError(f"prior.huber-delta must be a number > 0, got {self.huber_delta!r}")
        for name in ("weighting", "huber_passes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"prior.{name.replace('_', '-')} must be a whole number of passes >= 0, got {v!r}")

    @property
    def fit_options(self) -> dict[str, Any]:
        """The identification options, as ``fit_identified_prior`` takes them: every field but the kind
        and the spring (``solve_options`` and ``robust_options``)."""
        return {**self.solve_options, **self.robust_options}

    @property
    def solve_options(self) -> dict[str, Any]:
        """The options of one solve from statistics, as ``solve_identification`` takes them."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in ("kind", "spring") and not f.name.startswith("huber_")}

    @property
    def robust_options(self) -> dict[str, Any]:
        """The robust fit's options (the ``huber_*`` fields), as ``robust_identification`` takes them."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name.startswith("huber_")}

    @property
    def needs_folds(self) -> bool:
        """Whether the fit chooses on leave-one-file-out folds (each file's statistics sent separately)."""
        return self.ridge_cv or self.guard

    @property
    def identified(self) -> bool:
        """Whether this prior is fitted on training data."""
        return self.kind in IDENTIFIED_KINDS

    def to_dict(self) -> dict[str, Any]:
        """The table as a plain dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PriorConfig:
        """The table from a mapping (ConfigError naming an unknown key)."""
        from ifl_hybrid.data.windows import checked_keys

        return cls(**checked_keys(cls, d, "prior"))


def uses_spring(arm: Arm, cfg: PriorConfig) -> bool:
    """Whether a prior of ``cfg`` on ``arm`` has Baxter's s1 spring term (asked for, and the arm has an s1 joint)."""
    return bool(cfg.spring) and "s1" in arm.short_joint_names


def _spring(arm: Arm, cfg: PriorConfig) -> S1Spring | None:
    return S1Spring() if uses_spring(arm, cfg) else None


def prior_name(arm: Arm, cfg: PriorConfig) -> str:
    """The name a prior of ``cfg`` carries in reports (``prior+spring``, ``prior+spring (ddq=0)``, ``identified``)."""
    if cfg.identified:
        return cfg.kind
    name = "prior+spring" if _spring(arm, cfg) else "prior"
    return f"{name} (ddq=0)" if cfg.kind == "nominal-no-accel" else name


def build_prior(arm: Arm, cfg: PriorConfig, fit: dict[str, Any] | None = None) -> TorqueModel:
    """The prior of ``cfg`` on ``arm``; an identified kind needs its fitted parameters ``fit``
    (``IdentifiedPrior.to_dict()``, from ``fit_prior`` or a checkpoint)."""
    if cfg.identified:
        if not fit:
            raise ConfigError(f"prior {cfg.kind!r} is fitted on the training data: no fitted parameters were given")
        from ifl_hybrid.prior.identified import IdentifiedPrior

        prior = IdentifiedPrior.from_dict(arm, fit)
        if prior.name != cfg.kind:
            raise ConfigError(f"the fitted parameters are of prior {prior.name!r}, the config asks for {cfg.kind!r}")
        return prior
    cls = QuasiStaticPrior if cfg.kind == "nominal-no-accel" else RigidBodyPrior
    return cls(arm, _spring(arm, cfg), prior_name(arm, cfg))


def fit_prior(arm: Arm, cfg: PriorConfig, trajectories: Sequence[Trajectory]) -> dict[str, Any] | None:
    """Fit an identified prior on training trajectories (their ddq already estimated, or the default);
    returns its parameters (``to_dict()``), or None for the nominal kinds (nothing to fit)."""
    if not cfg.identified:
        return None
    from ifl_hybrid.prior.identified import fit_identified_prior

    return fit_identified_prior(arm, trajectories, kind=cfg.kind, spring=uses_spring(arm, cfg),
                                **cfg.fit_options).to_dict()
