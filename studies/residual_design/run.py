"""The hybrid's residual design, chosen on validation data of the real recordings (never the test files).

Every variant trains `ifl_hybrid.centralised.train_on_files` on a real set's training files with
validation on held-out whole training files (`data.validation = "files"`: 2 of Valencia's 9, 2 of
Polydoros's 8, drawn from the seed), early stopping on them (the best validation epoch kept), and is
scored on the validation files (the figure that chooses) and, after the choice, on the set's test files
and, for Valencia, with the `Random` file held out (trained on the 8 sinusoids only): a motion
family the training never saw; `--cv`: each fold of studies/real_sets.py's leave-files-out folds
scored by a model trained on the other folds (its validation files drawn from those).

    PYTHONPATH=$PWD python studies/residual_design/run.py [--sets valencia,polydoros] [--variants a,b]
        [--random-heldout] [--out studies/residual_design/results]

Writes `results/design.json` (every variant: tables, validation and test MAE per joint, epochs,
learning curve, seconds, provenance) atomically after each variant; `--resume` skips finished ones.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from real_sets import DATA_ROOT, SETS, cv_splits, link_fleet, training_files

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.centralised import train_on_files
from ifl_hybrid.config import RunConfig
from ifl_hybrid.data.windows import file_windows
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.training import evaluate, prior_report

BASE = {"prior": {"kind": "identified-rbd"}, "model": {"kind": "hybrid", "linear_stage": True, "history_gain": 0.0},
        "data": {"validation": "files"}, "train": {"epochs": 60, "patience": 8, "lr": 1e-3}}
VARIANTS: dict[str, dict[str, Any]] = {
    "prior-only": {"model": {"linear_stage": False}, "train": {"epochs": 0}},
    "prior+net (no stage)": {"model": {"linear_stage": False}},
    "stage-only": {"train": {"epochs": 0}},
    "stage+net mse lr1e-3": {},
    "stage+net huber lr1e-3": {"train": {"loss": "huber"}},
    "stage+net mse lr3e-3": {"train": {"lr": 3e-3}},
    "stage+net mse lr3e-3 h32": {"train": {"lr": 3e-3}, "model": {"hidden": 32}},
    "stage+net history 10": {"model": {"history_gain": 10.0}},
    "stage+net history 30": {"model": {"history_gain": 30.0}},
}


TRAIN_DEFAULTS_VARIANT = "train-defaults"
"""What ``ifl-hybrid train --data FILES`` runs with no other flag (config.RUN_DEFAULTS + TRAIN_DEFAULTS)."""
DEFAULTS_VARIANTS: dict[str, dict[str, Any]] = {
    f"train-defaults{h}{s}": {**({"model": {"history_gain": 0.0}} if h else {}),
                              **({"train": {"seed": k}} if k else {})}
    for h in ("", " no-history") for k, s in ((0, ""), (1, " seed1"), (2, " seed2")) if h or k}
DEFAULTS_VARIANTS.update({f"train-defaults seed{k}": {"train": {"seed": k}} for k in (3, 6)})
"""Seeds 3 and 6: with train's ensemble of 3 (members seed .. seed + 2), two ensembles sharing no member
with each other nor with seed 0's."""
"""The defaults with one change (the network's relative history off, another seed: other initial weights,
other validation files, so compare history on and off at the same seed), on top of TRAIN_DEFAULTS."""
DEFAULTS_VARIANTS["train-defaults lr-drop"] = {"train": {"lr_drop_patience": 5, "lr_drop_factor": 0.5}}
"""The defaults with the learning rate halved after 5 epochs without a better validation MAE (a candidate)."""
DEFAULTS_VARIANTS.update({f"train-defaults h{h}": {"model": {"hidden": h}} for h in (32, 128)})
"""The defaults with another network size (GRU units per direction; the default 64)."""
DEFAULTS_VARIANTS["train-defaults w49"] = {"data": {"window": 49}}
"""The defaults with 49-sample windows (0.49 s at 100 Hz; the default 25): the network's and the stage's dq history."""
DEFAULTS_VARIANTS["train-defaults e200"] = {"train": {"epochs": 200}}
"""The defaults with at most 200 epochs (the default 100; the stop still 20 epochs after the best)."""
DEFAULTS_VARIANTS["train-defaults b256"] = {"train": {"batch_size": 256}}
"""The defaults with 256-window batches (the default 1,024): four times the optimizer steps an epoch."""
DEFAULTS_VARIANTS.update({f"train-defaults wd{w:g}": {"train": {"weight_decay": w}} for w in (0.01, 0.1, 1.0)})
"""The defaults with decoupled weight decay (AdamW) of the network's weights: towards prior + stage (its zero head)."""
DEFAULTS_VARIANTS["train-defaults as-client"] = {"data": {"validation": "blocks"},
                                                 "train": {"epochs": 60, "patience": 0}}
