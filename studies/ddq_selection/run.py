"""Which acceleration estimator serves the identified prior best on real 100 Hz Baxter data?

Leave-files-out cross-validation on the training files of the two real sets (the held-out
test files of the real-data studies are excluded and never read). For each candidate
estimator (docs/prior.md, "Accelerations"): ddq of every training file from that estimator;
per fold, ``fit_identified_prior`` on the other folds' files, scored on the fold's files;
the score is the MAE (N m) per joint over all held-out samples (each file predicted once, by
a fit that did not see it) and its mean over the 7 joints.

    PYTHONPATH=$PWD python studies/ddq_selection/run.py [--data ../shared/data] [--out DIR]

Writes ``results/cv.json``, ``results/cv.md`` and ``results/cv.png`` (atomically); 30-80 s on 2 shared cores.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import save_figure_atomic, write_json_atomic, write_text_atomic
from ifl_hybrid.data import Trajectory, load_trajectory
from ifl_hybrid.data.derivatives import default_ddq, parse_ddq
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.metrics import error_report
from ifl_hybrid.prior import fit_identified_prior
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import load_arm

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from real_sets import DATA_ROOT, RATE_HZ, SETS, make_folds, training_files  # noqa: E402 - the studies folder's shared set definitions

SAVGOL_WINDOWS_S = (0.05, 0.07, 0.09, 0.11, 0.13, 0.15, 0.17, 0.19, 0.21, 0.23, 0.25, 0.29, 0.33)
"""Odd sample counts at 100 Hz (5 ... 33 samples)."""
SPLINE_CUTOFFS_HZ = (2, 3, 4, 5, 6, 8, 10, 12, 15, 20)
CENTRAL_CUTOFFS_HZ = (3, 4, 5, 6, 8, 10, 12, 15, 20)
ZERO = "zero"
"""The reference candidate: ddq = 0 (no inertial torque)."""
OLD_DEFAULT = "savgol:3:0.09"
"""The toolkit's earlier default savgol:3:0.08: at 100 Hz it is the same 9-sample window."""


def candidates() -> list[str]:
    """Specs of every candidate valid at 100 Hz, then ``zero``."""
    specs = [f"savgol:{o}:{w:g}" for o in (2, 3, 4) for w in SAVGOL_WINDOWS_S]
    specs += [f"spline:{c:g}" for c in SPLINE_CUTOFFS_HZ] + [f"central:{c:g}" for c in CENTRAL_CUTOFFS_HZ]
    valid = []
    for s in specs:
        try:
            parse_ddq(s).check(RATE_HZ)
        except ConfigError:
            continue  # e.g. savgol:4:0.05 is 5 samples, fewer than order + 2
        valid.append(s)
    return [*valid, ZERO]


def with_ddq(traj: Trajectory, spec: str) -> Trajectory:
    if spec == ZERO:
        return replace(traj, ddq=np.zeros_like(traj.dq))
    return traj.with_accelerations(spec)


def cross_validate(arm, trajs: dict[Path, Trajectory], folds: list[list[Path]], spec: str) -> dict:
    """Score one candidate: pooled held-out error report, per-fold and per-file mean MAE."""
    data = {p: with_ddq(t, spec) for p, t in trajs.items()}
    targets, preds, fold_mae, file_mae = [], [], [], {}
    for held in folds:
        prior = fit_identified_prior(arm, [data[p] for p in trajs if p not in held])
        for p in held:
            prd = prior.torque_trajectory(data[p])
            file_mae[p.name] = float(np.mean(np.abs(data[p].tau - prd)))
            targets.append(data[p].tau)
            preds.append(prd)
        fold_err = np.concatenate(targets[-len(held):]) - np.concatenate(preds[-len(held):])
        fold_mae.append(float(np.mean(np.abs(fold_err))))
    rep = error_report(np.concatenate(targets), np.concatenate(preds), arm.short_joint_names)
    return {"spec": spec, "mae": rep["mae"], "mean_mae": rep["mean_mae"], "r2_pooled": rep["r2_pooled"],
            "fold_mean_mae": fold_mae, "file_mean_mae": file_mae}


def run_set(arm, name: str, data_root: Path) -> dict:
    files = training_files(name, data_root)
    folds = make_folds(files, SETS[name][1])
    trajs = {p: load_trajectory(p, rate_hz=RATE_HZ) for p in files}
    rows = []
    for spec in candidates():
        t0 = time.time()
        rows.append(cross_validate(arm, trajs, folds, spec))
        print(f"{name:10s} {spec:16s} {rows[-1]['mean_mae']:.4f} N m ({time.time() - t0:.1f} s)", flush=True)
    rows.sort(key=lambda r: r["mean_mae"])
    return {"files": [p.name for p in files], "folds": [[p.name for p in f] for f in folds],
            "test_files_excluded": list(SETS[name][2]), "samples": sum(len(t) for t in trajs.values()),
            "results": rows}


def _label(spec: str) -> str:
    tags = []
    if spec == OLD_DEFAULT:
        tags.append("= old default savgol:3:0.08 at 100 Hz")
    if spec == str(default_ddq(RATE_HZ)):
        tags.append("default at 100 Hz")
    return spec + (f" ({', '.join(tags)})" if tags else "")


