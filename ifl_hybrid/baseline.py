"""The analytic baseline: how far the rigid-body prior is from the measured torques.

``ifl-hybrid baseline --robot baxter --side left FILES... [--fit-on FILES...]``
evaluates, on every file together, the models ``prior`` (RNEA on the nominal
URDF), ``prior+spring`` (Baxter: plus the s1 gravity spring) and, with
``--fit-on``, the two identified priors fitted on those files by least squares:
``identified`` (per-joint friction and bias, the s1 spring's stiffness and offset,
on the nominal RNEA) and ``identified-rbd`` (the same plus the arm's base inertial
parameters, with a small ridge toward the nominal URDF's; docs/prior.md).
It prints a per-joint table of MAE, RMSE and r^2 (per joint, and the paper's
pooled r^2, eq. 6) and, with ``--out FILE.json``, writes the figures as
``{"models": {name: {"mae": {joint: v}, "rmse": ..., "r2": ..., "mean_mae": v,
"r2_pooled": v}}, "identified_parameters": {...}, "identified_rbd_parameters": {...},
...}`` (the fitted values and fit reports) with a bar chart ``FILE.png`` beside it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.data import expand_paths, load_trajectory
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.io import save_figure_atomic, write_json_atomic
from ifl_hybrid.metrics import error_report
from ifl_hybrid.prior.design import KINDS as IDENTIFICATION_KINDS
from ifl_hybrid.prior.identified import IdentifiedPrior, fit_identified_prior
from ifl_hybrid.prior.rnea import RigidBodyPrior, TorqueModel, trajectory_columns
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm, RobotSpec


def analytic_models(arm: Arm, fit_on: Sequence[Trajectory] = ()) -> list[TorqueModel]:
    """prior, prior+spring (Baxter registry arms), and with fit data identified and identified-rbd."""
    models: list[TorqueModel] = [RigidBodyPrior(arm, None, "prior")]
    if arm.has_s1_spring:
        models.append(RigidBodyPrior(arm, S1Spring(), "prior+spring"))
    for kind in IDENTIFICATION_KINDS if fit_on else ():
        models.append(fit_identified_prior(arm, fit_on, kind=kind, spring=arm.has_s1_spring))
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
) -> dict[str, Any]:
    """Load the arm and files, evaluate the analytic models; returns the JSON-ready result."""
    arm = spec.load()
    paths = expand_paths(files)
    trajs = [load_trajectory(p, rate_hz=rate_hz, downsample=downsample) for p in paths]
    fit_paths = expand_paths(fit_on) if fit_on else []
    fit = [load_trajectory(p, rate_hz=rate_hz, downsample=downsample) for p in fit_paths]
    models = analytic_models(arm, fit)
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


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``baseline`` subcommand to ``sub``."""
    p = sub.add_parser("baseline", help="analytic prior vs measured torques, per joint",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE_OR_DIR", help="trajectory files or folders to evaluate")
    p.add_argument("--robot", default="baxter", help="registry robot name (default baxter)")
    p.add_argument("--side", default="left", help="arm side for two-armed robots (default left)")
    p.add_argument("--urdf", help="any arm: URDF path (then --joints and --tip)")
    p.add_argument("--joints", help="comma-separated chain joint names, base to tip (with --urdf)")
    p.add_argument("--tip", help="end-effector frame (with --urdf)")
    p.add_argument("--fit-on", nargs="+", default=[], metavar="FILE_OR_DIR",
                   help="training files for the identified priors (friction, bias, s1 spring; "
                        "and base inertial parameters)")
    p.add_argument("--rate", type=float, default=None, help="sampling rate of the files in Hz, when not recorded")
    p.add_argument("--downsample", type=int, default=1, help="keep every k-th row (5: 500 Hz -> 100 Hz)")
    p.add_argument("--out", type=Path, help="write the figures as JSON (and a PNG bar chart beside it)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if args.urdf and not (args.joints and args.tip):
        raise ConfigError("--urdf needs --joints j1,...,jn and --tip FRAME")
    spec = (RobotSpec(None, None, args.urdf, tuple(j.strip() for j in args.joints.split(",")), args.tip)
            if args.urdf else RobotSpec(args.robot, args.side))
    if args.downsample < 1:
        raise ConfigError(f"--downsample must be >= 1, got {args.downsample}")
    result = run_baseline(spec, args.files, args.fit_on, args.rate, args.downsample)
    print(f"{result['robot']['arm']}: {len(result['files'])} file(s), {result['samples']} samples "
          f"at {', '.join(f'{r:g}' for r in result['rate_hz'])} Hz")
    print(format_joint_table(result["models"]))
    if args.out:
        out = write_json_atomic(args.out, result)
        png = plot_mae_bars(result["models"], out.with_suffix(".png"),
                            f"{result['robot']['arm']}: analytic prior MAE per joint ({len(result['files'])} files)")
        print(f"wrote {out} and {png}")
    return 0
