"""Centralised training on trajectory files: ``ifl-hybrid train`` and the studies' centralised runs.

``train_on_files(cfg, paths)``: load the files, fit the prior when it is an identified one (on
these training files only, with the run's ddq estimator), prepare them (model rate, the prior
torque for the hybrid), hold out one validation block per trajectory (from the run seed) and
run the one local training loop (with ``train.refit``, then a fresh model on every window for the
best validation epoch's count). With ``model.ensemble`` K > 1, K such runs (seeds seed .. seed + K - 1:
each its own initial weights and validation files) on the same prior, averaged into one model
(models/ensemble.py). ``train_checkpoint`` adds the validation figures and writes the
checkpoint folder (``ifl-hybrid train``); ``evaluate_checkpoint`` gives a checkpoint's per-joint
figures, beside its prior's, on trajectory files (``ifl-hybrid evaluate``).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.config import RunConfig
from ifl_hybrid.data import expand_paths, load_trajectory
from ifl_hybrid.data.windows import Split, WindowSet, file_windows, prepare_trajectory, split_windows, with_ddq
from ifl_hybrid.experiment_log import Tracking, report_metrics, start_run
from ifl_hybrid.models.ensemble import average_members
from ifl_hybrid.models.hybrid import BRNNModel, HybridModel, build_model
from ifl_hybrid.models.linear_stage import StageFit
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.prior.choice import fit_prior
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm
from ifl_hybrid.training import TrainResult, evaluate, prior_report, resolve_device, train_local


class CentralRun(NamedTuple):
    """What ``train_on_files`` made: the arm, the trained model, its windows and the training record."""

    arm: Arm
    model: BRNNModel
    split: Split
    result: TrainResult


def train_on_files(cfg: RunConfig, paths: Sequence[str | Path], progress: bool = True,
                   validate: bool = True, on_epoch: Callable[[dict[str, float]], None] | None = None,
                   score_files: Sequence[str | Path] = ()) -> CentralRun:
    """Train ``cfg``'s model on ``paths`` (validation MAE per epoch when ``validate``; ``on_epoch`` is
    called with each epoch's record, as ``train_local`` gives it).

    ``score_files``: other files the model is scored on after every epoch, their mean MAE (N m) in the
    epoch's record as ``score_mean_mae`` (a study's look at held-out files; it stops and chooses nothing)."""
    arm = cfg.robot.load()
    trajs = [load_trajectory(p, rate_hz=cfg.data.file_rate_hz) for p in paths]
    fit: dict[str, Any] | None = None
    if cfg.prior.identified:
        trajs = [with_ddq(t, cfg.data.ddq) for t in trajs]
        fit = fit_prior(arm, cfg.prior, trajs)
    k = cfg.model.ensemble
    members = [_member_config(cfg, i) for i in range(k)]   # k = 1: the run's own configuration
    models = [_fresh_model(m, arm, fit) for m in members]
    prior = models[0].make_prior(arm)
    prepared = [prepare_trajectory(t, arm, cfg.data.rate_hz, prior, ddq=cfg.data.ddq) for t in trajs]
    for path, p in zip(paths, prepared, strict=True):  # files at other rates than the model's: say so
        if p.resampling:
            print(f"{path}: {p.resampling}")
    scored = file_windows(score_files, arm, cfg.data, models[0].reference_prior(arm)) if score_files else None
    runs = []
    for i, (member, model) in enumerate(zip(members, models, strict=True)):
        if progress and k > 1:
            print(f"ensemble member {i + 1} of {k} (seed {member.seed})")
        runs.append(_train_member(member, arm, model, prepared, progress, validate,
                                  on_epoch if k == 1 else _member_epochs(on_epoch, i), scored))
    if k == 1:
        return runs[0]
    result = replace(runs[0].result, members=[_member_record(r, m.seed) for r, m in zip(runs, members, strict=True)])
    return CentralRun(arm, average_members([r.model for r in runs]), runs[0].split, result)


def _member_config(cfg: RunConfig, k: int) -> RunConfig:
    """Ensemble member k's configuration: one network (``model.ensemble = 1``), the run seed + k (a run of
    one network: member 0 is its own configuration)."""
    return replace(cfg, model=replace(cfg.model, ensemble=1), train=replace(cfg.train, seed=cfg.seed + k))


def _member_epochs(on_epoch: Callable[[dict[str, float]], None] | None, k: int
                   ) -> Callable[[dict[str, float]], None] | None:
    """Member k's epoch records as ``on_epoch`` gets them: every figure named ``member{k + 1}.KEY``."""
    if on_epoch is None:
        return None
    report = on_epoch

    def renamed(rec: dict[str, float]) -> None:
        report({"epoch": rec["epoch"], **{f"member{k + 1}.{key}": v for key, v in rec.items() if key != "epoch"}})
    return renamed


