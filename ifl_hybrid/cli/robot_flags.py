"""The one set of robot flags every command shares: ``--robot --side`` or ``--urdf --joints --tip``."""

from __future__ import annotations

import argparse
from typing import Any

from ifl_hybrid.robot import RobotSpec


def add_robot_flags(p: argparse.ArgumentParser) -> None:
    """``--robot NAME --side SIDE`` (registry arm) or ``--urdf PATH --joints j1,...,jn --tip FRAME`` (any arm)."""
    g = p.add_argument_group("robot (the [robot] table)").add_argument
    g("--robot", help="registry robot name (default baxter)")
    g("--side", help="arm side for two-armed robots (default left)")
    g("--urdf", help="any arm: URDF path (then --joints and --tip)")
    g("--joints", help="comma-separated chain joint names, base to tip (with --urdf)")
    g("--tip", help="end-effector frame (with --urdf)")


def robot_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The robot flags that were given, as ``[robot]`` table keys."""
    return {k: getattr(args, k) for k in ("robot", "side", "urdf", "joints", "tip") if getattr(args, k, None)}


def robot_spec_from_flags(args: argparse.Namespace) -> RobotSpec:
    """The RobotSpec of the flags (defaults: Baxter's left arm); ConfigError for --urdf without its chain."""
    return RobotSpec.from_dict(robot_flags(args))
