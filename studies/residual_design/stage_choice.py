"""The linear stage's form chosen on the real sets' CV folds: how it reads the joint angles and its loss.

For each leave-files-out fold of studies/real_sets.py (training files only; the test files are never
read), the defaults' identified-rbd prior and validation split are made as ``ifl-hybrid train`` makes
them (0 network epochs), the stage is fitted on the training windows (its ridge by leave-one-file-out
CV, like the defaults) in each form, and scored on the fold's held-out files (MAE per joint, N m):

- ``linear``: q itself (the stage's first form), least squares;
- ``sincos``: sin q and cos q, least squares;
- ``none``: no angle features at all (the q columns of ``linear`` dropped), least squares;
- each with ``+huber``: three passes of Huber reweighting (delta 0.5 residual RMS; the library's
  ``robust_stage``).

    PYTHONPATH=$PWD python studies/residual_design/stage_choice.py --sets valencia,polydoros \\
        --out studies/residual_design/results-stage/stage_choice.json
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from real_sets import cv_splits

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.centralised import train_on_files
from ifl_hybrid.config import RunConfig
from ifl_hybrid.data.windows import WindowSet, file_windows
from ifl_hybrid.models.linear_stage import (
    StageStatistics,
    StageWeighting,
    robust_stage,
    stage_features,
    stage_statistics,
)
from ifl_hybrid.provenance import run_metadata

FORMS = ("linear", "sincos", "none", "linear+huber", "sincos+huber", "none+huber")
PASSES = 3


def fit_form(ws: WindowSet, window: int, form: str) -> tuple[str, np.ndarray]:
    """(angles, coefficients (p, n)) of ``form`` on ``ws``: the stage's angle form, least squares or Huber."""
    angles, huber = form.split("+")[0], form.endswith("+huber")
    g = ws.segment_groups()

    def stats(around: StageWeighting | None = None) -> StageStatistics:
        return stage_statistics(ws.q, ws.dq, ws.tau, ws.prior, ws.centres, g, window, angles, around)

    return angles, robust_stage(stats(), stats, huber_passes=PASSES if huber else 0).coef


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sets", default="valencia,polydoros")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    warnings.filterwarnings("ignore", category=UserWarning)   # the identification guard's per-joint notes
    out: dict[str, Any] = {"provenance": run_metadata(), "forms": list(FORMS), "huber_passes": PASSES}
    tables = {"train": {"epochs": 0}, "data": {"validation": "files"}}
    for set_name in args.sets.split(","):
        res: dict[str, Any] = {}
        for k, (files, held) in enumerate(cv_splits(set_name)):
            cfg = RunConfig.from_mapping(tables, "stage-choice", legacy="refuse")
            run = train_on_files(cfg, files, progress=False)
            prior = run.model.reference_prior(run.arm)
            ws = file_windows(held, run.arm, cfg.data, prior)
            r = np.asarray(ws.tau[ws.centres], np.float64) - np.asarray(ws.prior[ws.centres], np.float64)
            row = {"held_out": [f.name for f in held], "prior": np.abs(r).mean(0).tolist()}
            for form in FORMS:
                angles, coef = fit_form(run.split.train, cfg.data.window, form)
                phi = stage_features(ws.q, ws.dq, ws.prior, ws.centres, cfg.data.window, angles)
                row[form] = np.abs(r - phi @ coef).mean(0).tolist()
            res[f"fold{k}"] = row
            print(f"{set_name} fold {k} ({', '.join(row['held_out'])}): " + ", ".join(
                f"{f} {np.mean(row[f]):.4f}" for f in ("prior", *FORMS)), flush=True)
        means = {f: float(np.mean([np.mean(res[k][f]) for k in res])) for f in ("prior", *FORMS)}
        res["folds_mean"] = means
        print(f"{set_name} folds mean: " + ", ".join(f"{f} {v:.4f}" for f, v in means.items()), flush=True)
        out[set_name] = res
        write_json_atomic(args.out, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
