"""Leave-files-out cross-validation of the priors, the BRNN and the hybrids on the real Baxter sets.

The held-out test files of the real-data studies are excluded and never read. The other
(training) files of a set are split into folds, file i of the sorted names in fold i mod k
(Valencia: 9 files, 3 folds of 3; Polydoros: 8 files, 4 folds of 2). For each fold, every model
is fitted / trained on the other folds' files only and scored on the fold's files: MAE (N m)
per joint at every window centre of the held-out files, and its mean over the 7 joints.

Models: ``zero`` (0 torque); each analytic prior of ``--priors`` (an identified one fitted on
the training folds with the default ddq estimator); the BRNN; the hybrid on each prior of
``--priors``. A prior kind whose fit raises on this branch is skipped with a note (and picked
up automatically once it fits). Training runs a fixed number of epochs per set (``--epochs``),
the held-out fold is scored with the final model; the per-epoch MAE on the validation blocks
inside the training files (never the held-out fold) is recorded as the learning curve.

    PYTHONPATH=$PWD python studies/real_cv/run.py [--sets valencia,polydoros] [--epochs valencia=20,polydoros=40]
        [--priors nominal,nominal-no-accel,identified,identified-rbd] [--folds N] [--data DIR] [--out DIR]

Writes ``results/cv.json``, ``results/cv.md`` and ``results/curves_<set>.png`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid import centralised
from ifl_hybrid.atomic_io import save_figure_atomic, write_json_atomic, write_text_atomic
from ifl_hybrid.config import RunConfig
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.windows import DataConfig, file_windows, with_ddq
from ifl_hybrid.metrics import error_report
from ifl_hybrid.prior.choice import PRIOR_KINDS, PriorConfig, build_prior, fit_prior
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import load_arm
from ifl_hybrid.training import evaluate, prior_report

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from real_sets import DATA_ROOT, RATE_HZ, SETS, set_folds, training_files  # noqa: E402 - the studies folder's shared set definitions

DEFAULT_EPOCHS = {"valencia": 20, "polydoros": 40}
ZERO = "zero"


# --- identified priors on this branch --------------------------------------------------------

def probe_priors(arm, kinds: list[str], traj) -> tuple[list[str], dict[str, str]]:
    """The kinds that fit (and rebuild) on this branch, and a note for each that does not."""
    ok, skipped = [], {}
    for kind in kinds:
        cfg = PriorConfig(kind)
        try:
            build_prior(arm, cfg, fit_prior(arm, cfg, [traj]))
        except Exception as exc:  # any failure: this kind is not available here
            skipped[kind] = f"fit_prior raised {type(exc).__name__}: {exc}"
            continue
        ok.append(kind)
    return ok, skipped


# --- one fold --------------------------------------------------------------------------------

def _report(rep: dict, joints: list[str]) -> dict[str, Any]:
    return {"mae": {j: float(rep["mae"][j]) for j in joints}, "mean_mae": float(rep["mean_mae"]),
            "r2_pooled": float(rep["r2_pooled"]), "samples": int(rep.get("samples", 0))}


def run_fold(arm, name: str, train: list[Path], held: list[Path], kinds: list[str], epochs: int,
             seed: int) -> dict[str, Any]:
    joints = list(arm.short_joint_names)
    data = DataConfig(file_rate_hz=RATE_HZ)
    rows: dict[str, Any] = {}
    # zero and the analytic priors, scored at the window centres of the held-out files
    trajs = [with_ddq(load_trajectory(p, rate_hz=RATE_HZ), data.ddq) for p in train]
    for kind in kinds:
        t0 = time.time()
        cfg = PriorConfig(kind)
        prior = build_prior(arm, cfg, fit_prior(arm, cfg, trajs))
        ws = file_windows(held, arm, data, prior)
        if ZERO not in rows:
            tgt = np.asarray(ws.target(), float)
            rows[ZERO] = {"kind": "zero", **_report(error_report(tgt, np.zeros_like(tgt), joints), joints)}
        rows[f"prior {kind}"] = {"kind": "prior", "prior": kind, "prior_name": prior.name,
                                 **_report(prior_report(ws, joints), joints), "seconds": round(time.time() - t0, 2)}
    # the BRNN and the hybrids
    variants = [("brnn", {"model": {"kind": "brnn"}})] + [
        (f"hybrid {k}", {"model": {"kind": "hybrid"}, "prior": {"kind": k}}) for k in kinds]
    for label, tables in variants:
        cfg = RunConfig.from_mapping({**tables, "train": {"epochs": epochs, "seed": seed, "threads": 2,
                                                          "device": "cpu"},
                                      "data": {"file_rate_hz": RATE_HZ}}, "real_cv")
        t0 = time.time()
        arm_m, model, split, result = centralised.train_on_files(cfg, train, progress=False, validate=True)
        train_s = time.time() - t0
        prior = model.make_prior(arm_m) if cfg.model.kind == "hybrid" else model.reference_prior(arm_m)
        ws = file_windows(held, arm_m, cfg.data, prior)
        rep = evaluate(model, ws, joints)
        n_train, bs = len(split.train), cfg.train.batch_size
        steps_per_epoch = math.ceil(n_train / bs)
        curve = [{"epoch": h["epoch"], "steps": h["epoch"] * steps_per_epoch,
                  "window_passes": h["window_passes"], "val_mean_mae": h.get("val_mean_mae"),
                  "train_loss": h["train_loss"]} for h in result.history]
        best = min(curve, key=lambda c: c["val_mean_mae"])
        rows[label] = {"kind": cfg.model.kind, "prior": cfg.prior.kind if cfg.model.kind == "hybrid" else None,
                       **_report(rep, joints), "epochs": result.epochs, "steps": result.epochs * steps_per_epoch,
                       "batch_size": bs, "train_windows": n_train, "val_windows": len(split.val),
                       "window_passes": result.window_passes, "seconds": round(train_s, 1),
                       "train_seconds": round(result.seconds, 1), "windows_per_s": round(result.windows_per_s),
                       "val_final": curve[-1]["val_mean_mae"], "val_best": best["val_mean_mae"],
                       "val_best_epoch": best["epoch"], "curve": curve}
        print(f"  {name} {label:24s} held-out {rep['mean_mae']:.4f} N m; val final {curve[-1]['val_mean_mae']:.4f} "
              f"best {best['val_mean_mae']:.4f} @ epoch {best['epoch']}; {n_train} windows x {result.epochs} "
              f"epochs = {result.epochs * steps_per_epoch} steps, {train_s:.0f} s", flush=True)
    return rows


FEDERATED: dict[str, Any] = {"strategies": [], "models": [], "rounds": {}, "local_epochs": 2, "clients_per_round": 4}
"""The federated rows' regime (filled by main): each training file of the fold a client, 4 of them per
round, 2 local epochs; rounds per set chosen so that passes per sample equal the centralised epochs."""


def run_federated_fold(name: str, train: list[Path], held: list[Path], variants: list[tuple[str, dict]],
                       rounds: int, seed: int, work: Path) -> dict[str, Any]:
    """FedAvg / FedCubeNQ rows of one fold on Flower's simulation: the fold's training files are the
    clients (pool ``files``), the held-out fold's files the test set the server scores the final global
    model on. An identified prior is identified in round 0 from the clients' summed statistics."""
    import shutil

    from ifl_hybrid.federated.runner import federated_config, run_federated_batch

    folder = work / f"{name}-fold"
    shutil.rmtree(folder, ignore_errors=True)
    for sub, files in (("train", train), ("test", held)):
        (folder / sub).mkdir(parents=True)
        for f in files:
            (folder / sub / f.name).symlink_to(f)
    fed = FEDERATED
    cfgs = []
    for label, tables in variants:
        cfgs.append((label, federated_config(
            **tables, data_dir=str(folder), pool="files", rounds=rounds, local_epochs=fed["local_epochs"],
            clients_per_round=min(fed["clients_per_round"], len(train)), seed=seed, eval_every=rounds,
            out=str(work / "runs" / label.replace(" ", "-")), threads=2, client_cpus=2.0, validate=True,
            max_weight=0, file_rate=RATE_HZ)))
    t0 = time.time()
    outcomes = run_federated_batch([(c, False) for _, c in cfgs], force=True)
    rows: dict[str, Any] = {}
    for (label, cfg), res in zip(cfgs, outcomes, strict=True):
        if isinstance(res, Exception):
            raise res
        from ifl_hybrid.federated.state import load_state

        st = load_state(cfg.fed.out)
        windows = [sum(r["windows"]) for r in st.rows if r.get("windows")]
        steps = sum(math.ceil(w / cfg.train.batch_size) for r in st.rows for w in (r.get("windows") or [])
                    ) * cfg.train.epochs
        curve = [{"round": r["round"], "val_mean_mae": r.get("val_mean_mae")} for r in st.rows]
        rows[label] = {"kind": cfg.model.kind, "prior": cfg.prior.kind if cfg.model.kind == "hybrid" else None,
                       "strategy": cfg.fed.strategy, **_report(res["test"], list(res["test"]["mae"])),
                       "rounds": res["rounds"], "local_epochs": cfg.train.epochs, "clients": len(train),
                       "clients_per_round": cfg.fed.clients_per_round, "client_steps_total": steps,
                       "window_passes": int(sum(windows)) * cfg.train.epochs, "round_curve": curve,
                       "seconds": round(res.get("total_s") or 0.0, 1)}
        print(f"  {name} {label:24s} held-out {res['test']['mean_mae']:.4f} N m; {res['rounds']} rounds x "
              f"{cfg.train.epochs} local epochs, {steps} client steps", flush=True)
    print(f"  {name} federated rows: {time.time() - t0:.0f} s", flush=True)
    return rows


