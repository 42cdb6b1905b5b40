"""K clients' local training as one batched model: ``train_batched(models, trains, cfgs)``.

Each of the K models is trained exactly as ``training.train_local`` would train it alone:
its own windows, its own ``cfg.seed``-generated shuffle (one ``randperm`` per epoch from its
own generator), its own batches, its own Adam (optionally carried on: ``optimizer_states``),
its own FedProx reference and mu, and its own number of steps (``epochs x ceil(windows /
batch)``). What is shared is the arithmetic: the K models' parameters are stacked along a
leading client axis (K copies of every tensor), and one step runs

- one gather of every active client's batch, padded to the largest batch of the step with
  copies of its first window that carry zero loss weight (so they add nothing to a gradient);
- one ``BiGRUFunction`` over 2K "directions" (client-major: client k's forward and backward
  GRU are directions 2k and 2k + 1): the native CPU kernels or the bmm recurrence on CUDA,
  both of which batch over their leading axis already;
- one batched linear head (``baddbmm``), the loss as the sum of the clients' own MSEs (each
  client's gradient is that of its own MSE: the parameters are disjoint);
- one Adam update of the stacked tensors with per-client step counts, written as
  torch.optim.Adam's single-tensor update; a client whose steps are done (fewer windows) is
  masked: neither its weights nor its moments nor its step count change any more.

The results equal the sequential ``train_local`` to float32 rounding
(tests/test_training_batched.py: weights after 2 epochs, 3 clients of different sizes, BRNN and
hybrid; native kernels and torch operations). The speed-up is meant for a device one client's batch
does not fill (a GPU; not measured yet); on this 2-core CPU, where the native kernels are already busy
with one client, it was about 1.2x (benchmarks/bench_batched.py, docs/federated.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import torch

from ifl_hybrid.data.windows import WindowSet
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models.brnn import BiGRUFunction, gru_kernel
from ifl_hybrid.models.hybrid import BRNNModel, EncodedWindows
from ifl_hybrid.training import (
    ADAM_KEYS,
    TrainConfig,
    TrainResult,
    _encode,
    adam_arrays,
    load_adam_arrays,
    prox_reference,
    resolve_device,
)

ADAM_BETAS = (0.9, 0.999)
"""torch.optim.Adam's defaults, which ``train_local`` uses."""
ADAM_EPS = 1e-8


def _check_alike(models: Sequence[BRNNModel], cfgs: Sequence[TrainConfig]) -> None:
    if not models:
        raise ConfigError("train_batched needs at least one model")
    if len(cfgs) != len(models):
        raise ConfigError(f"train_batched: {len(models)} models but {len(cfgs)} training configs")
    first = [tuple(p.shape) for p in models[0].parameters()]
    for k, m in enumerate(models):
        if type(m) is not type(models[0]) or [tuple(p.shape) for p in m.parameters()] != first:
            raise ConfigError(f"train_batched: model {k} ({type(m).__name__}) differs in kind or parameter shapes "
                              f"from model 0 ({type(models[0]).__name__}); batched clients share one architecture")
        if not all(p.requires_grad for p in m.parameters()):
            raise ConfigError(f"train_batched: model {k} has frozen parameters (not supported batched)")
    other = sorted({c.loss for c in cfgs} - {"mse"})
    if other:
        raise ConfigError(f"train_batched: train.loss {other[0]!r}; the batched trainer trains on MSE only "
                          f"(use client-trainer = sequential)")
    devices = {c.device for c in cfgs}
    if len(devices) > 1:
        raise ConfigError(f"train_batched: the clients ask for different devices {sorted(devices)}")


def _stacked_adam(models: Sequence[BRNNModel], states: Sequence[dict[str, np.ndarray] | None],
                  device: torch.device) -> tuple[list[torch.Tensor], list[torch.Tensor], torch.Tensor]:
    """Per-parameter moments (K, *shape) and per-client step counts (K, P) from each client's
    ``adam_arrays`` (validated by ``load_adam_arrays``; a missing entry: zero moments, step 0)."""
    params0 = list(models[0].parameters())
    m = [torch.zeros((len(models), *p.shape), device=device) for p in params0]
    v = [torch.zeros_like(t) for t in m]
    step = torch.zeros((len(models), len(params0)), dtype=torch.float64)
    for k, (model, st) in enumerate(zip(models, states, strict=True)):
        if not st:
            continue
        opt = torch.optim.Adam(list(model.parameters()))
        load_adam_arrays(opt, st)  # the same checks as train_local's
        for j, p in enumerate(model.parameters()):
            s = opt.state.get(p)
            if s:
                m[j][k] = s["exp_avg"].to(device)
                v[j][k] = s["exp_avg_sq"].to(device)
                step[k, j] = float(s["step"])
    return m, v, step


