"""Checkpoints: one folder per trained model, written atomically, rebuilt exactly.

A checkpoint folder holds:

- ``model.pt``: the model's state dict (torch.save);
- ``config.json``: format tag, model config (kind, GRU width, window), the scaling
  limits, the window config (model rate, stride, validation fraction), the robot
  (registry name and side, or URDF path, joints and tip), the prior options, the
  training config and the data files;
- ``provenance.json``: package version, git commit, Python, platform, time;
- ``metrics.json``: what training measured (history, validation figures).

Everything is written into ``<out>.tmp-<pid>`` and renamed into place, so a crash
never leaves a folder that does not load. Loading rebuilds the model from the
config and loads the weights strictly; ``Checkpoint.check_arm`` refuses an arm
whose joints or scaling differ from the model's.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ifl_hybrid.baseline import RobotSpec
from ifl_hybrid.data.windows import WindowConfig
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models.hybrid import BRNNModel, ModelConfig, build_model
from ifl_hybrid.models.scaling import MinMaxScaling, paper_scaling
from ifl_hybrid.provenance import json_default, run_metadata
from ifl_hybrid.robot import Arm

FORMAT = "ifl_hybrid.checkpoint/1"
FILES = ("model.pt", "config.json", "provenance.json", "metrics.json")


@dataclass
class Checkpoint:
    """A loaded checkpoint: the rebuilt model and what was saved beside it."""

    path: Path
    model: BRNNModel
    robot: RobotSpec
    window: WindowConfig
    config: dict[str, Any]
    provenance: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)

    def load_arm(self) -> Arm:
        """The arm the model was trained for."""
        arm = self.robot.load()
        self.check_arm(arm)
        return arm

    def check_arm(self, arm: Arm) -> None:
        """Raise ConfigError when ``arm`` has other joints or other scaling limits than the model."""
        s = self.model.scaling
        if arm.n != s.n:
            raise ConfigError(f"{self.path}: the model is for {s.n} joints, arm {arm.name} has {arm.n}")
        s.check_same(paper_scaling(arm, s.residual_fraction), f"{self.path} vs arm {arm.name}")


def _robot_from_dict(d: dict[str, Any]) -> RobotSpec:
    return RobotSpec(d.get("robot"), d.get("side"), d.get("urdf"),
                     tuple(d["joints"]) if d.get("joints") else None, d.get("tip"))


def save_checkpoint(out: str | os.PathLike[str], model: BRNNModel, *, robot: RobotSpec,
                    window: WindowConfig, training: dict[str, Any] | None = None,
                    metrics: dict[str, Any] | None = None, data: dict[str, Any] | None = None) -> Path:
    """Write the checkpoint folder ``out`` (replacing an older one) through a temporary folder."""
    final = Path(out)
    if final.exists() and not final.is_dir():
        raise ConfigError(f"{final}: exists and is not a checkpoint folder")
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f"{final.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    config = {
        "format": FORMAT,
        "model": model.config.to_dict(),
        "scaling": model.scaling.to_dict(),
        "window": {"length": window.length, "stride": window.stride, "rate_hz": window.rate_hz,
                   "val_fraction": window.val_fraction},
        "robot": robot.as_dict(),
        "prior": {"kind": "rigid-body RNEA, nominal URDF", "s1_spring": model.config.spring}
        if model.kind == "hybrid" else None,
        "training": training or {},
        "data": data or {},
    }
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    torch.save(state, tmp / "model.pt")
    for name, obj in (("config.json", config), ("provenance.json", run_metadata()), ("metrics.json", metrics or {})):
        (tmp / name).write_text(json.dumps(obj, indent=2, default=json_default) + "\n")
    old = None
    if final.exists():
        old = final.with_name(f"{final.name}.old-{os.getpid()}")
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return final


def load_checkpoint(path: str | os.PathLike[str], map_location: str | torch.device = "cpu") -> Checkpoint:
    """Rebuild the model of a checkpoint folder exactly (raises DataFormatError/ConfigError naming the file)."""
    root = Path(path)
    if not root.is_dir():
        raise DataFormatError(f"{root}: no such checkpoint folder")
    for name in ("model.pt", "config.json"):
        if not (root / name).is_file():
            raise DataFormatError(f"{root}: not a checkpoint (no {name})")
    try:
        config = json.loads((root / "config.json").read_text())
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"{root / 'config.json'}: not valid JSON ({exc})") from exc
    if config.get("format") != FORMAT:
        raise DataFormatError(f"{root / 'config.json'}: format {config.get('format')!r}, expected {FORMAT!r}")
    try:
        mcfg = ModelConfig.from_dict(config["model"])
        scaling = MinMaxScaling.from_dict(config["scaling"])
        w = config["window"]
        window = WindowConfig(int(w["length"]), int(w["stride"]), float(w["rate_hz"]), float(w["val_fraction"]))
        robot = _robot_from_dict(config["robot"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"{root / 'config.json'}: incomplete checkpoint config ({exc!r})") from exc
    model = build_model(mcfg, scaling)
    try:
        state = torch.load(root / "model.pt", map_location=map_location, weights_only=True)
        model.load_state_dict(state, strict=True)
    except (RuntimeError, OSError, EOFError) as exc:
        msg = str(exc).splitlines()[0]
        raise DataFormatError(f"{root / 'model.pt'}: weights do not fit the model in config.json ({msg})") from exc
    model.eval()

    def opt(name: str) -> dict[str, Any]:
        f = root / name
        return json.loads(f.read_text()) if f.is_file() else {}

    return Checkpoint(root, model, robot, window, config, opt("provenance.json"), opt("metrics.json"))