def markdown_table(res: dict, joints: list[str], top: int | None = None) -> str:
    rows = res["results"]
    keep = rows if top is None else [r for i, r in enumerate(rows)
                                     if i < top or r["spec"] in (ZERO, OLD_DEFAULT, str(default_ddq(RATE_HZ)))]
    ref = next((r["file_mean_mae"] for r in rows if r["spec"] == str(default_ddq(RATE_HZ))), None)
    lines = ["| rank | estimator | " + " | ".join(joints) + " | mean MAE | folds | files better than default |",
             "|---|---|" + "---|" * len(joints) + "---|---|---|"]
    for r in keep:
        rank = rows.index(r) + 1
        folds = ", ".join(f"{v:.3f}" for v in r["fold_mean_mae"])
        wins = "" if ref is None else f"{sum(v < ref[f] for f, v in r['file_mean_mae'].items())}/{len(ref)}"
        if r["spec"] == str(default_ddq(RATE_HZ)):
            wins = "-"
        lines.append(f"| {rank} | {_label(r['spec'])} | " + " | ".join(f"{r['mae'][j]:.3f}" for j in joints)
                     + f" | **{r['mean_mae']:.4f}** | {folds} | {wins} |")
    return "\n".join(lines)


def combined(sets: dict) -> list[tuple[str, float, float, float]]:
    """(spec, mean of the two sets' CV mean MAE, valencia, polydoros), best first."""
    by = {name: {r["spec"]: r["mean_mae"] for r in res["results"]} for name, res in sets.items()}
    specs = list(by["valencia"])
    out = [(s, (by["valencia"][s] + by["polydoros"][s]) / 2, by["valencia"][s], by["polydoros"][s]) for s in specs]
    return sorted(out, key=lambda x: x[1])


def plot(sets: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(sets), 2, figsize=(11, 4 * len(sets)), squeeze=False)
    for row, (name, res) in enumerate(sets.items()):
        by = {r["spec"]: r["mean_mae"] for r in res["results"]}
        ax_w, ax_c = axes[row]
        for order in (2, 3, 4):
            pts = sorted((parse_ddq(s).window_s, v) for s, v in by.items() if s.startswith(f"savgol:{order}:"))
            ax_w.plot(*zip(*pts, strict=True), "o-", label=f"savgol order {order}")
        ax_w.set_xlabel("Savitzky-Golay window (s)")
        for method in ("spline", "central"):
            pts = sorted((parse_ddq(s).cutoff_hz, v) for s, v in by.items() if s.startswith(method + ":"))
            ax_c.plot(*zip(*pts, strict=True), "o-", label=method)
        ax_c.set_xlabel("cutoff (Hz, gain 1/2 on dq)")
        ax_c.set_xscale("log")
        ticks = sorted(set(SPLINE_CUTOFFS_HZ) | set(CENTRAL_CUTOFFS_HZ))
        ax_c.set_xticks(ticks, [f"{c:g}" for c in ticks])
        ax_c.minorticks_off()
        for ax in (ax_w, ax_c):
            ax.axhline(by[ZERO], color="grey", ls="--", label="ddq = 0")
            ax.set_ylabel("CV mean MAE (N m)")
            ax.set_title(f"{name}: identified prior, leave-files-out CV")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90, colors=64)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA_ROOT, help="folder holding the two real sets")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    arm = load_arm("baxter", side="left")
    joints = list(arm.short_joint_names)
    t0 = time.time()
    sets = {name: run_set(arm, name, args.data) for name in SETS}
    best = combined(sets)
    doc = {"provenance": run_metadata(), "rate_hz": RATE_HZ, "seconds": round(time.time() - t0, 1),
           "protocol": "leave-files-out CV of fit_identified_prior(arm, train folds); MAE over held-out folds",
           "default_at_100hz": str(default_ddq(RATE_HZ)), "sets": sets,
           "combined": [{"spec": s, "mean": m, "valencia": v, "polydoros": p} for s, m, v, p in best]}
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "cv.json", doc)
    md = ["# ddq selection: cross-validation of the identified prior", "",
          f"Generated by `studies/ddq_selection/run.py` (commit {doc['provenance'].get('git_commit')}). "
          "MAE in N m over the held-out folds; folds: each fold's mean MAE; files better than default: "
          "held-out files whose mean MAE is below that of the default at 100 Hz.", ""]
    for name, res in sets.items():
        md += [f"## {name} ({len(res['files'])} training files, {res['samples']} samples, "
               f"{len(res['folds'])} folds)", "", markdown_table(res, joints), ""]
    md += ["## Both sets (mean of the two CV mean MAEs)", "", "| estimator | both | valencia | polydoros |",
           "|---|---|---|---|"] + [f"| {_label(s)} | {m:.4f} | {v:.4f} | {p:.4f} |" for s, m, v, p in best]
    write_text_atomic(args.out / "cv.md", "\n".join(md) + "\n")
    plot(sets, args.out / "cv.png")
    print(f"best on both sets: {best[0][0]} ({best[0][1]:.4f} N m); wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