def _client_adam_arrays(model: BRNNModel, m: list[torch.Tensor], v: list[torch.Tensor], step: torch.Tensor,
                        k: int) -> dict[str, np.ndarray]:
    """Client k's Adam state in ``adam_arrays`` form (via a torch Adam over its parameters)."""
    params = list(model.parameters())
    opt = torch.optim.Adam(params)
    for j, p in enumerate(params):
        if step[k, j] > 0:
            opt.state[p] = {"step": torch.tensor(float(step[k, j]), dtype=torch.float32),
                            "exp_avg": m[j][k].detach().cpu().clone(), "exp_avg_sq": v[j][k].detach().cpu().clone()}
    out = adam_arrays(opt)
    assert all(name.rpartition("/")[2] in ADAM_KEYS for name in out)
    return out


def _batched_forward(stack: list[torch.Tensor], act: torch.Tensor, xd: torch.Tensor,
                     perm: torch.Tensor) -> torch.Tensor:
    """The active clients' BRNN outputs.

    Args:
        stack: stacked parameters [weight_ih (K, 2, 3H, F), weight_hh (K, 2, 3H, H), bias_ih (K, 2, 3H),
            bias_hh (K, 2, 3H), head.weight (K, n, 2H), head.bias (K, n)] (``BRNNModel.parameters()`` order).
        act: indices of the A active clients, (A,) int64.
        xd: their direction-stacked inputs with the ones column, (A, 2, S, B, F + 1).
        perm: the input-gate row order of BiGRUFunction, (3H,).
    Returns: scaled outputs (A, B, n).
    """
    w_ih, w_hh, b_ih, b_hh, w_o, b_o = (p.index_select(0, act) for p in stack)
    A, _, S, B, F1 = xd.shape
    H = w_hh.shape[-1]
    w_ia = torch.cat([w_ih, b_ih.unsqueeze(-1)], -1)[:, :, perm].transpose(-1, -2).reshape(2 * A, F1, 3 * H)
    h = BiGRUFunction.apply(xd.reshape(2 * A, S, B, F1), w_ia, w_hh.reshape(2 * A, 3 * H, H),
                            b_hh.reshape(2 * A, 3 * H), True)
    h = h.view(A, 2, B, H)
    return torch.baddbmm(b_o.unsqueeze(1), torch.cat([h[:, 0], h[:, 1]], -1), w_o.transpose(1, 2))


