"""The BRNN (fused bidirectional GRU against torch.nn.GRU) and the hybrid model."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from ifl_hybrid.data.windows import PreparedTrajectory, make_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import BRNN, HybridModel, ModelConfig, build_model, paper_scaling

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _reference(net: BRNN, x: torch.Tensor) -> tuple[torch.Tensor, list[nn.GRU], nn.Linear]:
    """The same network built from two torch.nn.GRU modules and the same head."""
    grus = []
    for sd in net.gru_state_dicts():
        g = nn.GRU(net.n_features, net.hidden, batch_first=True)
        g.load_state_dict(sd)
        grus.append(g)
    h = net.half_window
    _, hf = grus[0](x[:, : h + 1])
    _, hb = grus[1](x[:, h:].flip(1))
    head = nn.Linear(2 * net.hidden, net.n_outputs)
    head.load_state_dict(net.head.state_dict())
    return head(torch.cat([hf[0], hb[0]], 1)), grus, head


def test_parameter_count_is_the_papers():
    assert sum(p.numel() for p in BRNN(14, 7).parameters()) == 31_623


@pytest.mark.parametrize("features,window,batch", [(14, 25, 70), (21, 9, 5)])
def test_fused_gru_equals_torch_gru_forward_and_gradients(features, window, batch):
    torch.manual_seed(1)
    net = BRNN(features, 7, hidden=16 if features == 21 else 64, window=window)
    x = torch.rand(batch, window, features)
    y = torch.rand(batch, 7)
    out = net(x)
    ref, grus, head = _reference(net, x)
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-6)
    ((out - y) ** 2).mean().backward()
    ((ref - y) ** 2).mean().backward()
    for d, g in enumerate(grus):
        for mine, theirs in (("weight_ih", "weight_ih_l0"), ("weight_hh", "weight_hh_l0"),
                             ("bias_ih", "bias_ih_l0"), ("bias_hh", "bias_hh_l0")):
            torch.testing.assert_close(getattr(net, mine).grad[d], getattr(g, theirs).grad, rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(net.head.weight.grad, head.weight.grad, rtol=1e-4, atol=1e-7)


def test_buffers_are_not_shared_between_live_graphs():
    torch.manual_seed(2)
    net = BRNN(14, 7)
    x1, x2 = torch.rand(40, 25, 14), torch.rand(40, 25, 14)
    (net(x1).sum() + 2 * net(x2).sum()).backward()  # two forwards before one backward
    got = [p.grad.clone() for p in net.parameters()]  # type: ignore[union-attr]
    net.zero_grad()
    net(x1).sum().backward()  # one graph at a time: no buffer can be shared
    (2 * net(x2).sum()).backward()
    for g, p in zip(got, net.parameters(), strict=True):
        torch.testing.assert_close(g, p.grad, rtol=1e-5, atol=1e-6)
    out = net(x1)
    out.sum().backward(retain_graph=True)
    with pytest.raises(RuntimeError, match="backward ran twice"):
        out.sum().backward()
    with torch.no_grad():
        torch.testing.assert_close(net(x1), _reference(net, x1)[0], rtol=1e-5, atol=1e-6)


def test_hybrid_is_prior_plus_residual(left_arm):
    s = paper_scaling(left_arm)
    model = build_model(ModelConfig("hybrid"), s, seed=0)
    assert isinstance(model, HybridModel) and model.make_prior(left_arm).name == "prior+spring"
    rng = np.random.default_rng(0)
    T = 60
    q, dq = rng.uniform(-0.5, 0.5, (T, 7)), rng.uniform(-1, 1, (T, 7))
    prior = rng.uniform(-10, 10, (T, 7))
    tau = prior + rng.normal(0, 1, (T, 7))
    ws = make_windows([PreparedTrajectory("p", q, dq, tau, 100.0, prior)])
    pred = model.predict(ws)
    np.testing.assert_allclose(pred.prior, prior[ws.centres], rtol=1e-6)
    np.testing.assert_allclose(pred.torque, pred.prior + pred.residual)
    enc = model.encode(ws)
    with torch.no_grad():
        out = model(enc.gather(torch.arange(len(ws)))[0])
    np.testing.assert_allclose(pred.residual, out.numpy() * s.residual_max(), rtol=1e-5, atol=1e-6)
    # the residual target is (tau - prior) / r_max
    np.testing.assert_allclose(enc.target.numpy(), (tau - prior) / s.residual_max(), rtol=1e-5, atol=1e-6)
    # prior as input feature: 21 inputs
    pf = build_model(ModelConfig("hybrid", prior_feature=True), s, seed=0)
    assert pf.net.n_features == 21 and pf.encode(ws).rows.shape == (T, 22)
    with pytest.raises(ConfigError, match="needs the prior torque"):
        model.encode(make_windows([PreparedTrajectory("p", q, dq, tau, 100.0)]))


@pytest.mark.parametrize("kind,prior_feature", [("hybrid", False), ("hybrid", True), ("brnn", False)])
def test_relative_history_inputs_are_the_windows_change_from_their_centre(left_arm, kind, prior_feature):
    """model.history-gain g: each step reads [x_k, g (x_k - x_c)]; the batches the trainer gathers, the whole
    windows' ``window_features`` and a hand computation from the scaled rows agree, and the network sees them."""
    from ifl_hybrid.models import window_features

    s, g, L = paper_scaling(left_arm), 10.0, 25
    model = build_model(ModelConfig(kind, prior_feature=prior_feature, history_gain=g), s, seed=0)
    F = (3 if prior_feature else 2) * 7
    if kind == "brnn":     # the pure BRNN keeps the paper's inputs whatever the gain
        assert model.config.network_history_gain == 0 and model.net.n_features == F
        return
    assert model.net.n_features == 2 * F
    rng = np.random.default_rng(1)
    T = 70
    q, dq = rng.uniform(-0.5, 0.5, (T, 7)), rng.uniform(-1, 1, (T, 7))
    prior = rng.uniform(-10, 10, (T, 7)) if kind == "hybrid" else None
    ws = make_windows([PreparedTrajectory("p", q, dq, q * 0, 100.0, prior)], L)
    enc = model.encode(ws)
    assert enc.rows.shape == (T, F + 1)                   # the rows stay per sample: F doubles per window
    xd, _ = enc.gather(torch.arange(len(ws)))
    assert xd.shape == (2, L // 2 + 1, len(ws), 2 * F + 1) and torch.all(xd[..., -1] == 1)
    rows = enc.rows[:, :-1].double().numpy()
    wins = rows[ws.centres[:, None] + np.arange(-(L // 2), L // 2 + 1)[None, :]]          # (N, L, F)
    by_hand = np.concatenate([wins, g * (wins - wins[:, L // 2 : L // 2 + 1])], -1)
    full = window_features(torch.as_tensor(wins), g).numpy()
    np.testing.assert_allclose(full, by_hand, rtol=0, atol=1e-12)
    for d, offs in enumerate(model.net.direction_offsets().tolist()):
        for k, o in enumerate(offs):
            np.testing.assert_allclose(xd[d, k, :, :-1].double().numpy(), by_hand[:, L // 2 + o], rtol=1e-6, atol=1e-5)
    assert np.abs(by_hand[..., F:]).max() > 1.0         # the change, at the network's scale
    with torch.no_grad():                                 # the network reads them: whole windows == gathered
        np.testing.assert_allclose(model.net(torch.as_tensor(full, dtype=torch.float32)).numpy(),
                                   model(xd).numpy(), rtol=1e-5, atol=1e-6)
    with pytest.raises(ConfigError, match=r"model\.history-gain"):
        ModelConfig("hybrid", history_gain=-1.0)


def test_model_config_errors(left_arm):
    with pytest.raises(ConfigError, match="unknown model kind"):
        ModelConfig("lstm")
    with pytest.raises(ConfigError, match=r"model\.prior-feature needs the hybrid"):
        ModelConfig("brnn", prior_feature=True)
    model = build_model(ModelConfig("brnn"), paper_scaling(left_arm))
    six = PreparedTrajectory("six", np.zeros((30, 6)), np.zeros((30, 6)), np.zeros((30, 6)), 100.0)
    with pytest.raises(ConfigError, match="7 joints, the data have 6"):
        model.encode(make_windows([six]))


def test_seeded_init_is_reproducible(left_arm):
    s = paper_scaling(left_arm)
    a, b = build_model(ModelConfig("brnn"), s, seed=4), build_model(ModelConfig("brnn"), s, seed=4)
    c = build_model(ModelConfig("brnn"), s, seed=5)
    for pa, pb, pc in zip(a.parameters(), b.parameters(), c.parameters(), strict=True):
        assert torch.equal(pa, pb) and not torch.equal(pa, pc)


def test_quasi_static_prior_leaves_out_the_inertial_term(left_arm):
    from ifl_hybrid.prior.choice import PriorConfig

    s = paper_scaling(left_arm)
    pcfg = PriorConfig("nominal-no-accel")
    assert PriorConfig.from_dict(pcfg.to_dict()) == pcfg
    prior = build_model(ModelConfig("hybrid"), s, prior=pcfg).make_prior(left_arm)
    full = build_model(ModelConfig("hybrid"), s).make_prior(left_arm)
    rng = np.random.default_rng(1)
    q, dq, ddq = (rng.uniform(-0.5, 0.5, (4, 7)) for _ in range(3))
    np.testing.assert_allclose(prior.torque(q, dq, ddq), full.torque(q, dq, np.zeros_like(ddq)))  # type: ignore[union-attr]
    assert prior.name == "prior+spring (ddq=0)"  # type: ignore[union-attr]
    with pytest.raises(ConfigError, match=r"prior\.kind: unknown prior 'nominal-no-acc'"):
        PriorConfig("nominal-no-acc")
    with pytest.raises(ConfigError, match="needs the prior's fitted parameters"):
        build_model(ModelConfig("hybrid"), s, prior=PriorConfig("identified"))
