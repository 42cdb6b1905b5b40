"""Accuracy under one poisoned client (with and without robust aggregation) and under DP.

Short FedAvg runs of ``ifl-hybrid federate`` on pool ``all`` (hybrid model, 4 clients per
round, ``--client-cpus 1 --threads 1``), each a subprocess; reads RUN/summary.json and
RUN/metrics.csv and prints one table: test mean MAE (N m) after the last round, rejected
replies, and the prior+spring figure. Runs:

- ``clean``: plain FedAvg; ``clean, median``: the cost of the median without an attacker;
- ``poisoned``: client ``--poison`` sends ``w_global - 5 (w - w_global)`` every round it is
  sampled in (``faults = "C:*:scale=-5"``), with ``none``, ``trimmed-mean`` and ``median``;
- DP: clip at the median clean update norm (from the clean run's ``update_norms``), noise
  multiplier 0 (clipping only), 0.1 and 1.

    python benchmarks/bench_robustness.py --data data/quick --out /tmp/robust [--rounds 20] [--seed 0]

8 runs; the DP rows also print the run's epsilon (summary.json).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
from pathlib import Path

REUSE = False


def run(name: str, out: Path, common: list[str], extra: list[str]) -> dict:
    folder = out / name.replace(" ", "_").replace(",", "").replace("=", "")
    cmd = [sys.executable, "-m", "ifl_hybrid", "federate", *common, "--out", str(folder), "--force", *extra]
    done = REUSE and (folder / "summary.json").is_file()
    proc = subprocess.run(cmd, capture_output=True, text=True) if not done else None
    if proc is not None and proc.returncode != 0:
        print(proc.stdout[-2000:], proc.stderr[-2000:], file=sys.stderr)
        raise SystemExit(f"{name}: federate failed")
    summary = json.loads((folder / "summary.json").read_text())
    rows = list(csv.DictReader((folder / "metrics.csv").open()))
    eps = {k: v["epsilon"] for k, v in summary["privacy"].items() if isinstance(v, dict) and "epsilon" in v} \
        if summary.get("privacy") else {}
    return {"name": name, "mae": summary["test"]["mean_mae"], "prior": summary["prior_test"]["mean_mae"],
            "rejected": summary.get("rejected", {}), "rows": rows, "epsilon": eps,
            "prior_name": summary["prior_test"].get("name", "prior")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--local-epochs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--poison", default="7", help="the poisoned client (pool index or name)")
    p.add_argument("--scale", type=float, default=-5.0)
    p.add_argument("--reuse", action="store_true", help="keep runs whose summary.json exists (after a crash)")
    a = p.parse_args()
    global REUSE
    REUSE = a.reuse
    out = Path(a.out)
    common = ["--data", a.data, "--pool", "all", "--strategy", "fedavg", "--model", "hybrid", "--rounds",
              str(a.rounds), "--local-epochs", str(a.local_epochs), "--clients-per-round", "4", "--seed", str(a.seed),
              "--eval-every", str(a.rounds), "--client-cpus", "1", "--threads", "1"]
    poison = ["--faults", f"{a.poison}:*:scale={a.scale:g}"]
    results = [run("clean", out, common, [])]
    norms = [float(x) for r in results[0]["rows"] for x in r["update_norms"].split(";") if x]
    clip = statistics.median(norms)
    results.append(run("clean, median", out, common, ["--robust", "median"]))
    for robust in ("none", "trimmed-mean", "median"):
        results.append(run(f"poisoned, {robust}", out, common, [*poison, "--robust", robust]))
    for z in (0.0, 0.1, 1.0):
        results.append(run(f"DP clip {clip:.3g}, z={z:g}", out, common, ["--dp-clip", f"{clip:.6g}", "--dp-noise",
                                                                             f"{z:g}"]))
    print(f"FedAvg, pool all, {a.rounds} rounds x {a.local_epochs} local epochs, 4 clients/round, seed {a.seed}; "
          f"poisoned client {a.poison} (scale {a.scale:g}); clean update norms median {clip:.3g}, "
          f"max {max(norms):.3g}")
    print("| run | test mean MAE (N m) | rejected | epsilon at delta 1e-5 (against the server / released model) |")
    print("|---|---|---|---|")
    for r in results:
        eps = r["epsilon"]
        shown = f"{eps['against_server']:.3g} / {eps['released_model']:.3g}" if eps else ""
        print(f"| {r['name']} | {r['mae']:.4f} | {r['rejected'] or '-'} | {shown} |")
    print(f"| {results[0]['prior_name']} prior (no learning) | {results[0]['prior']:.4f} | | |")


if __name__ == "__main__":
    main()
