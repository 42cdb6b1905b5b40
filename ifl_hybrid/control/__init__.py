"""Control: the learned models as CasADi Functions, and computed-torque tracking on the simulated plant.

- ``casadi_model``: BRNN / hybrid / prior as ``casadi.Function`` s of a window of desired states;
- ``pinocchio_callbacks``: Pinocchio RNEA and ABA as ``casadi.Callback`` s with analytic Jacobians;
- ``plant_casadi``: the simulator's as-built series-elastic plant in CasADi (RK4 step) and its
  own inverse dynamics;
- ``tracking``: feedforward, the 1 kHz loop (``mapaccum``), metrics and plots;
- ``experiment``: a motion planned or read, the models loaded, each tracked: the core of ``track``.

(``ifl-hybrid track`` and ``export`` are ``ifl_hybrid/cli/track.py`` and ``cli/export.py``.)
"""

from ifl_hybrid.control.casadi_model import CasadiModel, model_function, prior_function, s1_spring_expr
from ifl_hybrid.control.pinocchio_callbacks import AbaCallback, RneaCallback
from ifl_hybrid.control.plant_casadi import CasadiPlant, plant_inverse_dynamics
from ifl_hybrid.control.tracking import (
    Feedforward,
    PDGains,
    Rollout,
    SampledMotion,
    TrackingLoop,
    oracle_feedforward,
    tick_times,
    tracking_metrics,
    window_feedforward,
    zero_feedforward,
)

__all__ = [
    "AbaCallback",
    "CasadiModel",
    "CasadiPlant",
    "Feedforward",
    "PDGains",
    "RneaCallback",
    "Rollout",
    "SampledMotion",
    "TrackingLoop",
    "model_function",
    "oracle_feedforward",
    "plant_inverse_dynamics",
    "prior_function",
    "s1_spring_expr",
    "tick_times",
    "tracking_metrics",
    "window_feedforward",
    "zero_feedforward",
]
