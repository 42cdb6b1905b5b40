"""A federated ensemble: K federations at seeds seed .. seed + K - 1, their final global models averaged.

FedAvg and FedCubeNQ are linear in the clients' weights and their aggregation weights do not depend on
the model (the clients' window counts; the cubes' overlaps), and the members of ``model.ensemble``
never share a weight (a block-diagonal network), so one federation of a K-member ensemble is K
federations of one network each, merged at the end by ``models.ensemble.average_members``. This
script measures that candidate without building it: for each mode (the test files, or each
leave-files-out fold as a federated CV fold) and strategy it runs ``ifl-hybrid federate`` once per seed
(one process each, each training file a client, every client every round, the federation's defaults
otherwise), then averages the K final models and scores the average on the held-out files.

    PYTHONPATH=$PWD python studies/residual_design/fed_ensemble.py --sets valencia --modes cv \
        --strategies fedavg --out studies/residual_design/results-fedensemble/valencia-cv

Writes OUT/fed_ensemble.json (per mode and strategy: each member's held-out figures, the average's,
the regime, seconds, provenance) atomically after each mode; finished members are kept (resumable).
The run folders (OUT/runs/..., with their checkpoints) are left for inspection.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from real_sets import DATA_ROOT, SETS, cv_splits, link_fleet, training_files

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.centralised import evaluate_checkpoint
from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.models.ensemble import average_members
from ifl_hybrid.provenance import run_metadata


def federate(data: Path, run: Path, strategy: str, seed: int, n_clients: int, args: argparse.Namespace) -> None:
    """One ``ifl-hybrid federate`` in its own process (a study process that ran several federations
    ended silently at the end of one, studies/residual_design/README.md)."""
    cmd = [sys.executable, "-m", "ifl_hybrid", "federate", "--data", str(data), "--pool", "files",
           "--strategy", strategy, "--rounds", str(args.rounds), "--local-epochs", str(args.local_epochs),
           "--clients-per-round", str(n_clients), "--eval-every", str(args.rounds), "--seed", str(seed),
           "--client-trainer", args.client_trainer, "--threads", str(args.threads), "--out", str(run), "--force"]
    log = run.with_suffix(".log")
    run.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as fh:
        rc = subprocess.call(cmd, stdout=fh, stderr=subprocess.STDOUT, env=os.environ)
    if rc != 0 or not (run / "summary.json").is_file():
        raise SystemExit(f"federate failed (rc {rc}, log {log}): {' '.join(cmd)}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sets", default="valencia")
    p.add_argument("--modes", default="cv", help="test and/or cv, comma-separated")
    p.add_argument("--strategies", default="fedavg,fedcubenq")
    p.add_argument("--members", type=int, default=3, help="K federations, seeds seed .. seed + K - 1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rounds", type=int, default=30)
    p.add_argument("--local-epochs", type=int, default=2)
    p.add_argument("--client-trainer", default="batched", choices=("sequential", "batched"))
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    path = args.out / "fed_ensemble.json"
    done: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
    done["provenance"] = run_metadata()
    for set_name in args.sets.split(","):
        files = training_files(set_name)
        modes: list[tuple[str, list[Path], list[Path]]] = []
        if "test" in args.modes:
            modes.append(("test", files, [DATA_ROOT / SETS[set_name][0] / f for f in SETS[set_name][2]]))
        if "cv" in args.modes:
            modes += [(f"cv-fold{k}", train, held) for k, (train, held) in enumerate(cv_splits(set_name))]
        for mode, train, held in modes:
            data = link_fleet(args.out / "runs" / set_name / mode / "fleet", train, held)
            for strategy in args.strategies.split(","):
                key = f"{set_name}/{mode}/{strategy}"
                entry = done.get(key, {"members": {}})
                seeds = list(range(args.seed, args.seed + args.members))
                runs = [args.out / "runs" / set_name / mode / f"{strategy}-seed{s}" for s in seeds]
                for s, run in zip(seeds, runs, strict=True):
                    if str(s) in entry["members"]:
                        continue
                    t0 = time.perf_counter()
                    federate(data, run, strategy, s, len(train), args)
                    summary = json.loads((run / "summary.json").read_text())
                    entry["members"][str(s)] = {"test": summary["test"], "prior_test": summary["prior_test"],
                                                "seconds": round(time.perf_counter() - t0, 1)}
                    print(f"{key} seed {s}: {summary['test']['mean_mae']:.4f} N m "
                          f"(prior {summary['prior_test']['mean_mae']:.4f})", flush=True)
                    done[key] = entry
                    write_json_atomic(path, done)
                members = [load_checkpoint(r) for r in runs]
                merged = args.out / "runs" / set_name / mode / f"{strategy}-ensemble"
                save_checkpoint(merged, average_members([m.model for m in members]), robot=members[0].robot,
                                data=members[0].data, metrics={"members": [str(r) for r in runs]})
                report, kind = evaluate_checkpoint(merged, held)
                entry["ensemble"] = report["models"][kind]
                entry["regime"] = {"clients": len(train), "rounds": args.rounds, "local_epochs": args.local_epochs,
                                   "members": args.members, "client_trainer": args.client_trainer}
                done[key] = entry
                write_json_atomic(path, done)
                mean = sum(m["test"]["mean_mae"] for m in entry["members"].values()) / len(entry["members"])
                print(f"{key}: ensemble of {args.members} {entry['ensemble']['mean_mae']:.4f} N m "
                      f"(members' mean {mean:.4f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
