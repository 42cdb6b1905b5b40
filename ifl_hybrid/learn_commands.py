"""``ifl-hybrid train`` (centralised training) and ``ifl-hybrid evaluate`` (a checkpoint on files).

    ifl-hybrid train --data DIR_OR_FILES... --model brnn|hybrid --epochs N --seed S --out RUN
    ifl-hybrid evaluate RUN FILES... [--out FILE.json]

``train`` prepares the files (model rate, prior for the hybrid), holds out one
contiguous validation block per trajectory (drawn from the seed), trains with the
one local training loop, and writes the checkpoint folder RUN with the validation
figures (the hybrid's own prior on the same windows beside them). ``evaluate``
prints the per-joint table for every window centre of the files and, with
``--out``, writes ``{"models": {NAME: report}, "files": [...], ...}``: the same shape
as ``ifl-hybrid baseline --out``, so the two compare directly (the baseline scores
every sample; evaluate the window centres, 12 samples fewer at each file end).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ifl_hybrid.baseline import RobotSpec, format_joint_table
from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.data import expand_paths
from ifl_hybrid.data.windows import WindowConfig, make_windows, prepare_files, split_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.hybrid import MODEL_KINDS, ModelConfig, build_model
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.provenance import run_metadata, write_json_atomic
from ifl_hybrid.training import TrainConfig, evaluate, prior_report, resolve_device, train_local


def _robot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="baxter", help="registry robot name (default baxter)")
    p.add_argument("--side", default="left", help="arm side for two-armed robots (default left)")
    p.add_argument("--urdf", help="any arm: URDF path (then --joints and --tip)")
    p.add_argument("--joints", help="comma-separated chain joint names, base to tip (with --urdf)")
    p.add_argument("--tip", help="end-effector frame (with --urdf)")


def _robot_spec(args: argparse.Namespace) -> RobotSpec:
    if args.urdf:
        if not (args.joints and args.tip):
            raise ConfigError("--urdf needs --joints j1,...,jn and --tip FRAME")
        return RobotSpec(None, None, args.urdf, tuple(j.strip() for j in args.joints.split(",")), args.tip)
    return RobotSpec(args.robot, args.side)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    t = sub.add_parser("train", help="centralised training of the BRNN or the hybrid model",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    t.add_argument("--data", nargs="+", required=True, metavar="DIR_OR_FILE", help="training trajectory files/folders")
    t.add_argument("--model", choices=MODEL_KINDS, default="hybrid", help="model kind (default hybrid)")
    t.add_argument("--epochs", type=int, default=50, help="passes over the training windows (default 50)")
    t.add_argument("--seed", type=int, default=0, help="seed of weights, shuffling and validation blocks")
    t.add_argument("--out", type=Path, required=True, help="checkpoint folder to write")
    t.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    t.add_argument("--batch-size", type=int, default=1024, help="windows per batch (default 1024)")
    t.add_argument("--window", type=int, default=25, help="samples per window, odd (default 25)")
    t.add_argument("--stride", type=int, default=1, help="training window stride in samples (default 1)")
    t.add_argument("--val-fraction", type=float, default=0.2, help="validation block per trajectory (default 0.2)")
    t.add_argument("--rate", type=float, default=100.0, help="model rate in Hz; faster files are downsampled")
    t.add_argument("--file-rate", type=float, default=None, help="rate of the files in Hz, when not recorded")
    t.add_argument("--prior-feature", action="store_true", help="hybrid: the prior torque as extra inputs")
    t.add_argument("--no-spring", action="store_true", help="hybrid: prior without Baxter's s1 spring")
    t.add_argument("--prior-no-accel", action="store_true",
                   help="hybrid: prior without its inertial term M(q) ddq (gravity, Coriolis, spring only)")
    t.add_argument("--residual-fraction", type=float, default=0.2,
                   help="hybrid: residual scale as a fraction of the torque limits (default 0.2)")
    t.add_argument("--device", default="auto", help="auto | cpu | cuda[:k] (default auto)")
    t.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="torch CPU threads (default: all)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    _robot_args(t)
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="per-joint error of a checkpoint on trajectory files",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("run", type=Path, help="checkpoint folder (from ifl-hybrid train)")
    e.add_argument("files", nargs="+", metavar="FILE_OR_DIR", help="trajectory files or folders")
    e.add_argument("--out", type=Path, help="write the figures as JSON")
    e.add_argument("--name", help="model name in the table and JSON (default: the model kind)")
    e.add_argument("--file-rate", type=float, default=None, help="rate of the files in Hz, when not recorded")
    e.add_argument("--device", default="auto", help="auto | cpu | cuda[:k] (default auto)")
    e.set_defaults(func=_evaluate)


def train_on_files(spec: RobotSpec, paths: list[Path], wcfg: WindowConfig, mcfg: ModelConfig, tcfg: TrainConfig,
                   residual_fraction: float = 0.2, file_rate: float | None = None, progress: bool = True,
                   validate: bool = True) -> tuple[Any, Any, Any, Any]:
    """Centralised training on trajectory files: prepare them (model rate, the prior for the hybrid),
    hold out one validation block per trajectory (from the seed), ``train_local`` (reporting the
    validation MAE per epoch when ``validate``).

    Returns (arm, model, split, TrainResult); ``ifl-hybrid train`` and the studies' centralised runs.
    """
    arm = spec.load()
    model = build_model(mcfg, paper_scaling(arm, residual_fraction), seed=tcfg.seed)
    trajs = prepare_files(paths, arm, wcfg.rate_hz, model.make_prior(arm), file_rate)
    for path, traj in zip(paths, trajs, strict=True):  # files at other rates than the model's: say so
        if traj.resampling:
            print(f"{path}: {traj.resampling}")
    split = split_windows(trajs, wcfg, seed=tcfg.seed)
    if progress:
        print(f"{arm.name}: {len(paths)} file(s), {len(split.train)} training and {len(split.val)} validation "
              f"windows at {wcfg.rate_hz:g} Hz; model {mcfg.kind}, device {resolve_device(tcfg.device)}")
    val = split.val if validate and len(split.val) else None
    result = train_local(model, split.train, tcfg, val=val, progress=progress)
    return arm, model, split, result


def _train(args: argparse.Namespace) -> int:
    spec = _robot_spec(args)
    wcfg = WindowConfig(args.window, args.stride, args.rate, args.val_fraction)
    mcfg = ModelConfig(args.model, window=args.window, prior_feature=args.prior_feature, spring=not args.no_spring,
                       prior_accel=not args.prior_no_accel)
    tcfg = TrainConfig(args.epochs, args.lr, args.batch_size, args.seed, device=args.device, threads=args.threads)
    paths = expand_paths(args.data)
    arm, model, split, result = train_on_files(spec, paths, wcfg, mcfg, tcfg, args.residual_fraction, args.file_rate,
                                               progress=not args.no_progress)
    reports: dict[str, Any] = {}
    if len(split.val):
        reports[args.model] = evaluate(model, split.val)
        prior = model.make_prior(arm)
        if split.val.prior is not None and prior is not None:
            reports[prior.name] = prior_report(split.val, arm.short_joint_names)
    metrics = {"train": result.to_dict(), "validation": {"models": reports, "blocks": split.blocks}}
    out = save_checkpoint(args.out, model, robot=spec, window=wcfg, training=tcfg.to_dict(), metrics=metrics,
                          data={"files": [str(p) for p in paths], "file_rate_hz": args.file_rate})
    print(f"{result.window_passes} window passes in {result.seconds:.1f} s ({result.windows_per_s:,.0f} windows/s)")
    if reports:
        print("validation blocks:")
        print(format_joint_table(reports))
    print(f"wrote {out}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    ckpt = load_checkpoint(args.run)
    arm = ckpt.load_arm()
    model = ckpt.model.to(resolve_device(args.device))
    paths = expand_paths(args.files)
    prior = model.make_prior(arm)
    trajs = prepare_files(paths, arm, ckpt.window.rate_hz, prior, args.file_rate)
    ws = make_windows(trajs, ckpt.window.length, 1)
    name = args.name or model.kind
    reports: dict[str, Any] = {name: evaluate(model, ws, arm.short_joint_names)}
    if ws.prior is not None and prior is not None:
        reports[prior.name] = prior_report(ws, arm.short_joint_names)
    result = {
        "models": reports,
        "files": [str(p) for p in paths],
        "checkpoint": str(args.run),
        "robot": ckpt.robot.as_dict() | {"arm": arm.name, "urdf_path": str(arm.urdf_path)},
        "rate_hz": ckpt.window.rate_hz,
        "samples": len(ws),
        "provenance": run_metadata(),
        "checkpoint_provenance": ckpt.provenance,
    }
    print(f"{args.run} ({model.kind}) on {len(paths)} file(s), {len(ws)} window centres at {ckpt.window.rate_hz:g} Hz")
    print(format_joint_table(reports))
    if args.out:
        print(f"wrote {write_json_atomic(args.out, result)}")
    return 0