def _member_record(run: CentralRun, seed: int) -> dict[str, Any]:
    """What ``TrainResult.members`` keeps of one member's run."""
    r = run.result
    return {"seed": seed, "epochs": r.epochs, "best_epoch": r.best_epoch, "window_passes": r.window_passes,
            "seconds": r.seconds, "held_out_files": list(run.split.held_out), "validation": r.validation,
            "refit": r.refit}


def _train_member(cfg: RunConfig, arm: Arm, model: BRNNModel, prepared: Sequence[Any], progress: bool,
                  validate: bool, on_epoch: Callable[[dict[str, float]], None] | None,
                  scored: WindowSet | None) -> CentralRun:
    """One network's run on the prepared trajectories: its seed's validation split, the linear stage, the
    training loop with early stopping (and ``train.refit``)."""
    split = split_windows(prepared, cfg.data, seed=cfg.seed)
    if progress:
        print(f"{arm.name}: {len(prepared)} file(s), {len(split.train)} training and {len(split.val)} validation "
              f"windows at {cfg.data.rate_hz:g} Hz; model {cfg.model.kind} on prior "
              f"{model.reference_prior(arm).name}, device {resolve_device(cfg.train.device)}")
    stage = _fit_stage(cfg, model, split)
    if stage is not None and progress:
        cv = "" if np.isnan(stage.cv_rms).all() else f", leave-one-file-out {np.mean(stage.cv_rms):.4g}"
        print(f"linear stage: residual RMS {np.mean(stage.rms_before):.4g} -> {np.mean(stage.residual_scale):.4g} "
              f"N m on the training windows (joint mean{cv})")
    val = split.val if validate and len(split.val) else None
    if scored is not None:
        def scoring(rec: dict[str, float], report: Callable[[dict[str, float]], None] | None = on_epoch) -> None:
            rec["score_mean_mae"] = float(evaluate(model, scored)["mean_mae"])
            if report:
                report(rec)
        on_epoch = scoring
    result = train_local(model, split.train, cfg.train, val=val, progress=progress, on_epoch=on_epoch)
    if cfg.train.refit and val is not None and cfg.train.patience > 0:
        model = _refit(cfg, arm, model, prepared, result, progress)
    elif cfg.train.refit:
        warnings.warn("train.refit needs early stopping on validation data (train.patience > 0 and validation "
                      "windows): the model is the first fit's, not refitted", UserWarning, stacklevel=3)
    return CentralRun(arm, model, split, result)


def _fresh_model(cfg: RunConfig, arm: Arm, fit: dict[str, Any] | None) -> BRNNModel:
    """``cfg``'s model with its seed's initial weights, on the prior fitted as ``fit`` (None: none identified)."""
    return build_model(cfg.model, paper_scaling(arm, cfg.model.residual_fraction), seed=cfg.seed,
                       window=cfg.data.window, prior=cfg.prior, prior_fit=fit)


def _fit_stage(cfg: RunConfig, model: BRNNModel, split: Split) -> StageFit | None:
    """The hybrid's linear stage solved on ``split``'s training windows (None: no stage in ``cfg``'s model)."""
    if isinstance(model, HybridModel) and cfg.model.linear_stage:
        return model.fit_stage(split.train)
    return None


def _refit(cfg: RunConfig, arm: Arm, first: BRNNModel, prepared: Sequence[Any], result: TrainResult,
           progress: bool) -> BRNNModel:
    """``train.refit``: a fresh model like ``first`` (same seed and prior fit) trained on every window of
    ``prepared`` (the validation data included: no held-out block) for ``result.best_epoch`` epochs,
    without early stopping; its record goes to ``result.refit``."""
    every = split_windows(prepared, replace(cfg.data, validation="blocks", val_fraction=0.0), seed=cfg.seed)
    model = _fresh_model(cfg, arm, first.prior_fit)
    _fit_stage(cfg, model, every)
    refit = train_local(model, every.train, replace(cfg.train, epochs=result.best_epoch, patience=0), progress=progress)
    result.refit = {"epochs": refit.epochs, "train_windows": len(every.train), "window_passes": refit.window_passes,
                    "seconds": refit.seconds}
    if progress:
        print(f"refit: {refit.epochs} epochs (the best validation epoch) on all {len(every.train)} windows")
    return model


