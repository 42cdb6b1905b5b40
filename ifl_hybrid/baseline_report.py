"""The analytic models and their error figures: how far the rigid-body prior (and the identified
priors) are from the measured torques, per joint; the core of ``ifl-hybrid baseline`` and the demo.

- ``analytic_models``: prior, prior+spring, and with fit data the identified priors (docs/prior.md);
- ``evaluate_models``: each model's MAE, RMSE, r^2 over trajectories pooled;
- ``run_baseline``: load the arm and files and evaluate, JSON-ready;
- ``format_joint_table``, ``plot_mae_bars``: the per-joint table and the bar chart.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import save_figure_atomic
from ifl_hybrid.data import expand_paths, load_trajectory
from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.metrics import error_report
from ifl_hybrid.prior.design import KINDS as IDENTIFICATION_KINDS
from ifl_hybrid.prior.identified import IdentifiedPrior, fit_identified_prior
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm, RobotSpec
from ifl_hybrid.torque_model import TorqueModel


def analytic_models(arm: Arm, fit_on: Sequence[Trajectory] = (), fit_options: dict[str, Any] | None = None
                    ) -> list[TorqueModel]:
    """prior, prior+spring (Baxter registry arms), and with fit data identified and identified-rbd, fitted
    with ``fit_options`` (``PriorConfig.fit_options``: weighting, ridge by CV, guard; None: plain)."""
    models: list[TorqueModel] = [RigidBodyPrior(arm, None, "prior")]
    if arm.has_s1_spring:
        models.append(RigidBodyPrior(arm, S1Spring(), "prior+spring"))
    for kind in IDENTIFICATION_KINDS if fit_on else ():
        models.append(fit_identified_prior(arm, fit_on, kind=kind, spring=arm.has_s1_spring, **(fit_options or {})))
    return models


def evaluate_models(arm: Arm, models: Sequence[TorqueModel], trajectories: Sequence[Trajectory]) -> dict[str, Any]:
    """Each model's error report over all trajectories pooled."""
    targets = []
    preds: dict[str, list[np.ndarray]] = {m.name: [] for m in models}
    for traj in trajectories:
        cols = trajectory_columns(arm, traj)
        t = traj.with_accelerations()
        assert t.ddq is not None
        q, dq, ddq = t.q[:, cols], t.dq[:, cols], t.ddq[:, cols]
        targets.append(t.tau[:, cols])
        for m in models:
            preds[m.name].append(m.torque(q, dq, ddq))
    target = np.concatenate(targets)
    names = list(arm.short_joint_names)
    return {name: error_report(target, np.concatenate(p), names) for name, p in preds.items()}


def format_joint_table(reports: dict[str, Any]) -> str:
    """Rows: joints, then the mean / pooled row; columns: MAE, RMSE, r^2 of each model."""
    models = list(reports)
    joints = list(reports[models[0]]["mae"])
    head = ["joint"] + [f"{m} {k}" for m in models for k in ("MAE", "RMSE", "r2")]
    rows = [[j] + [f"{reports[m][k][j]:.3f}" for m in models for k in ("mae", "rmse", "r2")] for j in joints]
    rows.append(["mean/pooled"] + [
        v for m in models for v in (f"{reports[m]['mean_mae']:.3f}",
                                    f"{np.mean(list(reports[m]['rmse'].values())):.3f}",
                                    f"{reports[m]['r2_pooled']:.3f}")
    ])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    fmt = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
           for r in [head, *rows]]
    fmt.insert(1, "-" * len(fmt[0]))
    return "\n".join(fmt) + "\n(torques in N m; r2 per joint, and the paper's pooled r2 (eq. 6) on the last row)"


def plot_mae_bars(reports: dict[str, Any], path: Path, title: str) -> Path:
    """Bar chart of MAE per joint for each model, written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(reports)
    joints = list(reports[models[0]]["mae"])
    x = np.arange(len(joints))
    w = 0.8 / len(models)
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=120)
    for i, m in enumerate(models):
        ax.bar(x + (i - (len(models) - 1) / 2) * w, [reports[m]["mae"][j] for j in joints], w,
               label=f"{m} (mean {reports[m]['mean_mae']:.2f})")
    ax.set_xticks(x, joints)
    ax.set_ylabel("MAE [N m]")
    ax.set_yscale("log")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)
    return path


def run_baseline(
    spec: RobotSpec,
    files: Sequence[str | Path],
    fit_on: Sequence[str | Path] = (),
    rate_hz: float | None = None,
    downsample: int = 1,
    fit_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Load the arm and files, evaluate the analytic models (identified ones fitted on ``fit_on`` with
    ``fit_options``); returns the JSON-ready result."""
    arm = spec.load()
    paths = expand_paths(files)
    trajs = [load_trajectory(p, rate_hz=rate_hz, downsample=downsample) for p in paths]
    fit_paths = expand_paths(fit_on) if fit_on else []
    fit = [load_trajectory(p, rate_hz=rate_hz, downsample=downsample) for p in fit_paths]
    models = analytic_models(arm, fit, fit_options)
    reports = evaluate_models(arm, models, trajs)
    result: dict[str, Any] = {
        "models": reports,
        "robot": spec.as_dict() | {"arm": arm.name, "urdf_path": str(arm.urdf_path)},
        "files": [str(p) for p in paths],
        "fit_on": [str(p) for p in fit_paths],
        "rate_hz": sorted({t.rate_hz for t in trajs}),
        "downsample": downsample,
        "samples": int(sum(len(t) for t in trajs)),
        "provenance": run_metadata(),
    }
    for m in models:
        if isinstance(m, IdentifiedPrior):
            result[f"{m.name.replace('-', '_')}_parameters"] = m.parameters()
    return result