def run_set(arm, name: str, data_root: Path, kinds: list[str], epochs: int, seed: int,
            max_folds: int | None) -> dict[str, Any]:
    folds = set_folds(name, data_root)
    files = [p for f in folds for p in f]
    use = range(len(folds)) if max_folds is None else range(min(max_folds, len(folds)))
    out = {"files": sorted(p.name for p in files), "folds": [[p.name for p in f] for f in folds],
           "test_files_excluded": list(SETS[name][2]), "epochs": epochs, "fold_results": []}
    for i in use:
        held = folds[i]
        train = [p for p in files if p not in held]
        print(f"{name} fold {i}: held out {[p.name for p in held]}", flush=True)
        t0 = time.time()
        train = sorted(train, key=lambda p: p.name)
        rows = run_fold(arm, name, train, held, kinds, epochs, seed)
        if FEDERATED["strategies"]:
            import tempfile

            variants = [(f"{s} {m}", {"strategy": s, **_model_tables(m)})
                        for s in FEDERATED["strategies"] for m in FEDERATED["models"]]
            with tempfile.TemporaryDirectory(prefix="real-cv-") as work:
                rows |= run_federated_fold(name, train, held, variants, FEDERATED["rounds"][name], seed, Path(work))
        out["fold_results"].append({"fold": i, "train_files": sorted(p.name for p in train),
                                    "held_out_files": [p.name for p in held], "seconds": round(time.time() - t0, 1),
                                    "models": rows})
    out["summary"] = summarise(out["fold_results"], list(arm.short_joint_names))
    return out


