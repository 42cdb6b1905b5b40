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
from pathlib import Path

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.baseline_report import format_joint_table, plot_mae_bars, run_baseline
from ifl_hybrid.cli.robot_flags import add_robot_flags, robot_spec_from_flags
from ifl_hybrid.config import DEFAULT_FIT_OPTIONS
from ifl_hybrid.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``baseline`` subcommand to ``sub``."""
    p = sub.add_parser("baseline", help="analytic prior vs measured torques, per joint",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE_OR_DIR", help="trajectory files or folders to evaluate")
    p.add_argument("--fit-on", nargs="+", default=[], metavar="FILE_OR_DIR",
                   help="training files for the identified priors (friction, bias, s1 spring; "
                        "and base inertial parameters)")
    p.add_argument("--rate", type=float, default=None, help="sampling rate of the files in Hz, when not recorded")
    p.add_argument("--downsample", type=int, default=1, help="keep every k-th row (5: 500 Hz -> 100 Hz)")
    p.add_argument("--out", type=Path, help="write the figures as JSON (and a PNG bar chart beside it)")
    add_robot_flags(p)
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    spec = robot_spec_from_flags(args)
    if args.downsample < 1:
        raise ConfigError(f"--downsample must be >= 1, got {args.downsample}")
    result = run_baseline(spec, args.files, args.fit_on, args.rate, args.downsample, fit_options=DEFAULT_FIT_OPTIONS)
    print(f"{result['robot']['arm']}: {len(result['files'])} file(s), {result['samples']} samples "
          f"at {', '.join(f'{r:g}' for r in result['rate_hz'])} Hz")
    print(format_joint_table(result["models"]))
    if args.out:
        out = write_json_atomic(args.out, result)
        png = plot_mae_bars(result["models"], out.with_suffix(".png"),
                            f"{result['robot']['arm']}: analytic prior MAE per joint ({len(result['files'])} files)")
        print(f"wrote {out} and {png}")
    return 0
