"""``ifl-hybrid track``: how well the simulated as-built arm tracks a motion with a model as feedforward.

    ifl-hybrid track --model RUN|prior|pd|plant [RUN ...] --motion square|circle|FILE
                     --workspace FIRST,SECOND --arm left|right [--compare] [--out DIR]
    ifl-hybrid track ... --urdf ARM.urdf --joints j1,...,jn --tip FRAME     (any arm: rigid joints)

Models: a checkpoint folder RUN (``ifl-hybrid train``: pure BRNN or hybrid), ``prior``
(RNEA on the nominal URDF + s1 spring), ``pd`` (no model at all, gravity included), ``plant``
(the plant's own inverse dynamics: the oracle, near-zero error). ``--compare`` runs pd,
prior and every given RUN (and the oracle as the last row) on the same motion, one table.
Motions: ``square``/``circle`` in the workspace ``FIRST,SECOND`` (the paper's naming: 15,70
is the centre (15, 70), label p15_t70), planned by the simulator's IK exactly as the dataset
generator does (same paths, the same seeded wrist roll), or a trajectory FILE whose q, dq
are the desired motion (ddq by the toolkit's Savitzky-Golay derivative).
With ``--out DIR``: results.json (per model figures), config.json (+ run metadata), tracking.png.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.cli.robot_flags import add_robot_flags, robot_spec_from_flags
from ifl_hybrid.control.experiment import BUILTIN, file_motion, plan_motion, track
from ifl_hybrid.control.rigid_casadi import rigid_pd_gains
from ifl_hybrid.control.tracking import PDGains, format_table, plot_tracking
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import RobotSpec, load_arm
from ifl_hybrid.sim.any_arm import arm_workspaces, asbuilt_arm_urdf
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.motions import MOTIONS
from ifl_hybrid.sim.plant import asbuilt_params
from ifl_hybrid.sim.rigid_plant import asbuilt_rigid_params
from ifl_hybrid.sim.workspaces import R_CENTRE, Workspace, check_side


def _vector(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise ConfigError(f"--{what} must be a number or {n} comma-separated numbers, got {text!r}") from None
    if len(v) == 1:
        v = v * n
    if len(v) != n:
        raise ConfigError(f"--{what} needs 1 or {n} values, got {len(v)}")
    return tuple(v)


def _workspace(text: str, side: str, r_c: float) -> Workspace:
    try:
        first, second = (float(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"--workspace must be FIRST,SECOND in degrees (e.g. 15,70), got {text!r}") from None
    return Workspace(first, second, side, r_c=r_c)


def _arm_workspace(text: str, robot: RobotSpec, r_c: float | None) -> Workspace:
    ws = _workspace(text, "left", 0.0)
    scaled = next((w for w in arm_workspaces(robot) if (w.first, w.second) == (ws.first, ws.second)), None)
    if scaled is None:
        scaled = replace(arm_workspaces(robot)[0], first=ws.first, second=ws.second)
    return scaled if r_c is None else replace(scaled, r_c=r_c)


def _track(args: argparse.Namespace) -> int:
    spec = robot_spec_from_flags(args)
    robot = spec if spec.urdf else None
    side = args.side or args.arm
    if robot is None:
        check_side(side)
    if not (args.settle >= 0 and args.duration > 0):
        raise ConfigError(f"--settle must be >= 0 s and --duration > 0 s, got {args.settle:g}, {args.duration:g}")
    nominal = load_arm("baxter", side=side) if robot is None else robot.load()
    if args.motion in MOTIONS:
        ws = (_workspace(args.workspace, side, R_CENTRE if args.distance is None else args.distance) if robot is None
              else _arm_workspace(args.workspace, robot, args.distance))
        motion, label = plan_motion(nominal, ws, args.motion, args.duration, args.seed), f"{args.motion}_{ws.label}"
    else:
        if not Path(args.motion).is_file():
            raise ConfigError(f"--motion {args.motion!r} is neither square, circle nor a trajectory file")
        motion, label = file_motion(args.motion, nominal), Path(args.motion).name.split(".")[0]
    d = PDGains.default() if robot is None else rigid_pd_gains(nominal, motion)
    gains = PDGains(*(_vector(getattr(args, k), nominal.n, k) if getattr(args, k) else getattr(d, k)
                      for k in ("kp", "kd", "dm")))
    models = list(args.model)
    if args.compare:
        models = ["pd", "prior"] + [m for m in models if m not in BUILTIN] + ["plant"]
    names = None
    if args.name:
        runs_given = [m for m in models if m not in BUILTIN]
        if len(args.name) != len(runs_given):
            raise ConfigError(f"--name gives {len(args.name)} name(s) for {len(runs_given)} run folder(s)")
        given = iter(args.name)
        names = [m if m in BUILTIN else next(given) for m in models]
    results, runs = track(side, motion, models, gains, args.dt * 1e-3, args.settle, names, robot)
    arm_label = f"{side} arm" if robot is None else nominal.name
    print(f"{label}, {arm_label}, {motion.duration:.2f} s at {1 / (args.dt * 1e-3):g} Hz "
          f"(+{args.settle:g} s settle):")
    print(format_table(results))
    if args.out:
        out = Path(args.out)
        plant = asbuilt_params(side).as_dict() if robot is None else asbuilt_rigid_params(nominal.n).as_dict()
        config = {"arm": side if robot is None else nominal.name, "robot": spec.as_dict(), "motion": args.motion,
                  "label": label, "workspace": args.workspace, "r_c_m": ws.r_c if args.motion in MOTIONS else None,
                  "duration_s": motion.duration, "models": models, "dt_s": args.dt * 1e-3,
                  "settle_s": args.settle, "gains": {"kp": gains.kp, "kd": gains.kd, "dm": gains.dm},
                  "seed": args.seed, "plant": plant,
                  "asbuilt_urdf": str(asbuilt_urdf_path(side) if robot is None else asbuilt_arm_urdf(nominal)),
                  "provenance": run_metadata()}
        write_json_atomic(out / "config.json", config)
        write_json_atomic(out / "results.json", {"label": label, "models": results, "provenance": run_metadata()})
        if not args.no_plot:
            plot_tracking(out / "tracking.png", nominal, motion, runs, f"{label}, {arm_label}")
        print(f"wrote {out}/results.json, config.json" + ("" if args.no_plot else ", tracking.png"))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``track`` subcommand to ``sub``."""
    p = sub.add_parser("track", help="tracking on the simulated as-built arm with a model as feedforward",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", nargs="+", default=["prior"], metavar="RUN|prior|pd|plant",
                   help="feedforward model(s): checkpoint folders or prior, pd, plant (default prior)")
    p.add_argument("--name", nargs="+", help="table names of the RUN folders, in order (default: their folder names)")
    p.add_argument("--motion", required=True, help="square, circle or a trajectory FILE")
    p.add_argument("--workspace", default="15,70", help="workspace FIRST,SECOND in degrees (default 15,70)")
    p.add_argument("--arm", default="left", help="Baxter's arm: left or right (default left; or --side)")
    p.add_argument("--compare", action="store_true", help="pd, prior, the given RUNs and the oracle in one table")
    p.add_argument("--out", help="folder for results.json, config.json and tracking.png")
    p.add_argument("--kp", help="Kp, N m/rad: one value or one per joint (default: the dataset controller's)")
    p.add_argument("--kd", help="Kd on link velocity, N m s/rad: one value or one per joint")
    p.add_argument("--dm", help="Dm on motor velocity, N m s/rad: one value or one per joint")
    p.add_argument("--dt", type=float, default=1.0, help="loop step in ms, <= 1 (default 1: 1 kHz)")
    p.add_argument("--duration", type=float, default=6.0, help="square/circle duration in s (default 6)")
    p.add_argument("--settle", type=float, default=1.0, help="hold at the start pose before the motion, s")
    p.add_argument("--distance", type=float, help="workspace centre distance r_c, m (default: paper 0.535 for "
                   "Baxter, scaled to the reach for a --urdf arm)")
    p.add_argument("--seed", type=int, default=0, help="seed of the wrist roll (the dataset's seed)")
    p.add_argument("--no-plot", action="store_true", help="no PNG")
    add_robot_flags(p)
    p.set_defaults(func=_track)


__all__ = ["register"]