def _model_tables(label: str) -> dict[str, Any]:
    """``brnn`` or ``hybrid KIND`` -> the flat keys of that model (and prior)."""
    kind, _, prior = label.partition(" ")
    return {"model": kind} | ({"prior": prior} if prior else {})


def summarise(fold_results: list[dict], joints: list[str]) -> dict[str, Any]:
    """Per model: per-joint and mean MAE averaged over folds, with the std and range across folds."""
    labels = list(fold_results[0]["models"])
    out = {}
    for lab in labels:
        rs = [f["models"][lab] for f in fold_results]
        means = np.array([r["mean_mae"] for r in rs])
        s = {"mae": {j: float(np.mean([r["mae"][j] for r in rs])) for j in joints},
             "mean_mae": float(means.mean()), "mean_mae_std": float(means.std(ddof=1)) if len(rs) > 1 else 0.0,
             "mean_mae_min": float(means.min()), "mean_mae_max": float(means.max()),
             "fold_mean_mae": means.tolist()}
        if "strategy" in rs[0]:
            s.update(rounds=rs[0]["rounds"], local_epochs=rs[0]["local_epochs"],
                     client_steps=[r["client_steps_total"] for r in rs], seconds=[r["seconds"] for r in rs])
        if "epochs" in rs[0]:
            s.update(epochs=rs[0]["epochs"], steps=[r["steps"] for r in rs], seconds=[r["seconds"] for r in rs],
                     train_windows=[r["train_windows"] for r in rs], val_best_epoch=[r["val_best_epoch"] for r in rs],
                     val_final=float(np.mean([r["val_final"] for r in rs])),
                     val_best=float(np.mean([r["val_best"] for r in rs])))
        out[lab] = s
    return out


def key_ratio(summary: dict) -> dict[str, Any] | None:
    """Best hybrid / best identified prior (fold-averaged mean MAE)."""
    hyb = {k: v["mean_mae"] for k, v in summary.items() if k.startswith("hybrid ")}
    ident = {k: v["mean_mae"] for k, v in summary.items() if k.startswith("prior identified")}
    if not hyb or not ident:
        return None
    h, p = min(hyb, key=hyb.get), min(ident, key=ident.get)
    return {"best_hybrid": h, "best_hybrid_mae": hyb[h], "best_identified_prior": p,
            "best_identified_prior_mae": ident[p], "ratio": hyb[h] / ident[p], "goal": 0.6,
            "met": hyb[h] / ident[p] <= 0.6}


