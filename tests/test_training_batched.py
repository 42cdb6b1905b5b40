"""The batched client trainer against the sequential one: same weights, Adam states and losses."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ifl_hybrid.data.windows import PreparedTrajectory, make_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import ModelConfig, brnn, build_model, paper_scaling
from ifl_hybrid.training import TrainConfig, train_local
from ifl_hybrid.training_batched import train_batched

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _client_windows(T: int, seed: int):
    """A smooth motion of T samples whose torque is a known function of q and dq (prior: its gravity-like part)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / 100.0
    phase = rng.uniform(0, 2 * np.pi, 7)
    q = 0.5 * np.sin(1.3 * t[:, None] + phase)
    dq = 0.65 * np.cos(1.3 * t[:, None] + phase)
    tau = 8 * np.sin(q) + 2 * dq + rng.normal(0, 0.1, q.shape)
    return make_windows([PreparedTrajectory(f"c{seed}", q, dq, tau, 100.0, 8 * np.sin(q))])


def _flat(model) -> np.ndarray:
    return np.concatenate([p.detach().cpu().numpy().ravel() for p in model.parameters()])


@pytest.mark.parametrize(("kind", "kernel"), [("brnn", "native"), ("hybrid", "native"), ("brnn", "torch")])
def test_batched_equals_sequential_for_clients_of_different_sizes(left_arm, kind, kernel, monkeypatch):
    """K = 3 clients of 151, 86 and 40 windows, batch 32 (5, 3 and 2 steps an epoch, last batches
    partial), 2 epochs, each its own seed; the second on the Huber loss, the third with a carried-on
    Adam state and FedProx mu.
    ``torch``: the GRU recurrence as torch operations (what runs on CUDA), native kernels off."""
    if kernel == "torch":
        monkeypatch.setattr(brnn, "_native_ops", lambda x, hidden: None)
        assert brnn.gru_kernel(64, "cpu") == "torch"
    s = paper_scaling(left_arm)
    data = [_client_windows(T, seed) for T, seed in ((175, 1), (110, 2), (64, 3))]
    assert [len(d) for d in data] == [151, 86, 40]
    warm = build_model(ModelConfig(kind), s, seed=5)
    state = train_local(warm, data[2], TrainConfig(epochs=1, batch_size=16, seed=9, device="cpu")).optimizer_state
    cfgs = [TrainConfig(epochs=2, lr=3e-3, batch_size=32, seed=10 + k, device="cpu", loss="huber" if k == 1 else "mse",
                        prox_mu=0.5 if k == 2 else 0.0) for k in range(3)]
    states = [None, None, state]
    seq, bat = ([build_model(ModelConfig(kind), s, seed=k) for k in range(3)] for _ in range(2))
    start = [_flat(m) for m in seq]
    seq_res = [train_local(m, d, c, optimizer_state=st) for m, d, c, st in zip(seq, data, cfgs, states, strict=True)]
    bat_res = train_batched(bat, data, cfgs, optimizer_states=states)
    for k in range(3):
        a, b = _flat(seq[k]), _flat(bat[k])
        assert np.abs(a - start[k]).max() > 1e-3  # training moved the weights
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-5, err_msg=f"client {k} ({kind})")
        assert bat_res[k].epochs == 2 and bat_res[k].window_passes == 2 * len(data[k])
        np.testing.assert_allclose([h["train_loss"] for h in bat_res[k].history],
                                   [h["train_loss"] for h in seq_res[k].history], rtol=1e-5)
        assert [{**h, "train_loss": 0} for h in bat_res[k].history] == \
            [{**h, "train_loss": 0} for h in seq_res[k].history]  # the same records (epoch, passes, lr)
        sa, sb = seq_res[k].optimizer_state, bat_res[k].optimizer_state
        assert sa is not None and sb is not None and sorted(sa) == sorted(sb)
        for name in sa:  # each state tensor to ADAM_STATE_RTOL of its own largest entry (not element-wise)
            scale = float(np.abs(sa[name]).max())
            np.testing.assert_allclose(sb[name], sa[name], rtol=0, atol=ADAM_STATE_RTOL * scale,
                                       err_msg=f"client {k} {name}")


