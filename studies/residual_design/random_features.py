"""A candidate measured and not taken: the linear stage widened by random cos features.

The linear stage (models/linear_stage.py) is solved from summed statistics, so a federation fits it
exactly as a centralised run would; if a wider stage learned what the federated network cannot, the
federated gap would close. Here the stage's features Phi (197 for Baxter's 7 joints and 25-sample
windows) are extended by P features cos(Z A + b), Z the stage's features (less the bias) standardised
with the training files' mean and deviation, A Gaussian with scale s / sqrt(196), b uniform in
[-pi, pi) (``--seed``). Two measurements per mode (each leave-files-out fold of the training files,
then the test files, which choose nothing):

- ``ridge``: the prior plus a ridge on [Phi, cos(Z A + b)] alone, per joint, its ridge chosen by
  leave-one-file-out MAE on the training files (plain least squares), against the same ridge on Phi;
- ``hybrid`` (``--hybrid``): ``train``'s defaults with one network (model.ensemble = 1), the stage's
  feature function replaced in this process by the widened one, so the stage (with its Huber passes and
  ridge cross-validation) and then the network are fitted on top of it.

    PYTHONPATH=$PWD python studies/residual_design/random_features.py --scales 0.5,1,2 \
        --out studies/residual_design/results-randomfeatures/ridge.json
    PYTHONPATH=$PWD python studies/residual_design/random_features.py --scales 1 --hybrid \
        --out studies/residual_design/results-randomfeatures/hybrid.json

Writes OUT (JSON: per mode, scale and measurement the held-out MAE per joint and mean; provenance)
atomically after each mode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from real_sets import DATA_ROOT, SETS, cv_splits, training_files

import ifl_hybrid.models.hybrid as hybrid_module
import ifl_hybrid.models.linear_stage as stage_module
from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.centralised import train_on_files
from ifl_hybrid.config import TRAIN_DEFAULTS, RunConfig
from ifl_hybrid.data.windows import WindowSet, file_windows
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.training import evaluate

GRID = np.logspace(-6, 1, 15)
"""Ridges (per sample, on standardised columns) the plain ridge chooses from, per joint."""
STAGE_FEATURES = stage_module.stage_features
N_STAGE_FEATURES = stage_module.n_stage_features


def defaults(epochs: int | None = None) -> RunConfig:
    """``train``'s defaults with one network (and ``epochs``: 0 for the prior and the stage alone)."""
    tables = json.loads(json.dumps(TRAIN_DEFAULTS))
    tables["model"] = {"ensemble": 1}
    if epochs is not None:
        tables["train"]["epochs"] = epochs
    return RunConfig.from_mapping(tables, "random-features", legacy="refuse")


def features(ws: WindowSet, cfg: RunConfig) -> np.ndarray:
    """The stage's own features Phi (N, p) of the windows of ``ws``."""
    return STAGE_FEATURES(ws.q, ws.dq, ws.prior, ws.centres, cfg.data.window, cfg.model.stage_angles)


class RandomFeatures:
    """cos(Z A + b) of the standardised stage features (the bias column left out)."""

    def __init__(self, phi: np.ndarray, count: int, scale: float, seed: int) -> None:
        x = phi[:, :-1]
        rng = np.random.default_rng(seed)
        self.mean, self.std = x.mean(0), x.std(0) + 1e-9
        self.a = rng.normal(size=(x.shape[1], count)) * scale / np.sqrt(x.shape[1])
        self.b = rng.uniform(-np.pi, np.pi, count)
        self.count = count

    def widen(self, phi: np.ndarray) -> np.ndarray:
        """[Phi, cos(Z A + b)], shape (N, p + count)."""
        z = (phi[:, :-1] - self.mean) / self.std
        return np.concatenate([phi, np.cos(z @ self.a + self.b)], 1)

    def install(self) -> None:
        """Replace the stage's feature function (and its count) in this process by the widened one."""
        def widened(q, dq, prior, centres, window, angles="linear"):  # type: ignore[no-untyped-def]
            return self.widen(STAGE_FEATURES(q, dq, prior, centres, window, angles))
        stage_module.stage_features = widened
        stage_module.n_stage_features = hybrid_module.n_stage_features = (  # type: ignore[assignment]
            lambda n, window, angles="linear": N_STAGE_FEATURES(n, window, angles) + self.count)


def uninstall() -> None:
    stage_module.stage_features = STAGE_FEATURES
    stage_module.n_stage_features = hybrid_module.n_stage_features = N_STAGE_FEATURES