def federated_vs_central(summary: dict) -> dict[str, Any]:
    """Each federated model's fold-averaged MAE over the same model trained centrally (goal <= 1.15)."""
    out = {}
    for lab, v in summary.items():
        strategy, _, model = lab.partition(" ")
        if strategy in ("fedavg", "fedcubenq", "fedprox", "fedcube") and model in summary:
            r = v["mean_mae"] / summary[model]["mean_mae"]
            out[lab] = {"central": model, "federated_mae": v["mean_mae"], "central_mae": summary[model]["mean_mae"],
                        "ratio": r, "met": r <= 1.15}
    return out


def markdown(sets: dict, joints: list[str], doc: dict) -> str:
    md = ["# Real-data leave-files-out cross-validation", "",
          f"Generated by `studies/real_cv/run.py` (commit {doc['provenance'].get('git_commit')}, "
          f"{doc['seconds']:.0f} s). MAE in N m on the held-out fold's files, per joint averaged over the folds; "
          "mean: the 7-joint mean MAE averaged over folds, +- its std across folds [min, max]. "
          "Models trained a fixed number of epochs and scored with the final model; "
          "val final / best (epoch): mean MAE on the validation blocks inside the training files.", ""]
    if doc.get("skipped_priors"):
        md += ["Skipped prior kinds (their fit raises on this branch): "
               + "; ".join(f"`{k}`: {v}" for k, v in doc["skipped_priors"].items()), ""]
    for name, res in sets.items():
        summ = res["summary"]
        nf = len(res["fold_results"])
        md += [f"## {name} ({len(res['files'])} training files, {nf} of {len(res['folds'])} folds, "
               f"{res['epochs']} epochs)", "",
               "| model | " + " | ".join(joints) + " | mean MAE | folds | val final / best (epoch) | steps | s/run |",
               "|---|" + "---|" * len(joints) + "---|---|---|---|---|"]
        for lab, s in summ.items():
            folds = ", ".join(f"{v:.3f}" for v in s["fold_mean_mae"])
            extra = " | | |"
            if "rounds" in s:
                extra = (f" | {s['rounds']} rounds x {s['local_epochs']} local epochs | "
                         f"{int(np.mean(s['client_steps']))} (clients) | {np.mean(s['seconds']):.0f} |")
            if "epochs" in s:
                ep = ",".join(str(e) for e in s["val_best_epoch"])
                extra = (f" | {s['val_final']:.3f} / {s['val_best']:.3f} ({ep}) | {s['steps'][0]} "
                         f"| {np.mean(s['seconds']):.0f} |")
            md.append(f"| {lab} | " + " | ".join(f"{s['mae'][j]:.3f}" for j in joints)
                      + f" | **{s['mean_mae']:.4f}** +- {s['mean_mae_std']:.4f} [{s['mean_mae_min']:.3f}, "
                        f"{s['mean_mae_max']:.3f}] | {folds}" + extra)
        for lab, f in (res.get("federated_vs_central") or {}).items():
            md.append(f"\n{lab} / {f['central']}: {f['federated_mae']:.4f} / {f['central_mae']:.4f} = "
                      f"**{f['ratio']:.3f}** (goal <= 1.15: {'met' if f['met'] else 'not met'})")
        r = res.get("key_ratio")
        if r:
            md += ["", f"Best hybrid / best identified prior: {r['best_hybrid']} {r['best_hybrid_mae']:.4f} / "
                       f"{r['best_identified_prior']} {r['best_identified_prior_mae']:.4f} = **{r['ratio']:.3f}** "
                       f"(goal <= {r['goal']}: {'met' if r['met'] else 'not met'})"]
        md.append("")
    return "\n".join(md) + "\n"


