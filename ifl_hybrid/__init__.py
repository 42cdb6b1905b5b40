"""ifl_hybrid: federated learning of robot-arm inverse dynamics, physics prior + learned residual.

The library's main entry points, one import away (each also lives in the module named beside
it in ``_LAZY``; docs/layout.md maps the package)::

    import ifl_hybrid as ih

    arm = ih.load_arm("baxter", side="left")                     # robot: Pinocchio model
    traj = ih.load_trajectory("recording.csv")                   # data: any trajectory file
    prior = ih.RigidBodyPrior(arm, ih.S1Spring())                # prior: RNEA + Baxter's s1 spring
    run = ih.train_on_files(ih.RunConfig(), ["a.csv", "b.csv"])  # centralised training
    weights = ih.aggregation_weights("fedcubenq", windows, cubes)  # federated: a round's weights

Importing the package loads none of them: each is imported on first use, so ``import ifl_hybrid``
(and the command line's start) stays fast and does not pull in torch, Pinocchio or Flower.
"""

from typing import Any

__version__ = "0.1.0"

_LAZY = {
    # the robot and its data
    "Arm": "ifl_hybrid.robot",
    "RobotSpec": "ifl_hybrid.robot",
    "load_arm": "ifl_hybrid.robot",
    "Trajectory": "ifl_hybrid.data",
    "load_trajectory": "ifl_hybrid.data",
    "generate_dataset": "ifl_hybrid.sim",
    # the analytic prior
    "RigidBodyPrior": "ifl_hybrid.prior",
    "S1Spring": "ifl_hybrid.prior",
    "build_prior": "ifl_hybrid.prior.choice",
    "fit_prior": "ifl_hybrid.prior.choice",
    "run_baseline": "ifl_hybrid.baseline_report",
    # learned models, one run's config, training and evaluation
    "build_model": "ifl_hybrid.models",
    "RunConfig": "ifl_hybrid.config",
    "load_config_file": "ifl_hybrid.config",
    "train_on_files": "ifl_hybrid.centralised",
    "train_checkpoint": "ifl_hybrid.centralised",
    "evaluate_checkpoint": "ifl_hybrid.centralised",
    "load_checkpoint": "ifl_hybrid.checkpoint",
    "error_report": "ifl_hybrid.metrics",
    # federated training
    "aggregation_weights": "ifl_hybrid.federated",
    "federated_config": "ifl_hybrid.federated.runner",
    "run_federated": "ifl_hybrid.federated.runner",
    # out of Python
    "export_c": "ifl_hybrid.control.export",
    "export_onnx": "ifl_hybrid.control.export",
    # the errors the toolkit raises on purpose
    "IflHybridError": "ifl_hybrid.errors",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'ifl_hybrid' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