"""Centralised, trained as a federated client is: every file's last 20 % a validation block that only reports, a
fixed 60 epochs (the federated runs' passes per sample), the last epoch's weights: the federated protocol without
federation."""
DEFAULTS_VARIANTS.update({f"train-defaults ema{d:g}": {"train": {"weight_average": d}} for d in (0.99, 0.998)})
"""The defaults with an exponential moving average of the weights (train.weight-average, decay per step)."""
DEFAULTS_VARIANTS["train-defaults refit"] = {"train": {"refit": True}}
"""The defaults, then a fresh model on every training file (the validation files too) for the best epoch's count."""
DEFAULTS_VARIANTS.update({f"train-defaults val34{s}": {"data": {"val_fraction": 0.34},
                                                       **({"train": {"seed": k}} if k else {})}
                          for k, s in ((0, ""), (1, " seed1"), (2, " seed2"))})
"""The defaults with a third of the training files held out to stop on (data.val-fraction 0.34; the default 0.2):
2 files of a 6-file CV fold where 0.2 holds out 1, 3 of Valencia's 9 and of Polydoros' 8 training files."""
DEFAULTS_VARIANTS["train-defaults stage-sincos"] = {"model": {"stage_angles": "sincos"}}
"""The defaults with the linear stage's angles as sin q, cos q (the default before baee1a3: none)."""


def merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    return {k: {**a.get(k, {}), **b.get(k, {})} for k in {*a, *b}}


def variant_tables(name: str) -> dict[str, Any]:
    if name == TRAIN_DEFAULTS_VARIANT or name in DEFAULTS_VARIANTS:
        from ifl_hybrid.config import TRAIN_DEFAULTS

        return merge(json.loads(json.dumps(TRAIN_DEFAULTS)), DEFAULTS_VARIANTS.get(name, {}))
    return merge(BASE, VARIANTS[name])


def run_federated(set_name: str, files: list[Path], test: list[Path], rounds: int, out: Path,
                  eval_every: int = 0, flags: tuple[str, ...] = ()) -> dict[str, Any]:
    """FedAvg and FedCubeNQ on the defaults, each training file a client (pool ``files``), every client
    every round, the clients' validation every ``eval_every`` rounds (0: the last round only), ``flags``
    (more of ``federate``'s: local epochs, batch, optimizer state, server step); the final global model on
    the ``test`` files."""
    from ifl_hybrid.cli import main as cli

    fleet = link_fleet(out / f"fleet-{set_name}", files, test)
    res: dict[str, Any] = {}
    for strategy in ("fedavg", "fedcubenq"):
        run = out / f"fed-{set_name}-{strategy}"
        args = ["federate", "--data", str(fleet), "--pool", "files", "--strategy", strategy, "--rounds", str(rounds),
                "--clients-per-round", str(len(files)), *flags,
                "--eval-every", str(eval_every or rounds), "--out", str(run), "--force"]
        t0 = time.perf_counter()
        if cli(args) != 0:
            raise SystemExit(f"federate failed: {' '.join(args)}")
        summary = json.loads((run / "summary.json").read_text())
        res[strategy] = {"args": args, "test": summary["test"], "prior_test": summary["prior_test"],
                         "rounds": summary["rounds"], "seconds": round(time.perf_counter() - t0, 1)}
        print(f"{set_name}/federated/{strategy}: test {summary['test']['mean_mae']:.4f} N m "
              f"(prior {summary['prior_test']['mean_mae']:.4f}), {rounds} rounds", flush=True)
    return res


