"""``ifl-hybrid track``: how well the simulated as-built arm tracks a motion with a model as feedforward.

    ifl-hybrid track --model RUN|prior|pd|plant [RUN ...] --motion square|circle|FILE
                     --workspace FIRST,SECOND --arm left|right [--compare] [--out DIR]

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
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.checkpoint import load_checkpoint
from ifl_hybrid.control.casadi_model import CasadiModel, model_function, prior_function
from ifl_hybrid.control.plant_casadi import CasadiPlant
from ifl_hybrid.control.tracking import (
    Motion,
    PDGains,
    SampledMotion,
    TrackingLoop,
    format_table,
    oracle_feedforward,
    plot_tracking,
    tick_times,
    tracking_metrics,
    window_feedforward,
    zero_feedforward,
)
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.io import write_json_atomic
from ifl_hybrid.prior.rnea import RigidBodyPrior, trajectory_columns
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm, load_arm
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.ik import IKConfig, free_last_joint, joint_path, rest_posture, solve_point, track_paths, wrist_roll
from ifl_hybrid.sim.motions import MOTIONS, make_path
from ifl_hybrid.sim.plant import SEAPlant, asbuilt_params
from ifl_hybrid.sim.workspaces import PAPER_CENTRES, Workspace, check_side

BUILTIN = ("pd", "prior", "plant")


def plan_motion(arm: Arm, ws: Workspace, motion: str, duration_s: float = 6.0, seed: int = 0,
                ik: IKConfig | None = None, ik_rate_hz: float = 50.0) -> Motion:
    """A square or circle in workspace ``ws`` as a joint motion, planned as the dataset generator plans it
    (rest posture, differential IK, seeded wrist roll, spline); ConfigError when IK cannot follow it."""
    if motion not in ("square", "circle"):
        raise ConfigError(f"built-in tracking motions are square and circle, got {motion!r} (or give a FILE)")
    ik = ik or IKConfig()
    label = f"{motion} in workspace {ws.label} ({arm.name}, r_c {ws.r_c:g} m)"
    pair = (int(ws.first), int(ws.second))
    wi, mi = (PAPER_CENTRES.index(pair) if pair in PAPER_CENTRES else len(PAPER_CENTRES)), MOTIONS.index(motion)
    rest = rest_posture(arm, ws.centre, ws.r_w, cfg=ik)
    path = make_path(motion, ws.r_w, {"duration_s": duration_s}, ik_rate_hz, np.random.default_rng([seed, wi, mi, 0]))
    target = ws.to_base(path.p)
    q0, _ = solve_point(arm, target[:1], rest[None], ik, rest=rest[None])
    Q, E = track_paths(arm, [target], q0, rest[None], ik, fade=int(ik_rate_hz))
    q, err = Q[0], E[0]
    if err.max() > ik.tolerance:
        k = int(np.argmax(err))
        raise ConfigError(f"IK cannot follow the {label}: position error {err[k] * 1e3:.1f} mm at path time "
                          f"{path.t[k]:.2f} s (tolerance {ik.tolerance * 1e3:.1f} mm); the motion leaves the "
                          f"reachable workspace")
    if free_last_joint(arm):
        q = q.copy()
        q[:, -1] += wrist_roll(path.t, np.random.default_rng([seed, wi, mi, 1]))
    return joint_path(arm, path.t, q, ik, label=label)


def file_motion(path: str | Path, arm: Arm) -> Motion:
    """The q, dq of a trajectory file (either layout) as the desired motion, in the arm's joint order."""
    from ifl_hybrid.data import load_trajectory

    traj = load_trajectory(path).with_accelerations()
    cols = trajectory_columns(arm, traj)
    assert traj.ddq is not None
    return SampledMotion(np.arange(len(traj)) / traj.rate_hz, traj.q[:, cols], traj.dq[:, cols], traj.ddq[:, cols])


def load_model(run: str | Path, nominal: Arm) -> CasadiModel:
    """A checkpoint's CasADi form; ConfigError for a model of another arm or joint count."""
    ckpt = load_checkpoint(run)
    n = ckpt.model.scaling.n
    if n != nominal.n:
        raise ConfigError(f"{run}: the model is for {n} joints, the {nominal.name} arm has {nominal.n}")
    if ckpt.robot.urdf or (ckpt.robot.robot or "baxter") != "baxter":
        raise ConfigError(f"{run}: the model is for {ckpt.robot.urdf or ckpt.robot.robot}, not Baxter's arm")
    if ckpt.robot.side != nominal.side:
        raise ConfigError(f"{run}: the model was trained for the {ckpt.robot.side} arm; tracking runs the "
                          f"{nominal.side} arm (--arm {ckpt.robot.side} or a {nominal.side}-arm model)")
    ckpt.check_arm(nominal)
    m = ckpt.model.double()
    return model_function(m, m.reference_prior(nominal) if m.kind == "hybrid" else None, rate_hz=ckpt.data.rate_hz)


def run_names(specs: list[str]) -> list[str]:
    """Table names of the models: the built-ins as they are, a checkpoint folder by the shortest tail of
    its path (a trailing ``model`` folder left out) that tells it apart from the others given."""
    parts = {s: [p for p in Path(s).parts if p not in ("", "/")] for s in specs if s not in BUILTIN}
    for s, p in parts.items():
        if len(p) > 1 and p[-1] == "model":
            parts[s] = p[:-1]
    out = []
    for s in specs:
        if s in BUILTIN:
            out.append(s)
            continue
        p = parts[s]
        for k in range(1, len(p) + 1):
            tail = "/".join(p[-k:])
            if all(o == s or "/".join(q[-k:]) != tail for o, q in parts.items()):
                break
        out.append(tail)
    return out