def plot_curves(name: str, res: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    labels = [lab for lab in res["fold_results"][0]["models"] if "curve" in res["fold_results"][0]["models"][lab]]
    for c, lab in zip(colours, labels, strict=False):
        for k, f in enumerate(res["fold_results"]):
            cur = f["models"][lab]["curve"]
            ax.plot([p["steps"] for p in cur], [p["val_mean_mae"] for p in cur], color=c, lw=1, alpha=0.8,
                    label=lab if k == 0 else None)
    summ = res["summary"]
    for lab, ls in (("prior identified-rbd", "-."), ("prior identified", "--"), ("prior nominal", ":")):
        if lab in summ:
            ax.axhline(summ[lab]["mean_mae"], color="grey", ls=ls, label=f"{lab} (held-out CV mean)")
    ax.set_xlabel("optimizer steps")
    ax.set_ylabel("validation-block mean MAE (N m)")
    ax.set_yscale("log")
    ax.set_title(f"{name}: learning curves, one line per fold (validation blocks of the training files)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90, colors=64)
    plt.close(fig)


def _epochs(spec: str) -> dict[str, int]:
    out = dict(DEFAULT_EPOCHS)
    for part in filter(None, spec.split(",")):
        if "=" in part:
            k, v = part.split("=")
            out[k.strip()] = int(v)
        else:
            out = {k: int(part) for k in out}
    return out


def write_results(out: Path, sets: dict, joints: list[str], kinds: list[str], skipped: dict, epochs: dict,
                  seed: int, seconds: float) -> None:
    doc = {"provenance": run_metadata(), "rate_hz": RATE_HZ, "seconds": round(seconds, 1),
           "protocol": ("leave-files-out CV on the training files (test files excluded, never read); folds: sorted "
                        "names, file i in fold i mod k; every model fitted/trained on the other folds, scored on "
                        "the fold at every window centre; fixed epochs, final model scored"),
           "priors": kinds, "skipped_priors": skipped, "federated": FEDERATED,
           "epochs": {k: v for k, v in epochs.items() if k in sets}, "seed": seed, "threads": 2, "device": "cpu",
           "sets": sets}
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "cv.json", doc)
    write_text_atomic(out / "cv.md", markdown(sets, joints, doc))
    for name, res in sets.items():
        plot_curves(name, res, out / f"curves_{name}.png")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA_ROOT, help="folder holding the two real sets")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--priors", default=",".join(PRIOR_KINDS), help="prior kinds (analytic rows and hybrids)")
    ap.add_argument("--epochs", default=",".join(f"{k}={v}" for k, v in DEFAULT_EPOCHS.items()),
                    help="N for every set, or set=N,...")
    ap.add_argument("--folds", type=int, default=None, help="run only the first N folds of each set")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--federated", default="fedavg,fedcubenq", help="strategies of the federated rows ('' for none)")
    ap.add_argument("--federated-models", default="brnn,hybrid identified-rbd",
                    help="models of the federated rows: brnn, hybrid KIND")
    ap.add_argument("--keep", action="store_true",
                    help="keep the sets of an existing OUT/cv.json that this run does not redo")
    args = ap.parse_args(argv)
    arm = load_arm("baxter", side="left")
    joints = list(arm.short_joint_names)
    names = [s for s in args.sets.split(",") if s]
    epochs = _epochs(args.epochs)
    FEDERATED["strategies"] = [x for x in args.federated.split(",") if x]
    FEDERATED["models"] = [x for x in args.federated_models.split(",") if x]
    # passes per sample equal to the centralised epochs: each round trains 4 of the fold's clients
    # (their share of the data) for 2 local epochs
    for name in names:
        n_clients = len(training_files(name, args.data)) - len(set_folds(name, args.data)[0])
        share = min(FEDERATED["clients_per_round"], n_clients) / n_clients
        FEDERATED["rounds"][name] = max(1, round(epochs[name] / (FEDERATED["local_epochs"] * share)))
    wanted = [k for k in args.priors.split(",") if k]
    probe = load_trajectory(training_files(names[0], args.data)[0], rate_hz=RATE_HZ)
    kinds, skipped = probe_priors(arm, wanted, with_ddq(probe, DataConfig().ddq))
    for k, v in skipped.items():
        print(f"skipping prior {k}: {v}")
    t0 = time.time()
    sets: dict[str, Any] = {}
    kept: dict[str, Any] = {}
    if args.keep and (args.out / "cv.json").is_file():
        old = json.loads((args.out / "cv.json").read_text())
        kept = {k: v for k, v in old["sets"].items() if k not in names}
        epochs.update({k: old["epochs"][k] for k in kept})
    for name in names:  # results written after each set: a cut-short run keeps the finished sets
        sets[name] = run_set(arm, name, args.data, kinds, epochs[name], args.seed, args.folds)
        sets[name]["key_ratio"] = key_ratio(sets[name]["summary"])
        sets[name]["federated_vs_central"] = federated_vs_central(sets[name]["summary"])
        both = {k: (sets | kept)[k] for k in SETS if k in sets or k in kept}
        write_results(args.out, both, joints, kinds, skipped, epochs, args.seed, time.time() - t0)
    for name, res in sets.items():
        r = res["key_ratio"]
        if r:
            print(f"{name}: {r['best_hybrid']} / {r['best_identified_prior']} = {r['ratio']:.3f}")
    print(f"wrote {args.out} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
