"""Checkpoints: one folder per trained model, written atomically, rebuilt exactly.

A checkpoint folder holds:

- ``model.pt``: the model's state dict (torch.save);
- ``config.json``: format tag and the run config's tables: ``robot`` (registry name and
  side, or URDF path, joints and tip), ``data`` (window, stride, model rate, validation
  fraction, ddq estimator), ``prior`` (its config, and an identified prior's fitted
  parameters), ``model`` (kind, GRU width, ...), the ``scaling`` limits, ``train`` and
  (federated runs) ``federation``, and the ``inputs`` (files trained and tested on);
- ``provenance.json``: package version, git commit, Python, platform, time;
- ``metrics.json``: what training measured (history, validation figures).

Everything is written into a temporary folder beside ``<out>`` and renamed into place
(``atomic_io.atomic_path``; an older checkpoint there is moved aside, then deleted), so a crash
never leaves a folder that does not load. Loading rebuilds the model from the
config and loads the weights strictly (the prior rebuilt from its parameters);
``Checkpoint.check_arm`` refuses an arm whose joints or scaling differ from the model's,
or on which the identified prior was not fitted.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ifl_hybrid.atomic_io import atomic_path, json_default
from ifl_hybrid.data.windows import DataConfig
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models.hybrid import BRNNModel, ModelConfig, build_model
from ifl_hybrid.models.scaling import MinMaxScaling, paper_scaling
from ifl_hybrid.prior.choice import PriorConfig
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm, RobotSpec

FORMAT = "ifl_hybrid.checkpoint/2"
FORMATS = ("ifl_hybrid.checkpoint/1", FORMAT)
"""Formats this version reads: /1 (flat window and model tables, a nominal prior), /2 (the run config's tables)."""
FILES = ("model.pt", "config.json", "provenance.json", "metrics.json")


@dataclass
class Checkpoint:
    """A loaded checkpoint: the rebuilt model (with its prior) and what was saved beside it."""

    path: Path
    model: BRNNModel
    robot: RobotSpec
    data: DataConfig
    config: dict[str, Any]
    provenance: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)

    def load_arm(self) -> Arm:
        """The arm the model was trained for."""
        arm = self.robot.load()
        self.check_arm(arm)
        return arm

    def check_arm(self, arm: Arm) -> None:
        """Raise ConfigError when ``arm`` has other joints or other scaling limits than the model, or when
        the model's identified prior was fitted on another arm."""
        s = self.model.scaling
        if arm.n != s.n:
            raise ConfigError(f"{self.path}: the model is for {s.n} joints, arm {arm.name} has {arm.n}")
        s.check_same(paper_scaling(arm, s.residual_fraction), f"{self.path} vs arm {arm.name}")
        if self.model.prior_fit:
            try:
                self.model.reference_prior(arm)
            except ConfigError as exc:
                raise ConfigError(f"{self.path}: {exc}") from None


def save_checkpoint(out: str | os.PathLike[str], model: BRNNModel, *, config: Any = None,
                    robot: RobotSpec | None = None, data: DataConfig | None = None,
                    metrics: dict[str, Any] | None = None, inputs: dict[str, Any] | None = None) -> Path:
    """Write the checkpoint folder ``out`` (replacing an older one) through a temporary folder.

    ``config``: the run's ``config.RunConfig`` (its robot, data, train and federation tables are
    recorded; model and prior come from ``model``); or, without one, ``robot`` and ``data``.
    ``inputs``: the files trained and tested on.
    """
    final = Path(out)
    if final.exists() and not final.is_dir():
        raise ConfigError(f"{final}: exists and is not a checkpoint folder")
    if config is not None:
        robot, data = config.robot, config.data
    robot = robot if robot is not None else RobotSpec()
    data = data if data is not None else DataConfig(window=model.window)
    if data.window != model.window:
        raise ConfigError(f"{final}: the model reads {model.window}-sample windows, data.window is {data.window}")
    body = {
        "format": FORMAT,
        "robot": robot.as_dict(),
        "data": data.to_dict(),
        "prior": {"config": model.prior_config.to_dict(), "fit": model.prior_fit},
        "model": model.config.to_dict(),
        "scaling": model.scaling.to_dict(),
        "train": config.train.to_dict() if config is not None else {},
        "federation": config.federation.to_dict() if config is not None and config.federation else None,
        "inputs": inputs or {},
    }
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    with atomic_path(final) as tmp:  # a folder: the old checkpoint is moved aside, replaced, then deleted
        tmp.mkdir()
        torch.save(state, tmp / "model.pt")
        for name, obj in (("config.json", body), ("provenance.json", run_metadata()),
                          ("metrics.json", metrics or {})):
            (tmp / name).write_text(json.dumps(obj, indent=2, default=json_default) + "\n")
    return final


def _tables_v1(config: dict[str, Any]) -> dict[str, Any]:
    """A /1 checkpoint's config in the /2 tables (window table -> data; spring, prior_accel -> prior)."""
    m, w = dict(config["model"]), config["window"]
    prior = {"kind": "nominal" if m.pop("prior_accel", True) else "nominal-no-accel", "spring": m.pop("spring", True)}
    window = int(m.pop("window", w["length"]))
    data = {"window": window, "stride": int(w["stride"]), "rate_hz": float(w["rate_hz"]),
            "val_fraction": float(w["val_fraction"])}
    m.setdefault("residual_fraction", config["scaling"].get("residual_fraction", 0.2))
    return {**config, "model": m, "data": data, "prior": {"config": prior, "fit": None}}


def load_checkpoint(path: str | os.PathLike[str], map_location: str | torch.device = "cpu") -> Checkpoint:
    """Rebuild the model of a checkpoint folder exactly (raises DataFormatError/ConfigError naming the file).

    A federated run folder (RUN, with RUN/model inside) is read as its RUN/model."""
    root = Path(path)
    if not root.is_dir():
        raise DataFormatError(f"{root}: no such checkpoint folder")
    if ((not (root / "config.json").is_file() or not (root / "model.pt").is_file())
            and (root / "model" / "model.pt").is_file()):
        root = root / "model"
    for name in ("model.pt", "config.json"):
        if not (root / name).is_file():
            raise DataFormatError(f"{root}: not a checkpoint (no {name})")
    try:
        config = json.loads((root / "config.json").read_text())
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"{root / 'config.json'}: not valid JSON ({exc})") from exc
    if config.get("format") not in FORMATS:
        raise DataFormatError(f"{root / 'config.json'}: format {config.get('format')!r}, expected one of "
                              f"{', '.join(FORMATS)}")
    try:
        tables = _tables_v1(config) if config["format"] == FORMATS[0] else config
        mcfg = ModelConfig.from_dict(tables["model"])
        scaling = MinMaxScaling.from_dict(tables["scaling"])
        data = DataConfig.from_dict(tables["data"])
        robot = RobotSpec.from_dict(tables["robot"])
        prior = PriorConfig.from_dict(tables["prior"]["config"])
        fit = tables["prior"].get("fit")
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"{root / 'config.json'}: incomplete checkpoint config ({exc!r})") from exc
    except ConfigError as exc:
        raise DataFormatError(f"{root / 'config.json'}: {exc}") from exc
    model = build_model(mcfg, scaling, window=data.window, prior=prior, prior_fit=fit)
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

    return Checkpoint(root, model, robot, data, tables, opt("provenance.json"), opt("metrics.json"))