def train_batched(
    models: Sequence[BRNNModel],
    trains: Sequence[WindowSet | EncodedWindows],
    cfgs: Sequence[TrainConfig],
    *,
    global_weights: Sequence[Sequence[torch.Tensor] | None] | None = None,
    optimizer_states: Sequence[dict[str, np.ndarray] | None] | None = None,
) -> list[TrainResult]:
    """Train the K ``models`` in place, each on its ``trains[k]`` with ``cfgs[k]``, as one batched model.

    Args:
        models: K models of one kind and shape (BRNNModel or HybridModel), moved to the device.
        trains: each client's training windows (encoded here once by its own model).
        cfgs: each client's settings; ``epochs``, ``batch_size``, ``seed``, ``lr`` and ``prox_mu`` may
            differ, ``device`` must not (auto | cpu | cuda[:k]; cuda without a CUDA device: ConfigError).
        global_weights: per client, FedProx reference weights in ``model.parameters()`` order
            (None: the model's weights at the start, as in ``train_local``).
        optimizer_states: per client, Adam's state to start from (``TrainResult.optimizer_state``).
    Returns: per client a TrainResult as ``train_local`` returns it (history with the per-epoch
    ``train_loss``; no validation). ``seconds`` is the batched run's wall time, shared by all.
    """
    _check_alike(models, cfgs)
    K = len(models)
    if len(trains) != K:
        raise ConfigError(f"train_batched: {K} models but {len(trains)} training sets")
    states = list(optimizer_states) if optimizer_states is not None else [None] * K
    refs_in = list(global_weights) if global_weights is not None else [None] * K
    if len(states) != K or len(refs_in) != K:
        raise ConfigError(f"train_batched: optimizer_states and global_weights need one entry per model ({K})")
    device = resolve_device(cfgs[0].device)
    if cfgs[0].threads:
        torch.set_num_threads(int(cfgs[0].threads))
    for m in models:
        m.to(device)
    encs = [_encode(m, d, device, f"client {k} training") for k, (m, d) in enumerate(zip(models, trains, strict=True))]
    sizes = [len(e) for e in encs]
    for k, (n, c) in enumerate(zip(sizes, cfgs, strict=True)):
        if n == 0 and c.epochs > 0:
            raise DataFormatError(f"client {k}: no training windows (every trajectory shorter than a window, "
                                  f"or all in validation)")
    per_epoch = [math.ceil(n / c.batch_size) for n, c in zip(sizes, cfgs, strict=True)]
    steps = [c.epochs * s for c, s in zip(cfgs, per_epoch, strict=True)]
    params = [list(m.parameters()) for m in models]
    stack = [torch.stack([p[j].detach() for p in params]).clone().requires_grad_(True) for j in range(len(params[0]))]
    mu = torch.tensor([c.prox_mu for c in cfgs], dtype=stack[0].dtype, device=device)
    refs = None
    if any(c.prox_mu > 0 for c in cfgs):
        rows = [prox_reference(params[k], r, device, f"client {k}: ") for k, r in enumerate(refs_in)]
        refs = [torch.stack([row[j] for row in rows]) for j in range(len(stack))]
    m_adam, v_adam, step = _stacked_adam(models, states, device)
    gens = [torch.Generator().manual_seed(int(c.seed)) for c in cfgs]
    lr = torch.tensor([c.lr for c in cfgs], dtype=torch.float64)
    perm_rows = models[0].net._perm.to(device)
    results = [TrainResult(0, 0, 0.0, 0.0, gru_kernel=gru_kernel(models[0].net.hidden, device)) for _ in models]
    perms: list[torch.Tensor | None] = [None] * K
    totals = [0.0] * K
    n_out = models[0].net.n_outputs
    beta1, beta2 = ADAM_BETAS
    t0 = time.perf_counter()
    for s in range(max(steps, default=0)):
        active = [k for k in range(K) if s < steps[k]]
        idx, counts = [], []
        for k in active:
            i = s % per_epoch[k]
            if i == 0:
                perms[k] = torch.randperm(sizes[k], generator=gens[k]).to(device)
            b = perms[k][i * cfgs[k].batch_size: (i + 1) * cfgs[k].batch_size]  # type: ignore[index]
            idx.append(b)
            counts.append(int(b.shape[0]))
        B = max(counts)
        xs, ts, ws = [], [], []
        for k, b in zip(active, idx, strict=True):
            pad = torch.cat([b, b[:1].expand(B - b.shape[0])]) if b.shape[0] < B else b
            xd, centre_rows = encs[k].gather(pad)
            xs.append(xd)
            ts.append(encs[k].target[centre_rows])
            w = torch.zeros(B, device=device)
            w[: b.shape[0]] = 1.0 / (b.shape[0] * n_out)
            ws.append(w)
        act = torch.tensor(active, dtype=torch.int64, device=device)
        out = _batched_forward(stack, act, torch.stack(xs), perm_rows)
        per_client = ((out - torch.stack(ts)).pow(2) * torch.stack(ws)[:, :, None]).sum((1, 2))  # each its MSE
        loss = per_client.sum()
        if refs is not None:
            for p, ref in zip(stack, refs, strict=True):
                d = (p.index_select(0, act) - ref.index_select(0, act)).pow(2).flatten(1).sum(1)
                loss = loss + (0.5 * mu.index_select(0, act) * d).sum()
        for p in stack:
            p.grad = None
        loss.backward()
        with torch.no_grad():
            done = per_client.detach().cpu().tolist()
            mask = torch.zeros(K, dtype=torch.bool)
            mask[act.cpu()] = True
            step[mask] += 1
            for j, p in enumerate(stack):
                g = p.grad
                assert g is not None
                shape = (K,) + (1,) * (p.ndim - 1)
                keep = mask.to(device).view(shape)
                st = step[:, j]
                bc1 = 1 - beta1 ** st
                bc2_sqrt = (1 - beta2 ** st).sqrt()
                size = (lr / torch.where(st > 0, bc1, torch.ones_like(bc1))).to(p.dtype).to(device).view(shape)
                bc2s = torch.where(st > 0, bc2_sqrt, torch.ones_like(bc2_sqrt)).to(p.dtype).to(device).view(shape)
                m_new = m_adam[j].lerp(g, 1 - beta1)
                v_new = v_adam[j].mul(beta2).addcmul_(g, g, value=1 - beta2)
                denom = (v_new.sqrt() / bc2s).add_(ADAM_EPS)
                m_adam[j] = torch.where(keep, m_new, m_adam[j])
                v_adam[j] = torch.where(keep, v_new, v_adam[j])
                p.copy_(torch.where(keep, p - size * (m_new / denom), p))
        for k, val in zip(active, done, strict=True):
            totals[k] += val * counts[active.index(k)]
            if s % per_epoch[k] == per_epoch[k] - 1:
                rk = results[k]
                rk.epochs, rk.window_passes = rk.epochs + 1, rk.window_passes + sizes[k]
                rk.history.append({"epoch": rk.epochs, "train_loss": totals[k] / sizes[k],
                                   "window_passes": rk.window_passes})
                totals[k] = 0.0
    seconds = time.perf_counter() - t0
    with torch.no_grad():
        for k, model in enumerate(models):
            for j, p in enumerate(params[k]):
                p.copy_(stack[j][k])
            res = results[k]
            res.seconds = seconds
            res.windows_per_s = res.window_passes / seconds if seconds > 0 else 0.0
            res.optimizer_state = _client_adam_arrays(model, m_adam, v_adam, step, k)
    return results
