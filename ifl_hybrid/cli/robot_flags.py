"""The one set of robot flags every command shares: ``--robot --side`` or ``--urdf --joints --tip``."""

from __future__ import annotations

import argparse
from dataclasses import fields
from typing import Any

from ifl_hybrid.robot import RobotSpec
from ifl_hybrid.settings import add_setting_flags


def add_robot_flags(p: argparse.ArgumentParser) -> None:
    """``--robot NAME --side SIDE`` (registry arm) or ``--urdf PATH --joints j1,...,jn --tip FRAME`` (any arm):
    the ``[robot]`` table's settings (``RobotSpec``)."""
    add_setting_flags(p, "robot", RobotSpec, RobotSpec())


def robot_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The robot flags that were given, as ``[robot]`` table keys."""
    return {f.name: getattr(args, f.name) for f in fields(RobotSpec) if getattr(args, f.name, None)}


def robot_spec_from_flags(args: argparse.Namespace) -> RobotSpec:
    """The RobotSpec of the flags (defaults: Baxter's left arm); ConfigError for --urdf without its chain."""
    return RobotSpec.from_dict(robot_flags(args))
