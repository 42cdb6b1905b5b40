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

    python benchmarks/bench_federated.py --client-round [--client-data DIR] [--repeats 3] [--local-epochs 10]

The clients' prepared-data cache instead: one client's round (``local.train_round``, the BRNN) in a
fresh process, as a Ray actor sees a client the first time (every actor, every ``study run``), with
the disk cache off (``IFL_HYBRID_DATA_CACHE=off``: the trajectories prepared again) and warm;
``--repeats`` fresh processes each, alternating, medians and their ratio; and the same process's
second round (the in-process cache) as the floor. The client: a robot folder (``--client-data``), by
default a paper-profile-like stand-in generated once (one random trajectory of 160 s at 500 Hz in the
p15_t70 workspace: ~12.8 k training windows, the paper's mean per client; ~100 s to generate).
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


STANDIN_S = 160.0
"""Seconds of the stand-in client's random trajectory: 16 k samples at 100 Hz, 80 % of them training."""


def _standin(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    from ifl_hybrid.sim.generator import SimConfig, generate_dataset

    out = Path(tempfile.gettempdir()) / f"bench-fed-client-{int(STANDIN_S)}s" / "robot"
    if not (out / "manifest.json").is_file():
        cfg = SimConfig(side="left", profile="paper", seed=0, workspaces=("p15_t70",), motions=("random",),
                        motion_params={"random": {"duration_s": STANDIN_S}})
        generate_dataset(out, config=cfg, progress=False, force=True)
    return out


def _worker_round(folder: str, epochs: int) -> None:
    """In a fresh process: two rounds of one client from the same global weights; prints their timings."""
    import torch

    from ifl_hybrid.federated.local import LocalTask, load_arm_cached, resolve_client, train_round
    from ifl_hybrid.models.hybrid import ModelConfig, build_model
    from ifl_hybrid.models.scaling import paper_scaling
    from ifl_hybrid.robot import RobotSpec
    from ifl_hybrid.training import TrainConfig

    torch.set_num_threads(1)
    from ifl_hybrid.config.federation import FederationConfig

    task = LocalTask(model=ModelConfig("brnn").to_dict(), train=TrainConfig(epochs=epochs, threads=1).to_dict(),
                     federation=FederationConfig(validate=False).to_dict())
    model = build_model(ModelConfig("brnn"), paper_scaling(load_arm_cached(RobotSpec())), seed=0)
    arrays = {k: v.detach().numpy().copy() for k, v in model.state_dict().items()}
    spec, _ = resolve_client({"data-dir": folder}, None, None)
    out, windows = [], 0
    for _ in range(2):
        res = train_round(task, spec, arrays)
        m, windows = res.metrics, res.windows
        out.append({"round_s": m["seconds"], "train_s": m["train-seconds"],
                    "before_train_s": m["t-train"] - m["t-start"]})
    print(json.dumps({"first": out[0], "second": out[1], "windows": int(windows)}))


def client_round_bench(args: argparse.Namespace) -> None:
    """First round of a client in a fresh process with the prepared-data cache off and warm (see the module)."""
    import subprocess
    import sys

    folder = _standin(args.client_data)
    cache = Path(tempfile.mkdtemp(prefix="bench-prepared-"))
    runs: dict[str, list[dict]] = {"off": [], "warm": []}
    for i in range(args.repeats + 1):  # the first "warm" run fills the cache and is not counted
        for mode in ("off", "warm"):
            if i == 0 and mode == "off":
                continue
            env = os.environ | {"IFL_HYBRID_DATA_CACHE": "off" if mode == "off" else str(cache)}
            res = subprocess.run([sys.executable, __file__, "--worker-round", str(folder), "--local-epochs",
                                  str(args.local_epochs)], env=env, capture_output=True, text=True, check=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            if i > 0:
                runs[mode].append(r)
                print(json.dumps({"mode": mode, **r}), flush=True)

    def med(mode: str, which: str, key: str) -> float:
        return statistics.median(r[which][key] for r in runs[mode])

    off, warm, floor = med("off", "first", "round_s"), med("warm", "first", "round_s"), med("warm", "second", "round_s")
    windows = runs["warm"][0]["windows"]
    print(f"\nBRNN client, {windows} training windows, {args.local_epochs} local epochs, batch 1024, 1 thread; "
          f"medians of {args.repeats} fresh processes; load {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'first round in a process':<40} {'round s':>8} {'before training s':>18} {'training s':>11}")
    for label, mode, which in (("disk cache off (prepared again)", "off", "first"),
                               ("disk cache warm", "warm", "first"),
                               ("second round, same process", "warm", "second")):
        print(f"{label:<40} {med(mode, which, 'round_s'):8.2f} {med(mode, which, 'before_train_s'):18.2f} "
              f"{med(mode, which, 'train_s'):11.2f}")
    print(f"ratio warm / off: {warm / off:.3f}; warm / same-process floor: {warm / floor:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", help="quick dataset folder (default: generate one)")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--local-epochs", type=int, default=10)
    ap.add_argument("--model", default="hybrid")
    ap.add_argument("--setups", default="1x1,2x1,2x2", help="CPUsxThreads per client, comma separated")
    ap.add_argument("--out", help="folder for the runs (default: temporary)")
    ap.add_argument("--client-round", action="store_true", help="benchmark the clients' prepared-data cache instead")
    ap.add_argument("--client-data", help="--client-round: a robot folder (default: the generated stand-in)")
    ap.add_argument("--repeats", type=int, default=3, help="--client-round: fresh processes per mode")
    ap.add_argument("--worker-round", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker_round:
        _worker_round(args.worker_round, args.local_epochs)
        return
    if args.client_round:
        client_round_bench(args)
        return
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