def train_checkpoint(cfg: RunConfig, paths: Sequence[str | Path], out: str | os.PathLike[str],
                     progress: bool = True, tracking: Tracking | None = None
                     ) -> tuple[CentralRun, dict[str, Any], Path]:
    """Train on ``paths``, evaluate on the validation blocks and write the checkpoint folder ``out``;
    returns the run, the validation reports (model and prior; empty without validation windows) and the folder.

    ``tracking``: an MLflow run named after ``out`` gets the config, each epoch's ``train_loss`` and
    ``val_mean_mae`` (N m), the final validation figures (``val.KEY``, ``val_prior.KEY``) and the
    checkpoint folder as artifacts (``ifl_hybrid.experiment_log``)."""
    with start_run(tracking, Path(out).name, kind="train", config=cfg,
                   tags={"ifl_hybrid.run_folder": Path(out).resolve()}) as tracked:
        run = train_on_files(cfg, paths, progress=progress, on_epoch=tracked.log_epoch)
        arm, model, split, result = run
        reports: dict[str, Any] = {}
        if result.members:
            # an ensemble has no held-out files of its own: each member's report on the files it was stopped on
            reports = {f"{cfg.model.kind} member {k + 1} (seed {m['seed']})": m["validation"]
                       for k, m in enumerate(result.members) if m["validation"]}
        elif len(split.val):
            # the loop's report of the weights it kept (with the refit: the first fit's, the model having
            # trained on the validation data too); evaluated here only when the loop made none (0 epochs)
            reports[cfg.model.kind] = result.validation or evaluate(model, split.val)
            if split.val.prior is not None:
                reports[model.reference_prior(arm).name] = prior_report(split.val, arm.short_joint_names)
        metrics = {"train": result.to_dict(), "validation": {"models": reports, "blocks": split.blocks,
                                                             "held_out_files": list(split.held_out)}}
        folder = save_checkpoint(out, model, config=cfg, metrics=metrics, inputs={"files": [str(p) for p in paths]})
        for i, report in enumerate(reports.values()):
            prefix = f"member{i + 1}.val" if result.members else "val" if i == 0 else "val_prior"
            tracked.log_metrics(report_metrics(report, prefix), step=result.epochs)
        tracked.log_artifacts([folder], under="checkpoint")
    return run, reports, folder


def evaluate_checkpoint(run: str | os.PathLike[str], files: Sequence[str | os.PathLike[str]], name: str | None = None,
                        file_rate_hz: float | None = None, device: str = "auto") -> tuple[dict[str, Any], str]:
    """A checkpoint's per-joint figures on the trajectory ``files`` or folders (stride-1 windows)
    beside its reference prior's, JSON-ready (``models``, ``files``, ``checkpoint``, ``robot``,
    ``rate_hz``, ``samples``, provenance); and the model kind."""
    ckpt = load_checkpoint(run)
    arm = ckpt.load_arm()
    model = ckpt.model.to(resolve_device(device))
    paths = expand_paths(files)
    prior = model.reference_prior(arm)
    data = replace(ckpt.data, file_rate_hz=file_rate_hz) if file_rate_hz else ckpt.data
    ws = file_windows(paths, arm, data, prior)
    reports: dict[str, Any] = {name or model.kind: evaluate(model, ws, arm.short_joint_names)}
    reports[prior.name] = prior_report(ws, arm.short_joint_names)
    result = {
        "models": reports,
        "files": [str(p) for p in paths],
        "checkpoint": str(run),
        "robot": ckpt.robot.as_dict() | {"arm": arm.name, "urdf_path": str(arm.urdf_path)},
        "rate_hz": ckpt.data.rate_hz,
        "samples": len(ws),
        "provenance": run_metadata(),
        "checkpoint_provenance": ckpt.provenance,
    }
    return result, model.kind
