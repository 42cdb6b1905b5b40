"""The paper's BRNN: two 64-unit GRUs over the two halves of a window, and a linear head.

For a window of L = 2h + 1 samples (25), GRU "forward" reads samples 0 .. h in
order, GRU "backward" reads samples L-1 .. h in reverse; both end on the centre
sample h. Their last hidden states are concatenated (2 x 64) and a linear layer
maps them to the n outputs. Parameters (F = 14 inputs, n = 7): 2 x (3 x 64 x (14 +
64) + 2 x 3 x 64) + 128 x 7 + 7 = 31,623.

The GRU equations are torch.nn.GRU's (gate order r, z, n):

    r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
    z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
    n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
    h' = (1 - z) * n + z * h

and the weights are stored the same way, so ``gru_state_dicts`` gives each direction
as a torch.nn.GRU state dict. Training runs them through ``BiGRUFunction``, a
hand-written forward and backward of both directions (one input-bias trick: a ones
input column). On the CPU in float32 it calls the native kernels of
``ifl_hybrid.native`` (bigru_source.py: each thread runs tiles of 24 windows through all
steps in its own cache, register-blocked products and fused element-wise work, the
weight gradients summed per thread; about 2.5x the plain torch.nn.GRU loop, see
benchmarks/bench_training.py). Elsewhere (CUDA, other dtypes, hidden sizes other than
16/32/64/128, no C++ compiler) it runs the same recurrence as torch operations
batched over the 2 directions: one input projection for all steps, tanh as
2 sigmoid(2a) - 1, every per-step derivative factor computed in the forward pass so
that the backward step is one multiply and one GEMM, the weight gradients as one GEMM
over all steps, and work buffers reused between batches. Both equal torch.nn.GRU to
float32 rounding (tests/test_models.py, tests/test_native.py).
"""

from __future__ import annotations

import math
import threading

import torch
from torch import nn

HIDDEN = 64


class _BufferPool:
    """Work buffers kept between batches (the allocator would otherwise fault pages in every batch)."""

    def __init__(self) -> None:
        self._free: dict[tuple, list[torch.Tensor]] = {}
        self._lock = threading.Lock()

    def take(self, shape: tuple[int, ...], like: torch.Tensor) -> torch.Tensor:
        key = (shape, like.dtype, like.device)
        with self._lock:
            free = self._free.get(key)
            if free:
                return free.pop()
        return torch.empty(shape, dtype=like.dtype, device=like.device)

    def give(self, *tensors: torch.Tensor) -> None:
        with self._lock:
            for t in tensors:
                free = self._free.setdefault((tuple(t.shape), t.dtype, t.device), [])
                if len(free) < 2:
                    free.append(t)


_POOL = _BufferPool()


