"""Analytic torque priors: rigid-body RNEA, Baxter's s1 spring, the identified variant."""

from ifl_hybrid.prior.identified import IdentifiedPrior, fit_identified_prior
from ifl_hybrid.prior.rnea import RigidBodyPrior, TorqueModel, baxter_priors, trajectory_columns
from ifl_hybrid.prior.spring import S1Spring

__all__ = [
    "IdentifiedPrior",
    "RigidBodyPrior",
    "S1Spring",
    "TorqueModel",
    "baxter_priors",
    "fit_identified_prior",
    "trajectory_columns",
]