def track(side: str, motion: Motion, models: list[str], gains: PDGains | None = None, dt: float = 1e-3,
          settle_s: float = 1.0, names: list[str] | None = None) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Run every model (``pd``, ``prior``, ``plant`` or a checkpoint folder) on ``motion``; returns the
    per-model metrics and the rollouts (for plots), keyed by ``names`` (default ``run_names(models)``:
    the run folders' names), in the order given."""
    check_side(side)
    nominal = load_arm("baxter", side=side)
    gains = gains or PDGains.default()
    gains.check(nominal.n)
    cplant = CasadiPlant(SEAPlant(nominal.with_urdf(asbuilt_urdf_path(side)), asbuilt_params(side)))
    loop = TrackingLoop(cplant, nominal.effort_max, dt)
    ticks = tick_times(motion.duration, dt, settle_s)
    labels = list(names) if names is not None else run_names(models)
    if len(labels) != len(models) or len(set(labels)) != len(labels):
        raise ConfigError(f"tracking needs one distinct name per model, got {labels} for {models}")
    resolved: dict[str, Any] = {}
    for spec, name in zip(models, labels, strict=True):
        resolved[name] = spec if spec in BUILTIN else load_model(spec, nominal)
    results, runs = {}, {}
    for name, m in resolved.items():
        if m == "pd":
            ff = zero_feedforward(motion, ticks, nominal.n)
        elif m == "plant":
            ff = oracle_feedforward(cplant, motion, ticks, dt)
        else:
            cm = prior_function(RigidBodyPrior(nominal, S1Spring())) if m == "prior" else m
            ff = window_feedforward(cm, motion, ticks, dt)
        runs[name] = loop.run(motion, ff, gains, ticks)
        results[name] = tracking_metrics(cplant.plant.arm, motion, runs[name], ff)
    return results, runs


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


def _track(args: argparse.Namespace) -> int:
    check_side(args.arm)
    if not (args.settle >= 0 and args.duration > 0):
        raise ConfigError(f"--settle must be >= 0 s and --duration > 0 s, got {args.settle:g}, {args.duration:g}")
    nominal = load_arm("baxter", side=args.arm)
    d = PDGains.default()
    gains = PDGains(*(_vector(getattr(args, k), nominal.n, k) if getattr(args, k) else getattr(d, k)
                      for k in ("kp", "kd", "dm")))
    if args.motion in MOTIONS:
        ws = _workspace(args.workspace, args.arm, args.distance)
        motion, label = plan_motion(nominal, ws, args.motion, args.duration, args.seed), f"{args.motion}_{ws.label}"
    else:
        if not Path(args.motion).is_file():
            raise ConfigError(f"--motion {args.motion!r} is neither square, circle nor a trajectory file")
        motion, label = file_motion(args.motion, nominal), Path(args.motion).name.split(".")[0]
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
    results, runs = track(args.arm, motion, models, gains, args.dt * 1e-3, args.settle, names)
    print(f"{label}, {args.arm} arm, {motion.duration:.2f} s at {1 / (args.dt * 1e-3):g} Hz "
          f"(+{args.settle:g} s settle):")
    print(format_table(results))
    if args.out:
        out = Path(args.out)
        config = {"arm": args.arm, "motion": args.motion, "label": label, "workspace": args.workspace,
                  "r_c_m": args.distance, "duration_s": motion.duration, "models": models, "dt_s": args.dt * 1e-3,
                  "settle_s": args.settle, "gains": {"kp": gains.kp, "kd": gains.kd, "dm": gains.dm},
                  "seed": args.seed, "plant": asbuilt_params(args.arm).as_dict(),
                  "asbuilt_urdf": str(asbuilt_urdf_path(args.arm)), "provenance": run_metadata()}
        write_json_atomic(out / "config.json", config)
        write_json_atomic(out / "results.json", {"label": label, "models": results, "provenance": run_metadata()})
        if not args.no_plot:
            plot_tracking(out / "tracking.png", nominal, motion, runs, f"{label}, {args.arm} arm")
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
    p.add_argument("--arm", default="left", help="left or right (default left)")
    p.add_argument("--compare", action="store_true", help="pd, prior, the given RUNs and the oracle in one table")
    p.add_argument("--out", help="folder for results.json, config.json and tracking.png")
    p.add_argument("--kp", help="Kp, N m/rad: one value or one per joint (default: the dataset controller's)")
    p.add_argument("--kd", help="Kd on link velocity, N m s/rad: one value or one per joint")
    p.add_argument("--dm", help="Dm on motor velocity, N m s/rad: one value or one per joint")
    p.add_argument("--dt", type=float, default=1.0, help="loop step in ms, <= 1 (default 1: 1 kHz)")
    p.add_argument("--duration", type=float, default=6.0, help="square/circle duration in s (default 6)")
    p.add_argument("--settle", type=float, default=1.0, help="hold at the start pose before the motion, s")
    p.add_argument("--distance", type=float, default=0.535, help="workspace centre distance r_c, m (paper 0.535)")
    p.add_argument("--seed", type=int, default=0, help="seed of the wrist roll (the dataset's seed)")
    p.add_argument("--no-plot", action="store_true", help="no PNG")
    p.set_defaults(func=_track)


__all__ = ["file_motion", "load_model", "plan_motion", "register", "run_names", "track"]
