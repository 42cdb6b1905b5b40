"""Flower's per-round overhead against the clients' training time, and Ray's start-up.

    python benchmarks/bench_federated.py [--data DIR] [--rounds 8] [--local-epochs 10] [--model hybrid]
        [--setups 1x1,2x1,2x2] [--out DIR]

Runs a FedAvg simulation on the pool ``all`` of the quick simulated left-arm dataset
(generated into a temporary folder unless ``--data``) once per setup ``CxT``: C Ray CPUs
per client (on 2 cores, 1 -> two clients at a time, 2 -> one at a time) and T torch
threads per client. Per round (RUN/metrics.csv):

- round: wall time from sending the round's messages to the aggregated weights;
- clients busy: time at least one client was in its handler (union of intervals);
- Flower overhead = round - clients busy (messages, serialisation, Ray dispatch, polling),
  as a fraction of the round;
- training: time at least one client was in ``train_local``; round - training also
  counts the clients' own data loading (first selection of a client on an actor).

Prints per setup the start-up (Ray init, actors, first query round), the medians over
rounds 2..R (round 1 warms the actors), and the total wall time. The machine's load
average is printed too: the numbers are only as quiet as the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from ifl_hybrid.federated.runner import federated_config, run_federated
from ifl_hybrid.federated.state import load_state


def _dataset(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    from ifl_hybrid.sim import generate_dataset

    out = Path(tempfile.mkdtemp(prefix="bench-fed-")) / "quick"
    generate_dataset(out, side="left", profile="quick", seed=0, progress=False)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", help="quick dataset folder (default: generate one)")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--local-epochs", type=int, default=10)
    ap.add_argument("--model", default="hybrid")
    ap.add_argument("--setups", default="1x1,2x1,2x2", help="CPUsxThreads per client, comma separated")
    ap.add_argument("--out", help="folder for the runs (default: temporary)")
    args = ap.parse_args()
    os.environ.setdefault("FLWR_TELEMETRY_ENABLED", "0")
    os.environ.setdefault("FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION", "1")
    data = _dataset(args.data)
    root = Path(args.out or tempfile.mkdtemp(prefix="bench-fed-runs-"))
    results = []
    for setup in args.setups.split(","):
        cpus, threads = (int(x) for x in setup.split("x"))
        cfg = federated_config(data_dir=str(data), pool="all", strategy="fedavg", model=args.model,
                              rounds=args.rounds, local_epochs=args.local_epochs, seed=0, eval_every=args.rounds,
                              out=str(root / f"c{cpus}t{threads}"), client_cpus=float(cpus), threads=threads)
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        summary = run_federated(cfg, force=True)
        total = time.perf_counter() - t0
        rows = load_state(cfg.fed.out).rows[1:]

        def med(key: str, rows=rows) -> float:
            return statistics.median(float(r[key]) for r in rows)

        res = {"setup": setup, "client_cpus": cpus, "threads": threads, "startup_s": summary["startup_s"],
               "median_round_s": med("round_s"), "median_client_busy_s": med("client_busy_s"),
               "median_train_busy_s": med("client_train_busy_s"), "median_overhead_s": med("overhead_s"),
               "median_overhead_fraction": med("overhead_fraction"),
               "median_overhead_train_fraction": med("overhead_train_fraction"), "total_s": total,
               "test_mean_mae": summary["test"]["mean_mae"], "load_before": load0, "load_after": os.getloadavg()[0]}
        results.append(res)
        print(json.dumps(res), flush=True)
    print(f"\n{args.model}, pool all, 4 clients/round, {args.local_epochs} local epochs, rounds 2..{args.rounds} "
          f"(medians); machine: {os.cpu_count()} CPUs")
    print(f"{'setup':>6} {'start-up s':>10} {'round s':>8} {'busy s':>7} {'train s':>8} {'Flower s':>9} "
          f"{'Flower %':>9} {'+prep %':>8} {'total s':>8} {'load':>5}")
    for r in results:
        print(f"{r['setup']:>6} {r['startup_s']:10.1f} {r['median_round_s']:8.2f} {r['median_client_busy_s']:7.2f} "
              f"{r['median_train_busy_s']:8.2f} {r['median_overhead_s']:9.3f} "
              f"{100 * r['median_overhead_fraction']:9.1f} {100 * r['median_overhead_train_fraction']:8.1f} "
              f"{r['total_s']:8.1f} {r['load_after']:5.2f}")


if __name__ == "__main__":
    main()
