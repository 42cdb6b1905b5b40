"""The extra time of a secure training round: a federated simulation with and without ``--secure-aggregation``.

    PYTHONPATH=$PWD python benchmarks/bench_secure_rounds.py --data DIR [--clients 4,8,18] [--rounds 4]

For each number of clients per round K: two ``ifl-hybrid federate`` runs of a small pure BRNN (hidden 4,
one local epoch, batch 1,024, the nominal prior: no round 0) on pool ``all`` of a simulated dataset (18
clients), the same seed, plain and secure, one after the other in this process's machine. From each run's
metrics.csv: the median round time over rounds 2..R (round 1 starts the clients' processes) and the
clients' median busy time; the secure round's extra time is the difference of the medians, and the
ratio secure / plain. The secure round adds a describe exchange and SecAgg+'s four stages (setup, share
keys, collect = training, unmask), each a Flower message round, and the masks' arithmetic (about
0.2-1.6 s for 4-18 clients of 40,000 values in one process: bench_secure_aggregation.py).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def run(data: str, out: Path, clients: int, rounds: int, secure: bool) -> tuple[float, float, float]:
    """(median round s, median clients-busy s, wall s) of one run."""
    cmd = [sys.executable, "-m", "ifl_hybrid", "federate", "--data", data, "--pool", "all", "--model", "brnn",
           "--prior", "nominal", "--rounds", str(rounds), "--clients-per-round", str(clients), "--eval-every",
           str(rounds), "--hidden", "4", "--local-epochs", "1", "--batch-size", "1024", "--threads", "1",
           "--client-cpus", "1", "--no-validate", "--seed", "0", "--out", str(out), "--force",
           *(["--secure-aggregation"] if secure else [])]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"{out}: federate failed")
    rows = [r for r in csv.DictReader((out / "metrics.csv").open()) if int(r["round"]) >= 2]
    return (statistics.median(float(r["round_s"]) for r in rows),
            statistics.median(float(r["client_busy_s"]) for r in rows), wall)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="a simulated dataset folder (pool all: 18 clients)")
    p.add_argument("--out", default="/tmp/bench-secure-rounds")
    p.add_argument("--clients", default="4,8,18")
    p.add_argument("--rounds", type=int, default=4)
    a = p.parse_args()
    out = Path(a.out)
    print(f"load average {os.getloadavg()[0]:.1f}; pool all, pure BRNN (hidden 4), 1 local epoch, {a.rounds} rounds; "
          "medians over rounds 2..R")
    print("| clients a round | plain round s | secure round s | extra s | secure / plain "
          "| clients busy s (plain / secure) |")
    print("|---|---|---|---|---|---|")
    for k in (int(x) for x in a.clients.split(",")):
        plain = run(a.data, out / f"plain-{k}", k, a.rounds, False)
        secure = run(a.data, out / f"secure-{k}", k, a.rounds, True)
        print(f"| {k} | {plain[0]:.2f} | {secure[0]:.2f} | {secure[0] - plain[0]:+.2f} | {secure[0] / plain[0]:.2f} | "
              f"{plain[1]:.2f} / {secure[1]:.2f} |", flush=True)


if __name__ == "__main__":
    main()