def run_variant(name: str, tables: dict[str, Any], files: list[Path], test: list[Path]) -> dict[str, Any]:
    cfg = RunConfig.from_mapping(tables, name, legacy="refuse")
    t0 = time.perf_counter()
    run = train_on_files(cfg, files, progress=False)
    prior = run.model.reference_prior(run.arm)
    ws = file_windows(test, run.arm, cfg.data, prior)
    val = run.result.validation or evaluate(run.model, run.split.val)
    return {"tables": tables, "seconds": round(time.perf_counter() - t0, 1), "epochs": run.result.epochs,
            "best_epoch": run.result.best_epoch, "train_windows": len(run.split.train),
            "val_files": sorted(n for n, (a, b) in run.split.blocks.items() if b > a),
            "val": val, "test": evaluate(run.model, ws), "test_prior": prior_report(ws, run.arm.short_joint_names),
            "curve": [h.get("val_mean_mae") for h in run.result.history],
            "members": [{k: v for k, v in m.items() if k != "validation"}
                        | {"val_mean_mae": (m["validation"] or {}).get("mean_mae")} for m in run.result.members or []]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sets", default="valencia")
    p.add_argument("--variants", default=",".join(VARIANTS), help=f"of {', '.join(VARIANTS)}, "
                   f"{TRAIN_DEFAULTS_VARIANT}, {', '.join(DEFAULTS_VARIANTS)}")
    p.add_argument("--random-heldout", action="store_true", help="Valencia: also train without Random, test on it")
    p.add_argument("--cv", action="store_true", help="also leave-files-out CV on the training files' folds")
    p.add_argument("--no-test", action="store_true", help="leave out the test-file mode (with --cv / --random-heldout)")
    p.add_argument("--federated", type=int, default=0, metavar="ROUNDS",
                   help="also FedAvg and FedCubeNQ on the defaults, each training file a client, ROUNDS rounds")
    p.add_argument("--fed-local-epochs", type=int, default=2, help="local epochs of each federated round")
    p.add_argument("--fed-optimizer-state", default="fresh", choices=("fresh", "persistent"),
                   help="each client's Adam: new every round, or kept between its rounds")
    p.add_argument("--fed-batch-size", type=int, default=1024, help="windows per batch of the federated clients")
    p.add_argument("--fed-eval-every", type=int, default=0, metavar="ROUNDS",
                   help="the federated clients' validation every ROUNDS rounds (default: the last round only)")
    p.add_argument("--fed-server-lr", type=float, default=1.0, help="federation.server-lr (1: plain averaging)")
    p.add_argument("--fed-server-momentum", type=float, default=0.0, help="federation.server-momentum (FedAvgM)")
    p.add_argument("--fed-client-trainer", default="sequential", choices=("sequential", "batched"),
                   help="federation.client-trainer (batched: the simulation's clients trained as one batched model "
                   "in the server's process, their replies equal to float32 rounding; faster on a CPU)")
    p.add_argument("--fed-drift-correction", default="none", choices=("none", "scaffold"),
                   help="federation.drift-correction (scaffold: SCAFFOLD's control variates)")
    p.add_argument("--fed-modes", default="test", help="test (train on the training files, score on the test "
                   "files) and/or cv (each leave-files-out fold: train on the others, score on it), comma-separated")
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    p.add_argument("--resume", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(1)
    path = args.out / "design.json"
    done: dict[str, Any] = json.loads(path.read_text()) if args.resume and path.is_file() else {}
    done["provenance"] = run_metadata()
    for set_name in args.sets.split(","):
        files = training_files(set_name)
        test_files = [DATA_ROOT / SETS[set_name][0] / f for f in SETS[set_name][2]]
        modes = [("test", files, test_files)]
        if args.random_heldout and set_name == "valencia":
            modes.append(("random-heldout", [f for f in files if not f.name.startswith("Random")],
                          [f for f in files if f.name.startswith("Random")]))
        splits = cv_splits(set_name) if args.cv or "cv" in args.fed_modes else []
        if args.cv:
            modes += [(f"cv-fold{k}", train, held) for k, (train, held) in enumerate(splits)]
        if args.no_test:
            modes = [m for m in modes if m[0] != "test"]
        for mode, train, test in modes:
            for name in args.variants.split(","):
                key = f"{set_name}/{mode}/{name}"
                if key in done:
                    continue
                res = run_variant(name, variant_tables(name), train, test)
                done[key] = res
                print(f"{key}: validation {res['val']['mean_mae']:.4f}, test {res['test']['mean_mae']:.4f} N m "
                      f"(best epoch {res['best_epoch']} of {res['epochs']}, {res['seconds']:.0f} s)", flush=True)
                write_json_atomic(path, done)
        fed_modes = [("federated", files, test_files, args.out / "runs")] if "test" in args.fed_modes else []
        if "cv" in args.fed_modes:
            fed_modes += [(f"federated-cv-fold{k}", train, held, args.out / "runs" / f"cv-fold{k}")
                          for k, (train, held) in enumerate(splits)]
        flags = ("--local-epochs", str(args.fed_local_epochs), "--optimizer-state", args.fed_optimizer_state,
                 "--batch-size", str(args.fed_batch_size), "--server-lr", str(args.fed_server_lr),
                 "--server-momentum", str(args.fed_server_momentum), "--client-trainer", args.fed_client_trainer,
                 "--drift-correction", args.fed_drift_correction)
        for mode, train, test, where in fed_modes if args.federated else []:
            if f"{set_name}/{mode}" not in done:
                done[f"{set_name}/{mode}"] = run_federated(set_name, train, test, args.federated, where,
                                                           args.fed_eval_every, flags)
                write_json_atomic(path, done)
    return 0


if __name__ == "__main__":
    sys.exit(main())
