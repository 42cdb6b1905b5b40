"""Analytic torque priors: rigid-body RNEA, Baxter's s1 spring, the identified variants."""

from ifl_hybrid.prior.design import KINDS as IDENTIFICATION_KINDS
from ifl_hybrid.prior.identified import IdentifiedPrior, fit_identified_prior, solve_identification
from ifl_hybrid.prior.regressor import BaseParameters, base_parameters, standard_parameters, torque_regressor
from ifl_hybrid.prior.rnea import RigidBodyPrior, baxter_priors
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.prior.statistics import IdentificationStatistics, identification_statistics

__all__ = [
    "IDENTIFICATION_KINDS",
    "BaseParameters",
    "IdentificationStatistics",
    "IdentifiedPrior",
    "RigidBodyPrior",
    "S1Spring",
    "base_parameters",
    "baxter_priors",
    "fit_identified_prior",
    "identification_statistics",
    "solve_identification",
    "standard_parameters",
    "torque_regressor",
]
