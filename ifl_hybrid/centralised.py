"""Centralised training on trajectory files: ``ifl-hybrid train`` and the studies' centralised runs.

``train_on_files(cfg, paths)``: load the files, fit the prior when it is an identified one (on
these training files only, with the run's ddq estimator), prepare them (model rate, the prior
torque for the hybrid), hold out one validation block per trajectory (from the run seed) and
run the one local training loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from ifl_hybrid.config import RunConfig
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.windows import Split, prepare_trajectory, split_windows, with_ddq
from ifl_hybrid.models.hybrid import BRNNModel, build_model
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.prior.choice import fit_prior
from ifl_hybrid.robot import Arm
from ifl_hybrid.training import TrainResult, resolve_device, train_local


class CentralRun(NamedTuple):
    """What ``train_on_files`` made: the arm, the trained model, its windows and the training record."""

    arm: Arm
    model: BRNNModel
    split: Split
    result: TrainResult


def train_on_files(cfg: RunConfig, paths: Sequence[str | Path], progress: bool = True,
                   validate: bool = True) -> CentralRun:
    """Train ``cfg``'s model on ``paths`` (validation MAE per epoch when ``validate``)."""
    arm = cfg.robot.load()
    trajs = [load_trajectory(p, rate_hz=cfg.data.file_rate_hz) for p in paths]
    fit: dict[str, Any] | None = None
    if cfg.prior.identified:
        trajs = [with_ddq(t, cfg.data.ddq) for t in trajs]
        fit = fit_prior(arm, cfg.prior, trajs)
    model = build_model(cfg.model, paper_scaling(arm, cfg.model.residual_fraction), seed=cfg.seed,
                        window=cfg.data.window, prior=cfg.prior, prior_fit=fit)
    prior = model.make_prior(arm)
    prepared = [prepare_trajectory(t, arm, cfg.data.rate_hz, prior, ddq=cfg.data.ddq) for t in trajs]
    for path, p in zip(paths, prepared, strict=True):  # files at other rates than the model's: say so
        if p.resampling:
            print(f"{path}: {p.resampling}")
    split = split_windows(prepared, cfg.data, seed=cfg.seed)
    if progress:
        print(f"{arm.name}: {len(paths)} file(s), {len(split.train)} training and {len(split.val)} validation "
              f"windows at {cfg.data.rate_hz:g} Hz; model {cfg.model.kind} on prior "
              f"{model.reference_prior(arm).name}, device {resolve_device(cfg.train.device)}")
    val = split.val if validate and len(split.val) else None
    result = train_local(model, split.train, cfg.train, val=val, progress=progress)
    return CentralRun(arm, model, split, result)