def test_batched_drift_corrections_equal_the_sequential_ones(left_arm):
    """SCAFFOLD's corrections in the batched trainer: a client with a correction, one with an empty one (its
    first round) and one without give the sequential trainer's weights and mean gradients (none for the
    third). Measured on an AMD EPYC (AVX-512): weights 1.7e-7 apart, mean gradients 2.3e-7 of their largest entry."""
    s = paper_scaling(left_arm)
    data = [_client_windows(T, seed) for T, seed in ((175, 1), (110, 2), (64, 3))]
    rng = np.random.default_rng(0)
    corr = {k: rng.normal(scale=0.05, size=tuple(p.shape)).astype(np.float32)
            for k, p in build_model(ModelConfig("hybrid"), s, seed=0).named_parameters()}
    corrections = [corr, {}, None]
    cfgs = [TrainConfig(epochs=2, lr=3e-3, batch_size=32, seed=10 + k, device="cpu") for k in range(3)]
    seq, bat = ([build_model(ModelConfig("hybrid"), s, seed=k) for k in range(3)] for _ in range(2))
    seq_res = [train_local(m, d, c, correction=e) for m, d, c, e in zip(seq, data, cfgs, corrections, strict=True)]
    bat_res = train_batched(bat, data, cfgs, corrections=corrections)
    for k in range(3):
        np.testing.assert_allclose(_flat(bat[k]), _flat(seq[k]), rtol=1e-5, atol=1e-5, err_msg=f"client {k}")
        ga, gb = seq_res[k].mean_gradient, bat_res[k].mean_gradient
        if k == 2:
            assert ga is None and gb is None
            continue
        assert ga is not None and gb is not None and sorted(ga) == sorted(gb)
        for name in ga:
            np.testing.assert_allclose(gb[name], ga[name], rtol=0, atol=ADAM_STATE_RTOL * float(np.abs(ga[name]).max()),
                                       err_msg=f"client {k} {name}")


ADAM_STATE_RTOL = 2e-5
"""The batched and sequential Adam moments agree to this fraction of each state tensor's largest entry.
The two trainers sum the same float32 products in different orders, so an element near zero (a first
moment that changes sign) has no meaningful relative error: an element-wise rtol of 1e-4 failed on an
AVX2 machine (2 of 24,576 elements of one ``exp_avg``). Measured with this test's data on one Xeon,
AVX-512 and AVX2 builds (``-march=x86-64-v3``, ``ATEN_CPU_CAPABILITY=avx2``): at most 2.6e-6 (the
hybrid's third client, FedProx and a carried-on state); the weights differ by at most 2.2e-6 absolute."""


@pytest.mark.parametrize("kernel", ["native", "torch"])
def test_the_gru_under_vmap_equals_one_call_per_model(kernel, monkeypatch):
    """BiGRUFunction's vmap rule (K models folded into the direction axis): outputs and weight gradients
    equal K separate calls, with the input batched and shared (in_dims 0 and None). Measured on an AMD EPYC
    (AVX2), both kernels: bit-equal (each direction's recurrence is independent of the others); the
    tolerances leave room for another CPU's summation order of the weight gradients."""
    if kernel == "torch":
        monkeypatch.setattr(brnn, "_native_ops", lambda x, hidden: None)
    g = torch.Generator().manual_seed(0)
    K, S, B, F1, H = 3, 5, 7, 4, 16
    shapes = ((F1, 3 * H), (3 * H, H), (3 * H,))
    w = [(0.3 * torch.randn((K, 2, *shape), generator=g)).requires_grad_() for shape in shapes]
    for shared in (False, True):
        xa = torch.randn((2, S, B, F1) if shared else (K, 2, S, B, F1), generator=g)
        out = torch.func.vmap(brnn.bigru, in_dims=(None if shared else 0, 0, 0, 0))(xa, *w)
        grads = torch.autograd.grad(out.pow(2).sum(), w)
        for k in range(K):
            wk = [t[k].detach().requires_grad_() for t in w]
            ref = brnn.bigru(xa if shared else xa[k], *wk)
            torch.testing.assert_close(out[k], ref, rtol=1e-5, atol=1e-6)
            for got, want in zip(grads, torch.autograd.grad(ref.pow(2).sum(), wk), strict=True):
                torch.testing.assert_close(got[k], want, rtol=1e-4, atol=1e-5)


def test_batched_refuses_mixed_models_a_weight_average_and_an_absent_cuda(left_arm):
    s = paper_scaling(left_arm)
    ws = _client_windows(60, 0)
    models = [build_model(ModelConfig("brnn"), s, seed=0), build_model(ModelConfig("brnn", hidden=32), s, seed=0)]
    with pytest.raises(ConfigError, match="model 1"):
        train_batched(models, [ws, ws], [TrainConfig(epochs=1, device="cpu")] * 2)
    with pytest.raises(ConfigError, match=r"client 1 asks for train\.weight-average"):
        train_batched(models[:1] * 2, [ws, ws], [TrainConfig(epochs=1, device="cpu"),
                                                  TrainConfig(epochs=1, device="cpu", weight_average=0.9)])
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA device"):
            train_batched(models[:1], [ws], [TrainConfig(epochs=1, device="cuda")])