class BiGRUFunction(torch.autograd.Function):
    """Both GRU directions over their half windows; returns the last hidden states.

    Inputs:
        xa: direction-stacked inputs with a trailing ones column, shape (D, S, B, F + 1), D = 2
            directions (2K under ``torch.func.vmap`` over K models: the rule below folds the K models
            into the direction axis, which the kernels batch over already).
        w_ia: input weights with the input bias as last row, gate order (n, r, z), shape (D, F + 1, 3H).
        w_hh: hidden weights, gate order (r, z, n), shape (D, 3H, H).
        b_hh: hidden bias, shape (D, 3H).
    Outputs: the last hidden state of each direction, shape (D, B, H), then the work buffers the
    backward pass reads (not differentiable; ``bigru`` returns the first output only). What the
    backward pass needs is kept only when ``save`` and an input needs a gradient; otherwise the
    buffers go back to the pool at once.
    """

    @staticmethod
    def forward(xa, w_ia, w_hh, b_hh, save):
        """Last hidden states (D, B, H) of both directions and the work buffers (see the class docstring)."""
        ops = _native_ops(xa, w_hh.shape[2])
        if ops is not None:
            D, S, B, _F1 = xa.shape
            H = w_hh.shape[2]
            hs, sv = _POOL.take((D, S + 1, B, H), xa), _POOL.take((D, S, B, 4 * H), xa)
            ops.bigru_forward(xa, w_ia.contiguous(), w_hh.contiguous(), b_hh.contiguous(), hs, sv)
            return hs[:, S].clone(), hs, sv
        D, S, B, F1 = xa.shape
        H = w_hh.shape[2]
        x2 = xa.reshape(D, S * B, F1)
        gi = torch.bmm(x2, w_ia).view(D, S, B, 3 * H)  # (n, r, z) input parts + input bias
        hs = _POOL.take((D, S + 1, B, H), xa)  # hidden states, hs[:, 0] = 0
        fac = _POOL.take((D, S, B, 4 * H), xa)  # per step [P | R | Bz | Q], see below
        rzs = _POOL.take((D, S, B, 2 * H), xa)  # per step [r | z]
        gh, q = (_POOL.take((D, B, k * H), xa) for k in (3, 2))
        s, n, t1, t2 = (_POOL.take((D, B, k * H), xa) for k in (1, 1, 1, 2))
        one = torch.ones((), dtype=xa.dtype, device=xa.device)
        hs[:, 0].zero_()
        wt, bh = w_hh.transpose(1, 2), b_hh.unsqueeze(1)
        for t in range(S):
            h, g, f, rz = hs[:, t], gi[:, t], fac[:, t], rzs[:, t]
            if t:
                torch.baddbmm(bh, h, wt, out=gh)
            else:
                gh.copy_(bh.expand(D, B, 3 * H))
            torch.add(g[..., H:], gh[..., : 2 * H], out=rz).sigmoid_()
            r, z = rz[..., :H], rz[..., H:]
            torch.addcmul(g[..., :H], r, gh[..., 2 * H :], out=s).mul_(2).sigmoid_()
            torch.mul(s, 2, out=n).sub_(1)  # n = tanh(a_n) = 2 sigmoid(2 a_n) - 1
            torch.addcmul(rz, rz, rz, value=-1, out=q)  # [r (1 - r), z (1 - z)]
            torch.addcmul(one, n, n, value=-1, out=t1)  # 1 - n^2
            torch.addcmul(t1, t1, z, value=-1, out=f[..., :H])  # P = (1 - z)(1 - n^2) = dh'/da_n
            torch.mul(f[..., :H], r, out=f[..., 3 * H :])  # Q = P r = dh'/d(W_hn h + b_hn)
            torch.sub(h, n, out=t2[..., H:])  # d = h - n
            torch.mul(f[..., :H], gh[..., 2 * H :], out=t2[..., :H])
            torch.mul(t2, q, out=f[..., H : 3 * H])  # R = P gh_n r(1-r), Bz = d z(1-z)
            torch.addcmul(n, z, t2[..., H:], out=hs[:, t + 1])  # h' = n + z (h - n)
        _POOL.give(gh, q, s, n, t1, t2)
        return hs[:, S].clone(), hs, fac, rzs

    @staticmethod
    def setup_context(ctx, inputs, output):
        """Keep what the backward pass needs (the inputs and work buffers), or pool the buffers."""
        xa, _w_ia, w_hh, _b_hh, save = inputs
        buffers = output[1:]
        ctx.mark_non_differentiable(*buffers)
        ctx.set_materialize_grads(False)  # no zero-filled gradients of the buffers for the backward pass
        ctx.native_ops = _native_ops(xa, w_hh.shape[2])  # the backward pass runs the same version
        ctx.pooled = bool(save) and any(ctx.needs_input_grad)
        if ctx.pooled:
            ctx.save_for_backward(xa, w_hh, *buffers)
        else:
            _POOL.give(*buffers)

    @staticmethod
    def backward(ctx, dh, *_buffers):
        """Gradients of the inputs from the gradient ``dh`` of the last hidden states."""
        if not ctx.pooled:
            raise RuntimeError("BiGRUFunction: backward ran twice through one graph (retain_graph is not supported)")
        ctx.pooled = False
        if dh is None:  # the hidden states were not used (gradients are not materialised)
            dh = torch.zeros_like(ctx.saved_tensors[2][:, -1])
        if ctx.native_ops is not None:
            xa, w_hh, hs, sv = ctx.saved_tensors
            dw_ia, dw_hh, db_hh = ctx.native_ops.bigru_backward(dh.contiguous(), xa, w_hh.contiguous(), hs, sv)
            _POOL.give(hs, sv)
            return None, dw_ia, dw_hh, db_hh, None
        xa, w_hh, hs, fac, rzs = ctx.saved_tensors
        D, S1, B, H = hs.shape
        S = S1 - 1
        x2 = xa.reshape(D, S * B, xa.shape[-1])
        # per step [dL/da_n(input) | dL/da_r | dL/da_z | dL/da_n(hidden)] = dh * [P | R | Bz | Q]
        buf = _POOL.take((D, S, B, 4 * H), x2)
        dh = dh.contiguous()
        for t in reversed(range(S)):
            b = buf[:, t]
            torch.mul(dh.unsqueeze(2), fac[:, t].view(D, B, 4, H), out=b.view(D, B, 4, H))
            if t:
                dh = torch.baddbmm(dh * rzs[:, t, :, H:], b[..., H:], w_hh)
        g = buf.view(D, S * B, 4 * H)
        dw_ia = torch.bmm(x2.transpose(1, 2), g[..., : 3 * H])  # (D, F + 1, 3H), bias in the last row
        dw_hh = torch.bmm(g[:, B:, H:].transpose(1, 2), hs[:, 1:S].reshape(D, (S - 1) * B, H))
        db_hh = torch.cat([dw_ia[:, -1, H:], g[..., 3 * H :].sum(1)], 1)
        _POOL.give(hs, fac, rzs, buf)
        return None, dw_ia, dw_hh, db_hh, None

    @staticmethod
    def vmap(info, in_dims, xa, w_ia, w_hh, b_hh, save):
        """``torch.func.vmap`` over K models: their directions folded into one axis of 2K, one call."""
        k = info.batch_size

        def fold(t: torch.Tensor, dim: int | None) -> torch.Tensor:
            t = t.expand(k, *t.shape) if dim is None else t.movedim(dim, 0)
            return t.reshape(k * t.shape[1], *t.shape[2:]).contiguous()  # the native kernels read dense rows

        out = BiGRUFunction.apply(*(fold(t, d) for t, d in zip((xa, w_ia, w_hh, b_hh), in_dims[:4], strict=True)),
                                  save)
        return tuple(t.view(k, t.shape[0] // k, *t.shape[1:]) for t in out), (0,) * len(out)


def bigru(xa: torch.Tensor, w_ia: torch.Tensor, w_hh: torch.Tensor, b_hh: torch.Tensor) -> torch.Tensor:
    """``BiGRUFunction``'s last hidden states (D, B, H) (its inputs: see the class docstring)."""
    return BiGRUFunction.apply(xa, w_ia, w_hh, b_hh, torch.is_grad_enabled())[0]


NATIVE_HIDDEN = (16, 32, 64, 128)
"""Hidden sizes the native kernels are built for."""


def _native_ops(x: torch.Tensor, hidden: int):
    """The native kernels (ifl_hybrid.native) for CPU float32 tensors, else None (torch operations)."""
    if x.device.type != "cpu" or x.dtype != torch.float32 or hidden not in NATIVE_HIDDEN:
        return None
    from ifl_hybrid import native

    return native.bigru()


def gru_kernel(hidden: int, device: torch.device | str) -> str:
    """Which recurrence BiGRUFunction runs for float32 on ``device``: ``native`` or ``torch``."""
    probe = torch.empty(0, device=device)
    return "native" if _native_ops(probe, hidden) is not None else "torch"


def _input_gate_order(h: int) -> torch.Tensor:
    """Row order (n, r, z) of the input weights inside BiGRUFunction."""
    return torch.cat([torch.arange(2 * h, 3 * h), torch.arange(0, 2 * h)])


class BRNN(nn.Module):
    """The bidirectional GRU network: scaled windows (B, L, F) -> scaled outputs (B, n_outputs).

    Attributes:
        weight_ih: (2, 3H, F); bias_ih: (2, 3H); weight_hh: (2, 3H, H); bias_hh: (2, 3H),
            index 0 the forward direction, 1 the backward one, gate rows (r, z, n).
        head: linear layer 2H -> n_outputs.
    """

    n_features: int
    n_outputs: int
    hidden: int
    window: int
    _perm: torch.Tensor

    def __init__(self, n_features: int, n_outputs: int, hidden: int = HIDDEN, window: int = 25) -> None:
        super().__init__()
        if window < 3 or window % 2 == 0:
            raise ValueError(f"window must be odd and >= 3, got {window}")
        self.n_features, self.n_outputs, self.hidden, self.window = n_features, n_outputs, hidden, window
        k = 1.0 / math.sqrt(hidden)
        self.weight_ih = nn.Parameter(torch.empty(2, 3 * hidden, n_features).uniform_(-k, k))
        self.weight_hh = nn.Parameter(torch.empty(2, 3 * hidden, hidden).uniform_(-k, k))
        self.bias_ih = nn.Parameter(torch.empty(2, 3 * hidden).uniform_(-k, k))
        self.bias_hh = nn.Parameter(torch.empty(2, 3 * hidden).uniform_(-k, k))
        self.head = nn.Linear(2 * hidden, n_outputs)
        self.register_buffer("_perm", _input_gate_order(hidden), persistent=False)

    @property
    def half_window(self) -> int:
        """Samples on each side of the centre (12 for 25): not ``half``, which is nn.Module's fp16 cast."""
        return self.window // 2

    def direction_offsets(self) -> torch.Tensor:
        """Sample offsets from the centre read by each direction at each step, shape (2, h + 1)."""
        h = self.half_window
        return torch.stack([torch.arange(-h, 1), torch.arange(h, -1, -1)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: scaled windows, shape (B, L, F) -> outputs (B, n_outputs)."""
        if x.ndim != 3 or x.shape[1] != self.window or x.shape[2] != self.n_features:
            raise ValueError(f"BRNN expects windows (B, {self.window}, {self.n_features}), got {tuple(x.shape)}")
        idx = self.direction_offsets().to(x.device) + self.half_window
        return self.forward_directions(x[:, idx].permute(1, 2, 0, 3))

    def forward_directions(self, xd: torch.Tensor) -> torch.Tensor:
        """xd: direction-stacked inputs (2, h + 1, B, F), or (2, h + 1, B, F + 1) whose last column is 1."""
        if xd.shape[-1] == self.n_features:
            xd = torch.cat([xd, xd.new_ones((*xd.shape[:-1], 1))], -1)
        w_ia = torch.cat([self.weight_ih, self.bias_ih.unsqueeze(-1)], -1)[:, self._perm].transpose(1, 2)
        # w_ia stays a transposed view (MKL was never slower with it, once 2x faster, than with a copy)
        h = bigru(xd.contiguous(), w_ia, self.weight_hh, self.bias_hh)
        return self.head(torch.cat([h[0], h[1]], 1))

    def gru_state_dicts(self) -> list[dict[str, torch.Tensor]]:
        """Each direction as a torch.nn.GRU(F, H, batch_first=True) state dict [forward, backward];
        the backward GRU reads the window's last h + 1 samples in reverse order."""
        return [{"weight_ih_l0": self.weight_ih[d].detach().clone(), "weight_hh_l0": self.weight_hh[d].detach().clone(),
                 "bias_ih_l0": self.bias_ih[d].detach().clone(), "bias_hh_l0": self.bias_hh[d].detach().clone()}
                for d in range(2)]


@torch.no_grad()
def block_diagonal(nets: list[BRNN], gains: list[torch.Tensor]) -> BRNN:
    """One BRNN of K x H units whose output is ``sum_k gains[k] * nets[k](x)`` (``gains[k]`` per output, (n,)).

    Every member reads the same inputs, so the wide input weights are the members' stacked within each
    gate block (r, z, n); the recurrent weights are block-diagonal (member k's units see only their own
    state: the zero blocks keep the members independent through every step); the head reads each
    member's forward and backward units with that member's weights times its gain, and its bias is the
    gained sum of theirs. Exact up to float rounding (the same products, summed in another order)."""
    if not nets or len(gains) != len(nets):
        raise ValueError(f"block_diagonal: {len(nets)} networks and {len(gains)} gains")
    f, n, h, L = nets[0].n_features, nets[0].n_outputs, nets[0].hidden, nets[0].window
    if any((m.n_features, m.n_outputs, m.hidden, m.window) != (f, n, h, L) for m in nets):
        raise ValueError("block_diagonal: the networks differ in inputs, outputs, units or window")
    k = len(nets)
    wide = BRNN(f, n, k * h, L).to(dtype=nets[0].weight_ih.dtype)
    wide.weight_hh.zero_()
    head_w = torch.zeros_like(wide.head.weight)
    head_b = torch.zeros_like(wide.head.bias)
    for i, (m, g) in enumerate(zip(nets, gains, strict=True)):
        g = torch.as_tensor(g, dtype=head_w.dtype).reshape(n)
        for gate in range(3):
            rows, src = slice(gate * k * h + i * h, gate * k * h + (i + 1) * h), slice(gate * h, (gate + 1) * h)
            wide.weight_ih[:, rows] = m.weight_ih[:, src]
            wide.bias_ih[:, rows] = m.bias_ih[:, src]
            wide.bias_hh[:, rows] = m.bias_hh[:, src]
            wide.weight_hh[:, rows, i * h:(i + 1) * h] = m.weight_hh[:, src]
        for d in range(2):  # the head's columns: [forward units of every member, backward units of every member]
            head_w[:, d * k * h + i * h:d * k * h + (i + 1) * h] = g[:, None] * m.head.weight[:, d * h:(d + 1) * h]
        head_b += g * m.head.bias
    wide.head.weight.copy_(head_w)
    wide.head.bias.copy_(head_b)
    return wide
