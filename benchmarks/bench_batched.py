"""The batched client trainer against the sequential loop: windows per second of K clients' local training.

    python benchmarks/bench_batched.py [--clients 4] [--windows 4096] [--epochs 1] [--repeats 3]
                                       [--model brnn] [--threads N] [--device cpu|cuda|all]

Each repeat trains K fresh BRNNs (the paper's: 64 units, 14 inputs, 7 outputs; batch 1024, Adam 1e-3)
on K clients' own windows (synthetic smooth motions, ``--windows`` each), once one after the other
with ``training.train_local`` (what the Flower clients of a round do, one at a time on 2 cores) and
once in shared steps with ``training_batched.train_batched`` (``client-trainer = batched``: torch.func's
vmap of the one model over the clients' stacked parameters, each client's own Adam),
alternating, after one warm-up of each. It prints every repeat, the medians of the windows per
second (K x windows x epochs / wall time), their ratio and the median of the per-repeat ratios, and
the machine's load average (other processes share this CPU). ``--device all`` (the default) measures
the CPU, and CUDA when torch sees a device; when it does not, that is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch

from ifl_hybrid.data.windows import PreparedTrajectory, make_windows
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.models.brnn import gru_kernel
from ifl_hybrid.robot import load_arm
from ifl_hybrid.training import TrainConfig, train_local
from ifl_hybrid.training_batched import train_batched


def client_windows(n: int, seed: int):
    """n windows of a smooth synthetic motion (torque a known function of q, dq), client ``seed``."""
    rng = np.random.default_rng(seed)
    t = np.arange(n + 24) / 100.0
    phase, freq = rng.uniform(0, 2 * np.pi, 7), rng.uniform(0.5, 2.0, 7)
    q = 0.5 * np.sin(freq * t[:, None] + phase)
    dq = 0.5 * freq * np.cos(freq * t[:, None] + phase)
    tau = 8 * np.sin(q) + 2 * dq
    return make_windows([PreparedTrajectory(f"client{seed}", q, dq, tau, 100.0, 8 * np.sin(q))])


def measure(device: str, args: argparse.Namespace) -> None:
    """Print the repeats and medians of both trainers on ``device``."""
    scaling = paper_scaling(load_arm("baxter"))
    mcfg = ModelConfig(args.model)
    data = [client_windows(args.windows, k) for k in range(args.clients)]
    cfgs = [TrainConfig(epochs=args.epochs, batch_size=1024, seed=k, device=device) for k in range(args.clients)]
    passes = args.clients * args.windows * args.epochs

    def models():
        return [build_model(mcfg, scaling, seed=k).to(device) for k in range(args.clients)]

    def sync():
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    def sequential() -> float:
        ms = models()
        sync()
        t0 = time.perf_counter()
        for m, d, c in zip(ms, data, cfgs, strict=True):
            train_local(m, d, c)
        sync()
        return time.perf_counter() - t0

    def batched() -> float:
        ms = models()
        sync()
        t0 = time.perf_counter()
        train_batched(ms, data, cfgs)
        sync()
        return time.perf_counter() - t0

    print(f"device {device} ({gru_kernel(mcfg.hidden, device)} GRU kernel), {args.clients} clients x "
          f"{args.windows} windows x {args.epochs} epoch(s), model {args.model}, batch 1024, "
          f"torch threads {torch.get_num_threads()}, load average {os.getloadavg()[0]:.1f}", flush=True)
    sequential(), batched()  # warm-up: kernels built, buffers and caches filled
    seq, bat = [], []
    for r in range(args.repeats):
        seq.append(passes / sequential())
        bat.append(passes / batched())
        print(f"  repeat {r + 1}: sequential {seq[-1]:9.0f} windows/s   batched {bat[-1]:9.0f} windows/s   "
              f"ratio {bat[-1] / seq[-1]:.2f}", flush=True)
    ratios = [b / s for b, s in zip(bat, seq, strict=True)]
    print(f"  median: sequential {statistics.median(seq):.0f} windows/s, batched {statistics.median(bat):.0f} "
          f"windows/s; ratio of medians {statistics.median(bat) / statistics.median(seq):.2f}, median ratio "
          f"{statistics.median(ratios):.2f} (load average now {os.getloadavg()[0]:.1f})", flush=True)


def main(argv: list[str] | None = None) -> None:
    """Parse the flags and run the benchmark on the chosen devices."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--clients", type=int, default=4)
    p.add_argument("--windows", type=int, default=4096, help="windows per client")
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--model", choices=("brnn", "hybrid"), default="brnn")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: as set)")
    p.add_argument("--device", default="all", help="cpu | cuda[:k] | all (the CPU, and CUDA when available)")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    devices = ["cpu", "cuda"] if args.device == "all" else [args.device]
    for dev in devices:
        if dev.startswith("cuda") and not torch.cuda.is_available():
            print(f"device {dev}: not measured, torch {torch.__version__} sees no CUDA device on this machine")
            continue
        measure(dev, args)


if __name__ == "__main__":
    main()
