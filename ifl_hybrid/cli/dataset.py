"""``ifl-hybrid dataset generate|describe``: the simulated datasets on the command line (Baxter, or any
rigid-joint URDF arm with ``--urdf PATH --joints j1,...,jn --tip FRAME``)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ifl_hybrid.cli.robot_flags import add_robot_flags, robot_spec_from_flags
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.sim.describe import describe_dataset
from ifl_hybrid.sim.generator import (
    PLANTS,
    PROFILES,
    RECORD_HZ,
    RIGID_RECORD_HZ,
    SimConfig,
    check_out,
    generate_dataset,
)
from ifl_hybrid.sim.workspaces import SIDES


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {value}")
    return value


def _generate(args: argparse.Namespace) -> int:
    if args.profile not in PROFILES:
        raise ConfigError(f"unknown profile {args.profile!r}; profiles: {', '.join(PROFILES)}")
    if args.side and args.arm and args.side != args.arm:
        raise ConfigError(f"--arm {args.arm} and --side {args.side} differ; give one of them")
    side = args.side or args.arm or "left"
    if side not in SIDES:
        raise ConfigError(f"unknown arm side {side!r}; sides: {', '.join(SIDES)}")
    if args.plant not in PLANTS:
        raise ConfigError(f"unknown plant variant --plant {args.plant!r}; plants: {', '.join(PLANTS)}")
    spec = robot_spec_from_flags(args)
    robot = spec if spec.urdf else None
    if robot is None:
        spec.load()  # an unknown --robot is refused before anything is written
    cfg = SimConfig(side=side, profile=args.profile, seed=args.seed, robot=robot, plant_variant=args.plant,
                    record_hz=args.record_hz or 0.0)
    what = (f"Baxter {side}-arm, {args.plant} plant" if robot is None else
            f"{robot.load().name} (rigid joints, {robot.urdf})")
    check_out(Path(args.out), args.force)
    print(f"generating the simulated {what} dataset, profile {args.profile}, seed {args.seed}, "
          f"{cfg.record_hz:g} Hz -> {args.out}", flush=True)
    t0 = time.perf_counter()
    manifest = generate_dataset(args.out, progress=not args.quiet, force=args.force, config=cfg)
    info = json.loads(manifest.read_text())
    print(f"{'file':<24} {'rows':>8} {'s':>7} {'rms mm':>7} {'max mm':>7} {'sat':>4}")
    for f in info["files"]:
        print(f"{f['file']:<24} {f['rows']:>8} {f['duration_s']:>7.1f} {f['rms_tracking_error_mm']:>7.2f} "
              f"{f['max_tracking_error_mm']:>7.2f} {sum(f['saturated_ticks']):>4}")
    print(f"{len(info['files'])} files, {info['samples']} samples at {info['rate_hz']:g} Hz "
          f"({info['samples'] / info['rate_hz']:.0f} s) in {time.perf_counter() - t0:.1f} s; manifest {manifest}")
    return 0


def _describe(args: argparse.Namespace) -> int:
    rows = describe_dataset(args.folder)

    def fmt(v: list[float] | None) -> str:
        return "-" if v is None else " ".join(f"{x:+.3f}" for x in v)

    print(f"{'file':<24} {'rows':>8} {'rate Hz':>8} {'s':>7}  {'cube min (m)':<21}  {'cube max (m)':<21}")
    for r in rows:
        print(f"{r['file']:<24} {r['rows']:>8} {r['rate_hz']:>8.1f} {r['duration_s']:>7.1f}  "
              f"{fmt(r['cube_min']):<21}  {fmt(r['cube_max']):<21}")
    total = sum(int(r["rows"]) for r in rows)
    print(f"{len(rows)} files, {total} rows")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``dataset`` with ``generate`` and ``describe``."""
    p = subparsers.add_parser("dataset", help="simulated datasets (paper protocol): Baxter or any URDF arm")
    sub = p.add_subparsers(dest="dataset_command", required=True, metavar="ACTION")
    g = sub.add_parser("generate", help="simulate one arm's dataset into a folder")
    g.add_argument("--arm", help="Baxter's arm side: left or right (default left; the same as --side)")
    g.add_argument("--profile", default="quick", help=f"dataset size: {' or '.join(PROFILES)} (default quick)")
    g.add_argument("--out", required=True, help="output folder (must be new or empty unless --force)")
    g.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (default 0)")
    g.add_argument("--plant", default="default",
                   help=f"plant variant: {' | '.join(PLANTS)} (default: the calibrated plant, docs/simulator.md)")
    g.add_argument("--record-hz", type=float, default=None,
                   help=f"record rate, Hz, a divisor of the 1 kHz controller rate (default {RECORD_HZ:g} for Baxter, "
                   f"{RIGID_RECORD_HZ:g} for a URDF arm)")
    g.add_argument("--force", action="store_true", help="overwrite a dataset already in --out")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    add_robot_flags(g)
    g.set_defaults(func=_generate)
    d = sub.add_parser("describe", help="rows, rate, duration and cube of each file of a dataset folder")
    d.add_argument("folder", help="dataset folder")
    d.set_defaults(func=_describe)
