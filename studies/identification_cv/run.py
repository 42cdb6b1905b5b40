"""Leave-files-out CV of the identification options on the real Baxter training files (and, with
``--test``, the final check on the test files).

The folds, held-out test files and scoring are studies/real_cv's: per outer fold every variant is
identified on the other folds' training files and scored on the fold's files (MAE per joint at the
window centres, ``prior_report``). Inside a fit, the options that need folds (``ridge_cv``,
``guard``) use the fit's own training files, one fold per file (leave-one-file-out), never the
outer fold. The statistics of each file are computed once (they do not depend on the fold) and
summed per fit, as a federated server would.

    PYTHONPATH=$PWD python studies/identification_cv/run.py [--sets valencia,polydoros] [--test]

Writes ``results/cv.json`` (``results/test.json`` with ``--test``) and prints the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.windows import DataConfig, file_windows, with_ddq
from ifl_hybrid.prior import identification_statistics, solve_identification
from ifl_hybrid.prior.identified import huber_weights, robust_identification
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import load_arm
from ifl_hybrid.training import prior_report

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from real_sets import DATA_ROOT, RATE_HZ, SETS, set_folds, training_files  # noqa: E402 - shared set definitions

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "identified": ("identified", {}),
    "identified guard": ("identified", {"guard": True}),
    "identified-rbd": ("identified-rbd", {}),
    "identified-rbd w1": ("identified-rbd", {"weighting": 1}),
    "identified-rbd w2": ("identified-rbd", {"weighting": 2}),
    "identified-rbd w4": ("identified-rbd", {"weighting": 4}),
    "identified-rbd ridge-cv": ("identified-rbd", {"ridge_cv": True}),
    "identified-rbd guard": ("identified-rbd", {"guard": True}),
    "identified-rbd w2 guard": ("identified-rbd", {"weighting": 2, "guard": True}),
    "identified-rbd w2 ridge-cv guard": ("identified-rbd", {"weighting": 2, "ridge_cv": True, "guard": True}),
    "identified-rbd w2 ridge-cv guard huber3": ("identified-rbd", {"weighting": 2, "ridge_cv": True, "guard": True,
                                                                   "huber_passes": 3}),
    "identified-rbd physical": ("identified-rbd", {"physical": True}),
    "identified-rbd w2 ridge-cv guard huber3 physical": ("identified-rbd", {"weighting": 2, "ridge_cv": True,
                                                                            "guard": True, "huber_passes": 3,
                                                                            "physical": True}),
}
"""label: (kind, solve_identification options)."""


def score(arm, prior, held: list[Path], data: DataConfig) -> dict[str, Any]:
    joints = list(arm.short_joint_names)
    rep = prior_report(file_windows(held, arm, data, prior), joints)
    return {"mae": {j: float(rep["mae"][j]) for j in joints}, "mean_mae": float(rep["mean_mae"])}


def fit_all(arm, stats: dict[str, dict[Path, Any]], trajs: dict[Path, Any], train: list[Path],
            only: list[str] | None = None) -> dict[str, tuple[Any, list[str]]]:
    out = {}
    for label, (kind, opts) in VARIANTS.items():
        if only and label not in only:
            continue
        opts = dict(opts)
        passes = opts.pop("huber_passes", 0)

        def refit(fit, kind=kind, opts=opts):  # a robust pass: every file's statistics reweighted around ``fit``
            weights = huber_weights(fit)
            return solve_identification([identification_statistics(arm, [trajs[p]], kind, weights=weights)
                                         for p in train], arm, kind, **opts)

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            prior = solve_identification([stats[kind][p] for p in train], arm, kind, **opts)
            prior = robust_identification(prior, refit, huber_passes=passes)
        out[label] = (prior, [str(w.message) for w in caught])
    return out


def run_set(arm, name: str, test: bool, only: list[str] | None = None) -> dict[str, Any]:
    data = DataConfig(file_rate_hz=RATE_HZ)
    files = training_files(name, DATA_ROOT)
    t0 = time.time()
    trajs = {p: with_ddq(load_trajectory(p, rate_hz=RATE_HZ), data.ddq) for p in files}
    stats = {k: {p: identification_statistics(arm, [t], k) for p, t in trajs.items()}
             for k in ("identified", "identified-rbd")}
    print(f"{name}: statistics of {len(files)} files in {time.time() - t0:.1f} s", flush=True)
    nominal = RigidBodyPrior(arm, S1Spring(), "prior+spring")
    out: dict[str, Any] = {"files": [p.name for p in files], "folds": [], "test_files_excluded": list(SETS[name][2])}
    if test:
        folder = DATA_ROOT / SETS[name][0]
        held = sorted(folder / f for f in SETS[name][2])
        splits = [(files, held)]
    else:
        folds = set_folds(name, DATA_ROOT)
        splits = [([p for p in files if p not in f], f) for f in folds]
    for i, (train, held) in enumerate(splits):
        fits = fit_all(arm, stats, trajs, train, only)
        rows = {"nominal": score(arm, nominal, held, data)}
        for label, (prior, warns) in fits.items():
            rows[label] = score(arm, prior, held, data)
            rows[label]["warnings"] = warns
            rows[label]["guard"] = prior.fit_info.get("guard", {}).get("choice")
            rows[label]["ridge"] = prior.fit_info["ridge"]
        out["folds"].append({"fold": i, "train": [p.name for p in train], "held_out": [p.name for p in held],
                             "rows": rows})
        print(f"{name} {'test' if test else f'fold {i}'}: " + ", ".join(
            f"{k} {v['mean_mae']:.3f}" for k, v in rows.items()), flush=True)
    return out


def table(arm, sets: dict[str, Any]) -> str:
    joints = list(arm.short_joint_names)
    md = []
    for name, res in sets.items():
        labels = list(res["folds"][0]["rows"])
        md += [f"### {name}", "", "| model | " + " | ".join(joints) + " | mean | per fold |",
               "|---" * (len(joints) + 3) + "|"]
        for lab in labels:
            rs = [f["rows"][lab] for f in res["folds"]]
            per = [np.mean([r["mae"][j] for r in rs]) for j in joints]
            md.append(f"| {lab} | " + " | ".join(f"{v:.3f}" for v in per)
                      + f" | {np.mean([r['mean_mae'] for r in rs]):.3f} | "
                      + " / ".join(f"{r['mean_mae']:.3f}" for r in rs) + " |")
        md.append("")
    return "\n".join(md)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default="valencia,polydoros")
    ap.add_argument("--test", action="store_true", help="fit on all training files, score the test files")
    ap.add_argument("--variants", default="", help="comma-separated labels of VARIANTS (default: all)")
    ap.add_argument("--out", default="results", help="folder under this study's, for the results")
    args = ap.parse_args()
    arm = load_arm("baxter", side="left")
    only = [v for v in args.variants.split(",") if v] or None
    sets = {name: run_set(arm, name, args.test, only) for name in args.sets.split(",")}
    md = table(arm, sets)
    print(md)
    out = HERE / args.out
    out.mkdir(exist_ok=True)
    write_json_atomic(out / ("test.json" if args.test else "cv.json"),
                      {"sets": sets, "variants": {k: [v[0], v[1]] for k, v in VARIANTS.items()},
                       "provenance": run_metadata()})
    (out / ("test.md" if args.test else "cv.md")).write_text(md + "\n")
    json.dumps(sets)  # every row JSON-able


if __name__ == "__main__":
    main()
