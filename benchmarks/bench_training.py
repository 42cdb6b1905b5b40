"""Training benchmarks: throughput of ``train_local`` against a plain loop, and time to accuracy.

    python benchmarks/bench_training.py throughput [--windows 16384] [--repeats 5] [--threads N] [--torch-ops]
    python benchmarks/bench_training.py kernels [--repeats 30] [--threads N]
    python benchmarks/bench_training.py tta --data DIR [--epochs 40] [--seed 0]
    python benchmarks/bench_training.py tta --runs BRNN_RUN HYBRID_RUN   (from two `ifl-hybrid train` runs)

throughput: windows per second of one epoch of ``train_local`` (the fused bidirectional
GRU: the native kernels of ifl_hybrid.native on the CPU; with --torch-ops also timed with
them off) and of a plain reference loop (two torch.nn.GRU, the same architecture and head,
the windows materialised as a (N, 25, 14) tensor, Adam 1e-3, batch 1024, MSE), measured
in the same process, alternating, after one warm-up epoch each; prints every repeat,
the medians, their ratio and the median of the per-repeat ratios (robust when other
processes load the machine now and then). Both run on the same windows (the real Valencia
recordings when found, else a synthetic motion). The machine's load average is printed
too: on a shared machine, other processes stall multi-threaded ops.

kernels: milliseconds per batch of the GRU forward (no grad) and forward + backward,
native kernels against the torch-operations version, with their GFLOP/s.

tta: window passes the hybrid needs to reach the pure BRNN's final validation MAE, as a
fraction of the BRNN's passes (epoch granularity, the same validation blocks).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ifl_hybrid import native
from ifl_hybrid.data import expand_paths
from ifl_hybrid.data.windows import DataConfig, PreparedTrajectory, prepare_files, split_windows
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.models.brnn import gru_kernel
from ifl_hybrid.robot import load_arm
from ifl_hybrid.training import TrainConfig, resolve_device, train_local

VALENCIA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "baxter-real-valencia2023"
FLOP_PER_WINDOW = 2 * 2 * (13 * 3 * 64 * 14 + 12 * 3 * 64 * 64) * 3 + 2 * 128 * 7 * 3
"""Multiply-adds x 2 of one training window pass (forward, input grad, weight grad; both GRUs and head)."""


class PlainBRNN(nn.Module):
    """The paper's BRNN written the plain way: two torch.nn.GRU and a linear head."""

    def __init__(self, features: int = 14, outputs: int = 7, hidden: int = 64) -> None:
        super().__init__()
        self.fwd = nn.GRU(features, hidden, batch_first=True)
        self.bwd = nn.GRU(features, hidden, batch_first=True)
        self.head = nn.Linear(2 * hidden, outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x.shape[1] // 2
        _, hf = self.fwd(x[:, : h + 1])
        _, hb = self.bwd(x[:, h:].flip(1))
        return self.head(torch.cat([hf[0], hb[0]], 1))


def plain_epoch(model: PlainBRNN, opt: torch.optim.Optimizer, x: torch.Tensor, y: torch.Tensor,
                batch: int, gen: torch.Generator) -> None:
    perm = torch.randperm(x.shape[0], generator=gen).to(x.device)
    for i in range(0, x.shape[0], batch):
        idx = perm[i : i + batch]
        loss = nn.functional.mse_loss(model(x[idx]), y[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()


def _windows(n_windows: int):
    arm = load_arm("baxter", side="left")
    if VALENCIA.is_dir():
        trajs = prepare_files(expand_paths([VALENCIA]), arm, 100.0)
        source = str(VALENCIA)
    else:
        rng = np.random.default_rng(0)
        t = np.arange(60_000) / 100.0
        q = 0.5 * np.sin(t[:, None] * rng.uniform(0.5, 2, 7))
        dq = np.gradient(q, axis=0) * 100
        trajs = [PreparedTrajectory("synthetic", q, dq, 10 * np.sin(q) + dq, 100.0)]
        source = "synthetic"
    split = split_windows(trajs, DataConfig(val_fraction=0.0), seed=0)
    ws = split.train.with_centres(split.train.centres[:n_windows])
    return arm, ws, source


def throughput(args: argparse.Namespace) -> dict:
    if args.threads:
        torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    arm, ws, source = _windows(args.windows)
    scaling = paper_scaling(arm)
    model = build_model(ModelConfig("brnn"), scaling, seed=0).to(device)
    enc = model.encode(ws, device)
    x = torch.as_tensor(scaling.scale_inputs(ws.q, ws.dq)[ws.rows()], device=device)  # (N, 25, 14)
    y = enc.target[enc.centres]
    plain = PlainBRNN().to(device)
    popt = torch.optim.Adam(plain.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    cfg = TrainConfig(epochs=1, batch_size=args.batch_size, device=str(device))

    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize()

    def time_plain() -> float:
        sync()
        t0 = time.perf_counter()
        plain_epoch(plain, popt, x, y, args.batch_size, gen)
        sync()
        return len(ws) / (time.perf_counter() - t0)

    def time_fused() -> float:
        sync()
        t0 = time.perf_counter()
        train_local(model, enc, cfg)
        sync()
        return len(ws) / (time.perf_counter() - t0)

    def time_torch_ops() -> float:
        with native.disabled():
            return time_fused()

    loops = {"plain": time_plain, "train_local": time_fused}
    if args.torch_ops:
        loops["train_local_torch_ops"] = time_torch_ops
    for f in loops.values():
        f()  # warm-up (and the native build, if not cached)
    kernel = gru_kernel(model.net.hidden, device)
    runs: dict[str, list[float]] = {k: [] for k in loops}
    for r in range(args.repeats):
        for k, f in loops.items():
            runs[k].append(f())
        print(f"repeat {r + 1}: " + "   ".join(f"{k} {v[-1]:9,.0f} windows/s" for k, v in runs.items()), flush=True)
    med = {k: statistics.median(v) for k, v in runs.items()}
    pair = statistics.median(f / p for f, p in zip(runs["train_local"], runs["plain"], strict=True))
    res = {
        "windows": len(ws), "source": source, "batch_size": args.batch_size, "device": str(device),
        "gru_kernel": kernel,
        "threads": torch.get_num_threads(), "cpu_count": os.cpu_count(), "loadavg_before": os.getloadavg(),
        "repeats": runs, "median_windows_per_s": med, "ratio": med["train_local"] / med["plain"],
        "median_paired_ratio": pair,
        "gflop_per_s": {k: v * FLOP_PER_WINDOW / 1e9 for k, v in med.items()}, "torch": torch.__version__,
    }
    print(f"median over {args.repeats} repeats ({len(ws)} windows, batch {args.batch_size}, {device}, "
          f"{res['threads']} threads): plain {med['plain']:,.0f} windows/s ({res['gflop_per_s']['plain']:.0f} "
          f"GFLOP/s), train_local {med['train_local']:,.0f} windows/s "
          f"({res['gflop_per_s']['train_local']:.0f} GFLOP/s, {kernel} GRU kernel); ratio {res['ratio']:.2f}x "
          f"(median of the per-repeat ratios {pair:.2f}x); load average before {res['loadavg_before'][0]:.2f}")
    return res


def kernels(args: argparse.Namespace) -> dict:
    """Milliseconds per batch of the BRNN's GRU forward and backward, native kernels vs torch operations."""
    if args.threads:
        torch.set_num_threads(args.threads)
    from ifl_hybrid.models import BRNN

    torch.manual_seed(0)
    net = BRNN(14, 7)
    xa = torch.rand(2, 13, args.batch_size, 15)
    xa[..., -1] = 1
    y = torch.rand(args.batch_size, 7)
    # multiply-adds x 2: forward input + hidden parts; backward dL/dh, both weight gradients
    flop_fwd = 2 * 2 * args.batch_size * (13 * 15 * 192 + 12 * 64 * 192)
    flop_bwd = flop_fwd + 2 * 2 * args.batch_size * 12 * 192 * 64

    def timed(f) -> float:
        for _ in range(3):
            f()
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return statistics.median(ts) * 1e3

    out: dict = {"batch_size": args.batch_size, "threads": torch.get_num_threads()}
    for name, ctx in (("native", None), ("torch_ops", native.disabled)):
        def forward() -> torch.Tensor:
            return net.forward_directions(xa)

        def step() -> None:
            net.zero_grad(set_to_none=True)
            nn.functional.mse_loss(forward(), y).backward()

        with ctx() if ctx else contextlib.nullcontext():
            if name == "native" and gru_kernel(64, "cpu") != "native":
                print("native kernels unavailable: skipped")
                continue
            with torch.no_grad():
                fwd = timed(forward)
            total = timed(step)
        out[name] = {"forward_ms": fwd, "forward_backward_ms": total,
                     "forward_gflop_per_s": flop_fwd / fwd / 1e6,
                     "forward_backward_gflop_per_s": (flop_fwd + flop_bwd) / total / 1e6}
        print(f"{name:9s}: forward {fwd:6.2f} ms ({flop_fwd / fwd / 1e6:5.0f} GFLOP/s), forward + backward "
              f"{total:6.2f} ms ({(flop_fwd + flop_bwd) / total / 1e6:5.0f} GFLOP/s) per batch of {args.batch_size}, "
              f"{out['threads']} threads, median of {args.repeats}", flush=True)
    return out


def _first_reaching(history: list[dict], level: float) -> dict | None:
    return next((h for h in history if h["val_mean_mae"] <= level), None)


def tta(args: argparse.Namespace) -> dict:
    if args.runs:
        hist = {k: json.loads((Path(p) / "metrics.json").read_text())["train"]["history"]
                for k, p in zip(("brnn", "hybrid"), args.runs, strict=True)}
    else:
        if args.threads:
            torch.set_num_threads(args.threads)
        arm = load_arm("baxter", side="left")
        paths = expand_paths(args.data or [VALENCIA])
        hist = {}
        for kind in ("brnn", "hybrid"):
            model = build_model(ModelConfig(kind), paper_scaling(arm), seed=args.seed)
            split = split_windows(prepare_files(paths, arm, 100.0, model.make_prior(arm)), DataConfig(),
                                  seed=args.seed)
            res = train_local(model, split.train, TrainConfig(args.epochs, seed=args.seed, device=args.device),
                              val=split.val, on_epoch=lambda h, k=kind: print(k, h, flush=True))  # type: ignore[misc]
            hist[kind] = res.history
    target = hist["brnn"][-1]["val_mean_mae"]
    reached = _first_reaching(hist["hybrid"], target)
    total = hist["brnn"][-1]["window_passes"]
    out = {"brnn_final_val_mean_mae": target, "brnn_window_passes": total,
           "hybrid_epoch": reached["epoch"] if reached else None,
           "hybrid_window_passes": reached["window_passes"] if reached else None,
           "fraction": reached["window_passes"] / total if reached else None,
           "hybrid_final_val_mean_mae": hist["hybrid"][-1]["val_mean_mae"]}
    print(f"BRNN final validation MAE {target:.3f} N m after {total:,} window passes; the hybrid reaches it "
          + (f"after epoch {out['hybrid_epoch']} ({out['hybrid_window_passes']:,} passes): "
             f"fraction {out['fraction']:.3f}" if reached else "never"))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("throughput")
    t.add_argument("--windows", type=int, default=16384, help="windows per epoch (default 16384)")
    t.add_argument("--repeats", type=int, default=5)
    t.add_argument("--batch-size", type=int, default=1024)
    t.add_argument("--threads", type=int, default=os.cpu_count())
    t.add_argument("--device", default="auto")
    t.add_argument("--torch-ops", action="store_true",
                   help="also time train_local with the native GRU kernels off (the torch-operations recurrence)")
    k = sub.add_parser("kernels")
    k.add_argument("--repeats", type=int, default=30)
    k.add_argument("--batch-size", type=int, default=1024)
    k.add_argument("--threads", type=int, default=os.cpu_count())
    a = sub.add_parser("tta")
    a.add_argument("--data", nargs="+")
    a.add_argument("--runs", nargs=2, metavar=("BRNN_RUN", "HYBRID_RUN"))
    a.add_argument("--epochs", type=int, default=40)
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--threads", type=int, default=os.cpu_count())
    a.add_argument("--device", default="auto")
    for q in (t, k, a):
        q.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = p.parse_args(argv)
    res = {"throughput": throughput, "kernels": kernels, "tta": tta}[args.what](args)
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
