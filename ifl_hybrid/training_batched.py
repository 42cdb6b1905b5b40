"""K clients' local training in one batched step: ``train_batched(models, trains, cfgs)``.

Each of the K models is trained as ``training.train_local`` would train it alone: its own windows,
its own ``cfg.seed``-generated shuffle (one ``randperm`` per epoch from its own generator), its own
batches, its own loss (``cfg.loss``), its own FedProx reference and mu (``training.proximal_term``),
its own ``torch.optim.Adam`` (``training.make_adam``, optionally carried on: ``optimizer_states``)
and its own number of steps (``epochs x ceil(windows / batch)``). What is shared is the forward
and backward pass of a step: ``torch.func.vmap`` runs the one model's forward
(``torch.func.functional_call`` of model 0 on each active client's parameters, stacked along a
leading client axis) over the K clients' batches, and one ``backward`` of the sum of the clients'
losses gives each client the gradient of its own loss (the parameters are disjoint). The GRU runs
as one ``BiGRUFunction`` call over 2K directions (its vmap rule folds the clients into the direction
axis, which the native CPU kernels and the CUDA bmm recurrence batch over already). The forward
reads no per-client buffer (the hybrid's linear stage enters through each client's encoded
windows), so model 0's buffers serve every client.

A step's batches are padded to the largest one with copies of a client's first window left out of
its loss; a client whose steps are done (fewer windows) drops out of the step, so neither
its weights nor its Adam state change any more.

The results equal the sequential ``train_local`` to float32 rounding (tests/test_training_batched.py:
weights after 2 epochs, 3 clients of different sizes, BRNN and hybrid, native kernels and torch
operations). What it buys is measured by benchmarks/bench_batched.py (docs/federated.md): on this
project's 2-core CPUs, where the native kernels are already busy with one client, little; it is
meant for a device one client's batch does not fill (a GPU, not measured yet).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import torch
from torch.func import functional_call, vmap

from ifl_hybrid.data.windows import WindowSet
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models.brnn import gru_kernel
from ifl_hybrid.models.hybrid import BRNNModel, EncodedWindows
from ifl_hybrid.training import (
    DriftCorrection,
    TrainConfig,
    TrainResult,
    adam_arrays,
    encode_checked,
    loss_function,
    make_adam,
    prox_reference,
    proximal_term,
    resolve_device,
)


def _check_alike(models: Sequence[BRNNModel], cfgs: Sequence[TrainConfig]) -> None:
    if not models:
        raise ConfigError("train_batched needs at least one model")
    if len(cfgs) != len(models):
        raise ConfigError(f"train_batched: {len(models)} models but {len(cfgs)} training configs")
    first = [(n, tuple(p.shape)) for n, p in models[0].named_parameters()]
    for k, m in enumerate(models):
        if type(m) is not type(models[0]) or [(n, tuple(p.shape)) for n, p in m.named_parameters()] != first:
            raise ConfigError(f"train_batched: model {k} ({type(m).__name__}) differs in kind or parameter shapes "
                              f"from model 0 ({type(models[0]).__name__}); batched clients share one architecture")
        if not all(p.requires_grad for p in m.parameters()):
            raise ConfigError(f"train_batched: model {k} has frozen parameters (not supported batched)")
    averaged = [k for k, c in enumerate(cfgs) if c.weight_average > 0]
    if averaged:
        raise ConfigError(f"train_batched: client {averaged[0]} asks for train.weight-average, which only the "
                          "sequential train_local keeps (batched clients: weight-average 0)")
    devices = {c.device for c in cfgs}
    if len(devices) > 1:
        raise ConfigError(f"train_batched: the clients ask for different devices {sorted(devices)}")


def train_batched(
    models: Sequence[BRNNModel],
    trains: Sequence[WindowSet | EncodedWindows],
    cfgs: Sequence[TrainConfig],
    *,
    global_weights: Sequence[Sequence[torch.Tensor] | None] | None = None,
    optimizer_states: Sequence[dict[str, np.ndarray] | None] | None = None,
    corrections: Sequence[dict[str, np.ndarray] | None] | None = None,
) -> list[TrainResult]:
    """Train the K ``models`` in place, each on its ``trains[k]`` with ``cfgs[k]``, in batched steps.

    Args:
        models: K models of one kind and shape (BRNNModel or HybridModel), moved to the device.
        trains: each client's training windows (encoded here once by its own model).
        cfgs: each client's settings; ``epochs``, ``batch_size``, ``seed``, ``lr``, ``loss`` and
            ``prox_mu`` may differ, ``device`` must not (auto | cpu | cuda[:k]; cuda without a CUDA
            device: ConfigError).
        global_weights: per client, FedProx reference weights in ``model.parameters()`` order
            (None: the model's weights at the start, as in ``train_local``).
        optimizer_states: per client, Adam's state to start from (``TrainResult.optimizer_state``).
        corrections: per client, SCAFFOLD's c - c_i (``train_local``'s ``correction``; None: none).
    Returns: per client a TrainResult as ``train_local`` returns it (history with the per-epoch
    ``train_loss``; no validation). ``seconds`` is the batched run's wall time, shared by all.
    """
    _check_alike(models, cfgs)
    K = len(models)
    if len(trains) != K:
        raise ConfigError(f"train_batched: {K} models but {len(trains)} training sets")
    states = list(optimizer_states) if optimizer_states is not None else [None] * K
    refs_in = list(global_weights) if global_weights is not None else [None] * K
    corr_in = list(corrections) if corrections is not None else [None] * K
    if len(states) != K or len(refs_in) != K or len(corr_in) != K:
        raise ConfigError(f"train_batched: optimizer_states, global_weights and corrections need one entry per "
                          f"model ({K})")
    device = resolve_device(cfgs[0].device)
    if cfgs[0].threads:
        torch.set_num_threads(int(cfgs[0].threads))
    for m in models:
        m.to(device)
        m.train()
    encs = [encode_checked(m, d, device, f"client {k} training")
            for k, (m, d) in enumerate(zip(models, trains, strict=True))]
    sizes = [len(e) for e in encs]
    for k, (n, c) in enumerate(zip(sizes, cfgs, strict=True)):
        if n == 0 and c.epochs > 0:
            raise DataFormatError(f"client {k}: no training windows (every trajectory shorter than a window, "
                                  f"or all in validation)")
    per_epoch = [math.ceil(n / c.batch_size) for n, c in zip(sizes, cfgs, strict=True)]
    steps = [c.epochs * s for c, s in zip(cfgs, per_epoch, strict=True)]
    params = [dict(m.named_parameters()) for m in models]
    refs = [prox_reference(list(p.values()), r, device, f"client {k}: ") if c.prox_mu > 0 else []
            for k, (p, r, c) in enumerate(zip(params, refs_in, cfgs, strict=True))]
    opts = [make_adam(list(p.values()), c, st) for p, c, st in zip(params, cfgs, states, strict=True)]
    drifts = [DriftCorrection(p, c, f"client {k}: ") if c is not None else None
              for k, (p, c) in enumerate(zip(params, corr_in, strict=True))]
    losses = [loss_function(c.loss) for c in cfgs]
    gens = [torch.Generator().manual_seed(int(c.seed)) for c in cfgs]
    base = models[0]

    def forward(stacked: dict[str, torch.Tensor], xd: torch.Tensor) -> torch.Tensor:
        return functional_call(base, stacked, (xd,))

    batched_forward = vmap(forward)
    results = [TrainResult(0, 0, 0.0, 0.0, gru_kernel=gru_kernel(base.net.hidden, device)) for _ in models]
    perms: list[torch.Tensor | None] = [None] * K
    totals = [0.0] * K
    t0 = time.perf_counter()
    for s in range(max(steps, default=0)):
        active = [k for k in range(K) if s < steps[k]]
        batches = []
        for k in active:
            i = s % per_epoch[k]
            if i == 0:
                perms[k] = torch.randperm(sizes[k], generator=gens[k]).to(device)
            batches.append(perms[k][i * cfgs[k].batch_size: (i + 1) * cfgs[k].batch_size])  # type: ignore[index]
        B = max(int(b.shape[0]) for b in batches)
        xs, ts = [], []
        for k, b in zip(active, batches, strict=True):
            pad = torch.cat([b, b[:1].expand(B - b.shape[0])]) if b.shape[0] < B else b
            xd, centre_rows = encs[k].gather(pad)
            xs.append(xd)
            ts.append(encs[k].target[centre_rows])
        stacked = {name: torch.stack([params[k][name] for k in active]) for name in params[0]}
        out = batched_forward(stacked, torch.stack(xs))  # (A, B, n) scaled outputs
        client_losses = torch.stack([losses[k](out[a, : b.shape[0]], ts[a][: b.shape[0]])  # padding left out
                                     for a, (k, b) in enumerate(zip(active, batches, strict=True))])
        total = client_losses.sum()
        for k in active:
            if refs[k]:
                total = total + proximal_term(list(params[k].values()), refs[k], cfgs[k].prox_mu)
            opts[k].zero_grad(set_to_none=True)
        total.backward()
        for k in active:
            drift = drifts[k]
            if drift is not None:
                drift.apply()
            opts[k].step()
        for k, b, val in zip(active, batches, client_losses.detach().cpu().tolist(), strict=True):
            totals[k] += val * int(b.shape[0])
            if s % per_epoch[k] == per_epoch[k] - 1:
                rk = results[k]
                rk.epochs, rk.window_passes = rk.epochs + 1, rk.window_passes + sizes[k]
                rk.history.append({"epoch": rk.epochs, "train_loss": totals[k] / sizes[k],
                                   "window_passes": rk.window_passes, "lr": float(opts[k].param_groups[0]["lr"])})
                totals[k] = 0.0
    seconds = time.perf_counter() - t0
    for res, opt, drift in zip(results, opts, drifts, strict=True):
        res.seconds = seconds
        res.windows_per_s = res.window_passes / seconds if seconds > 0 else 0.0
        res.optimizer_state = adam_arrays(opt)
        res.mean_gradient = drift.mean() if drift is not None else None
    return results
