"""The early-stopping patience chosen on the real sets' CV folds.

For each leave-files-out fold of studies/real_sets.py (training files only; the test files are never
read), the defaults of ``ifl-hybrid train`` are trained once with a long patience (``--patience``, 40)
and the fold's held-out files are scored after every epoch (``train_on_files``'s ``score_files``: they
stop and choose nothing). A training trajectory does not depend on the patience (the patience only
says when to stop it), so this one run gives, for every smaller patience p, the epoch the defaults would
keep (the best validation epoch before p epochs without a better one) and its held-out MAE; a second
run with 0 epochs gives epoch 0 (the prior and the linear stage: its validation MAE, which a stop
compares against, and its held-out MAE).

    PYTHONPATH=$PWD python studies/residual_design/patience_choice.py --sets valencia,polydoros \\
        --out studies/residual_design/results-patience/patience_choice.json
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from real_sets import cv_splits

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.centralised import train_on_files
from ifl_hybrid.config import TRAIN_DEFAULTS, RunConfig
from ifl_hybrid.data.windows import file_windows
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.training import evaluate

CANDIDATES = (5, 10, 15, 20, 30, 40)


def kept_epoch(val: list[float], patience: int) -> int:
    """The epoch early stopping with ``patience`` keeps, from the validation MAE of epochs 0, 1, ...
    (``training.train_local``'s rule: stop after ``patience`` epochs without a lower one)."""
    best, kept = val[0], 0
    for epoch, v in enumerate(val[1:], 1):
        if v < best:
            best, kept = v, epoch
        elif epoch - kept >= patience:
            break
    return kept


def fold_curves(train: list[Path], held_out: list[Path], patience: int) -> dict[str, Any]:
    """Validation and held-out MAE (N m) of the defaults at epochs 0..E, trained with ``patience``."""
    tables = json.loads(json.dumps(TRAIN_DEFAULTS))
    tables["train"]["patience"] = patience
    cfg = RunConfig.from_mapping(tables, "patience", legacy="refuse")
    long = train_on_files(cfg, train, progress=False, score_files=held_out)
    start = train_on_files(replace(cfg, train=replace(cfg.train, epochs=0)), train, progress=False)
    assert start.result.validation is not None
    zero_val = float(start.result.validation["mean_mae"])
    ws = file_windows(held_out, start.arm, cfg.data, start.model.reference_prior(start.arm))
    zero_held = float(evaluate(start.model, ws)["mean_mae"])
    history = long.result.history
    return {"val": [zero_val] + [h["val_mean_mae"] for h in history],
            "held_out": [zero_held] + [h["score_mean_mae"] for h in history],
            "best_epoch": long.result.best_epoch, "epochs": long.result.epochs,
            "train_files": [p.name for p in train], "held_out_files": [p.name for p in held_out]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sets", default="valencia,polydoros")
    p.add_argument("--patience", type=int, default=40, help="the long run's patience (the largest candidate)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(1)
    done: dict[str, Any] = json.loads(args.out.read_text()) if args.out.is_file() else {}
    done["provenance"] = run_metadata()
    for set_name in args.sets.split(","):
        splits = cv_splits(set_name)
        for k, (train, fold) in enumerate(splits):
            key = f"{set_name}/cv-fold{k}"
            if key not in done:
                done[key] = fold_curves(train, fold, args.patience)
                write_json_atomic(args.out, done)
            curves = done[key]
            kept = {c: kept_epoch(curves["val"], c) for c in CANDIDATES if c <= args.patience}
            print(key + ": " + ", ".join(f"patience {c}: epoch {e} {curves['held_out'][e]:.4f}"
                                         for c, e in kept.items()), flush=True)
        keys = [f"{set_name}/cv-fold{k}" for k in range(len(splits))]
        means = {c: sum(done[key]["held_out"][kept_epoch(done[key]["val"], c)] for key in keys) / len(keys)
                 for c in CANDIDATES if c <= args.patience}
        print(f"{set_name}: folds mean " + ", ".join(f"patience {c} {m:.4f}" for c, m in means.items()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