def ridge_mae(train: list[np.ndarray], targets: list[np.ndarray], held: np.ndarray, held_target: np.ndarray
              ) -> dict[str, Any]:
    """Per joint ridge on the columns of ``train`` (one array per file), its ridge by leave-one-file-out MAE;
    the held-out MAE per joint."""
    scale = np.concatenate(train).std(0)
    scale[scale < 1e-9] = 1.0
    scaled = [p / scale for p in train]
    grams, moments = [p.T @ p for p in scaled], [p.T @ r for p, r in zip(scaled, targets, strict=True)]
    counts = [len(r) for r in targets]
    g, h, n = sum(grams), sum(moments), sum(counts)
    eye = np.eye(g.shape[0])
    err = np.zeros((len(GRID), held_target.shape[1]))
    for i, (p, r) in enumerate(zip(scaled, targets, strict=True)):
        for k, lam in enumerate(GRID):
            w = np.linalg.solve(g - grams[i] + lam * (n - counts[i]) * eye, h - moments[i])
            err[k] += np.abs(r - p @ w).sum(0)
    best = err.argmin(0)
    w = np.stack([np.linalg.solve(g + GRID[best[j]] * n * eye, h[:, j]) for j in range(len(best))], 1)
    mae = np.abs(held_target - (held / scale) @ w).mean(0)
    return {"mean_mae": float(mae.mean()), "per_joint_mae": mae.tolist(), "ridges": GRID[best].tolist()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--set", default="valencia")
    p.add_argument("--count", type=int, default=1000, help="random features P")
    p.add_argument("--scales", default="1", help="s, comma-separated")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hybrid", action="store_true", help="train's defaults (one network) on the widened stage")
    p.add_argument("--modes", default="", help="cv-foldK and/or test, comma-separated (default: all)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(1)
    done: dict[str, Any] = json.loads(args.out.read_text()) if args.out.is_file() else {}
    done["provenance"] = run_metadata()
    files = training_files(args.set)
    test = [DATA_ROOT / SETS[args.set][0] / f for f in SETS[args.set][2]]
    modes = [(f"cv-fold{k}", tr, held) for k, (tr, held) in enumerate(cv_splits(args.set))] + [("test", files, test)]
    for mode, train, held in modes:
        if args.modes and mode not in args.modes.split(","):
            continue
        uninstall()
        cfg = defaults(epochs=0)
        base = train_on_files(cfg, train, progress=False)  # the identified prior and the default stage
        prior = base.model.reference_prior(base.arm)
        per_file = [file_windows([f], base.arm, cfg.data, prior) for f in train]
        held_ws = file_windows(held, base.arm, cfg.data, prior)
        phi = [features(w, cfg) for w in per_file]
        targets = [w.target() - w.prior[w.centres] for w in per_file]
        held_phi, held_target = features(held_ws, cfg), held_ws.target() - held_ws.prior[held_ws.centres]
        entry: dict[str, Any] = {"prior": float(np.abs(held_target).mean()),
                                 "default_stage": evaluate(base.model, held_ws)["mean_mae"],
                                 "ridge_stage_features": ridge_mae(phi, targets, held_phi, held_target)}
        for s in (float(x) for x in args.scales.split(",")):
            rf = RandomFeatures(np.concatenate(phi), args.count, s, args.seed)
            res: dict[str, Any] = {"ridge": ridge_mae([rf.widen(x) for x in phi], targets, rf.widen(held_phi),
                                                      held_target)}
            if args.hybrid:
                rf.install()
                run = train_on_files(defaults(), train, progress=False)
                ws = file_windows(held, run.arm, cfg.data, run.model.reference_prior(run.arm))
                res["hybrid"] = evaluate(run.model, ws) | {"best_epoch": run.result.best_epoch,
                                                           "epochs": run.result.epochs}
                uninstall()
            entry[f"s{s:g}"] = res
            print(f"{args.set}/{mode} P={args.count} s={s:g}: ridge {res['ridge']['mean_mae']:.4f} (stage features "
                  f"{entry['ridge_stage_features']['mean_mae']:.4f}, default stage {entry['default_stage']:.4f})"
                  + (f", hybrid {res['hybrid']['mean_mae']:.4f} (best epoch {res['hybrid']['best_epoch']})"
                     if args.hybrid else ""), flush=True)
        done[f"{args.set}/{mode}"] = entry
        write_json_atomic(args.out, done)
    return 0


if __name__ == "__main__":
    sys.exit(main())
