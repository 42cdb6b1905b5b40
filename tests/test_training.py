"""The local training loop: FedProx term, evaluation metrics, determinism, bad settings."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from ifl_hybrid.data.windows import DataConfig, PreparedTrajectory, make_windows, split_windows
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.training import TrainConfig, evaluate, make_adam, proximal_term, resolve_device, train_local

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _synthetic(T: int = 400, seed: int = 0, prior: bool = False) -> PreparedTrajectory:
    """A smooth motion whose torque is a known function of q and dq."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / 100.0
    phase = rng.uniform(0, 2 * np.pi, 7)
    q = 0.5 * np.sin(1.3 * t[:, None] + phase)
    dq = 0.65 * np.cos(1.3 * t[:, None] + phase)
    tau = 8 * np.sin(q) + 2 * dq
    return PreparedTrajectory(f"syn{seed}", q, dq, tau, 100.0, 8 * np.sin(q) if prior else None)


def test_proximal_gradient_is_mu_times_distance_and_matches_finite_difference():
    rng = np.random.default_rng(0)
    w = [torch.tensor(rng.normal(size=s), dtype=torch.float64, requires_grad=True) for s in ((3, 4), (5,))]
    g = [torch.tensor(rng.normal(size=s), dtype=torch.float64) for s in ((3, 4), (5,))]
    mu = 0.75
    val = proximal_term(w, g, mu)
    expected = mu / 2 * sum(float(((a.detach() - b) ** 2).sum()) for a, b in zip(w, g, strict=True))
    np.testing.assert_allclose(val.detach().item(), expected)
    grads = torch.autograd.grad(val, w)
    eps = 1e-6
    for k, (wk, gk) in enumerate(zip(w, g, strict=True)):
        torch.testing.assert_close(grads[k], mu * (wk.detach() - gk))
        flat = wk.detach().reshape(-1)
        for i in range(flat.numel()):
            plus = [x.detach().clone() for x in w]
            minus = [x.detach().clone() for x in w]
            plus[k].view(-1)[i] += eps
            minus[k].view(-1)[i] -= eps
            fd = (proximal_term(plus, g, mu) - proximal_term(minus, g, mu)).item() / (2 * eps)
            assert abs(fd - grads[k].reshape(-1)[i].item()) < 1e-7


def test_proximal_term_pulls_weights_toward_the_global_model(left_arm):
    s = paper_scaling(left_arm)
    ws = make_windows([_synthetic(300)])
    target = [p.detach().clone() for p in build_model(ModelConfig("brnn"), s, seed=9).parameters()]

    def distance(mu: float) -> float:
        model = build_model(ModelConfig("brnn"), s, seed=0)
        train_local(model, ws, TrainConfig(epochs=3, lr=1e-2, batch_size=64, prox_mu=mu, device="cpu"),
                    global_weights=target)
        return float(sum(((p.detach() - t) ** 2).sum() for p, t in zip(model.parameters(), target, strict=True)))

    start = float(sum(((p.detach() - t) ** 2).sum() for p, t in
                      zip(build_model(ModelConfig("brnn"), s, seed=0).parameters(), target, strict=True)))
    free, prox = distance(0.0), distance(50.0)
    assert prox < 0.5 * start and prox < 0.5 * free


def test_r2_and_mae_against_a_hand_worked_example(left_arm):
    """Targets 1, 2, 3 and predictions 1, 2, 4 on every joint: MAE = 1/3,
    r^2 = 1 - 7 * 1 / (7 * ((1-2)^2 + 0 + (3-2)^2)) = 0.5 (around the *target* mean;
    with prediction and target swapped it would be 1 - 7 / (7 * 14/3) = 0.786)."""
    T = 27
    tau = np.zeros((T, 7))
    prior = np.zeros((T, 7))
    tau[12:15] = np.array([1.0, 2.0, 3.0])[:, None]
    prior[12:15] = np.array([1.0, 2.0, 4.0])[:, None]
    ws = make_windows([PreparedTrajectory("hand", np.zeros((T, 7)), np.zeros((T, 7)), tau, 100.0, prior)])
    assert ws.centres.tolist() == [12, 13, 14]
    model = build_model(ModelConfig("hybrid"), paper_scaling(left_arm), seed=0)
    with torch.no_grad():
        model.net.head.weight.zero_()
        model.net.head.bias.zero_()  # residual 0: the prediction is the prior
    rep = evaluate(model, ws)
    assert rep["r2_pooled"] == pytest.approx(0.5, abs=1e-12)
    assert rep["mean_mae"] == pytest.approx(1 / 3, abs=1e-12)
    assert set(rep["mae"]) == set(left_arm.short_joint_names) and rep["samples"] == 3


def test_same_seed_gives_identical_weights_and_training_learns(left_arm):
    s = paper_scaling(left_arm)
    split = split_windows([_synthetic(500, 1), _synthetic(400, 2)], DataConfig(), seed=0)

    def run(seed: int):
        model = build_model(ModelConfig("brnn"), s, seed=seed)
        res = train_local(model, split.train, TrainConfig(epochs=4, lr=3e-3, batch_size=128, seed=seed,
                                                          device="cpu"), val=split.val)
        return model, res

    (a, ra), (b, rb), (c, _) = run(0), run(0), run(1)
    for pa, pb, pc in zip(a.parameters(), b.parameters(), c.parameters(), strict=True):
        assert torch.equal(pa, pb)
        assert not torch.equal(pa, pc)
    assert ra.history == rb.history
    assert ra.history[-1]["train_loss"] < 0.5 * ra.history[0]["train_loss"]
    assert ra.window_passes == 4 * len(split.train) and ra.windows_per_s > 0
    assert ra.validation is not None and ra.validation["mean_mae"] == ra.history[-1]["val_mean_mae"]


def test_early_stopping_keeps_the_best_epoch_and_the_learning_rate_drops_by_its_rule(left_arm):
    """The best validation epoch's weights are kept, the run stops ``patience`` epochs after it, and the
    learning rate drops exactly when the rule says, replayed by hand from the recorded validation curve;
    without drops the run is the same up to the first one."""
    s = paper_scaling(left_arm)
    split = split_windows([_synthetic(500, 1), _synthetic(400, 2)], DataConfig(), seed=0)
    base = TrainConfig(epochs=40, lr=3e-2, batch_size=128, device="cpu", patience=6)

    def run(cfg: TrainConfig):
        model = build_model(ModelConfig("brnn"), s, seed=0)
        start = evaluate(model, split.val)["mean_mae"]
        return model, start, train_local(model, split.train, cfg, val=split.val)

    cfg = TrainConfig(**{**base.to_dict(), "lr_drop_patience": 2, "lr_drop_factor": 0.25})
    model, start, res = run(cfg)
    val = [start] + [h["val_mean_mae"] for h in res.history]
    best_epoch = int(np.argmin(val))
    assert res.best_epoch == best_epoch and evaluate(model, split.val)["mean_mae"] == pytest.approx(val[best_epoch])
    assert res.epochs == min(best_epoch + base.patience, base.epochs)
    lr, best, best_at, last_drop, drops = base.lr, start, 0, 0, 0
    for h in res.history:  # the rule, by hand: the lr each epoch trained with
        assert h["lr"] == pytest.approx(lr, rel=1e-12)
        e = h["epoch"]
        if h["val_mean_mae"] < best:
            best, best_at = h["val_mean_mae"], e
        elif e - best_at < base.patience and e - max(best_at, last_drop) >= 2:
            lr, last_drop, drops = lr * 0.25, e, drops + 1
    assert drops >= 1, "the run never dropped its learning rate: the test checks nothing"
    _, _, plain = run(base)
    assert all(h["lr"] == base.lr for h in plain.history)
    first_drop = next(h["epoch"] for h in res.history if h["lr"] < base.lr)
    assert [h["val_mean_mae"] for h in plain.history[: first_drop - 1]] == \
        [h["val_mean_mae"] for h in res.history[: first_drop - 1]]
    with pytest.raises(ConfigError, match="lr-drop-factor"):
        TrainConfig(lr_drop_factor=1.0)
    with pytest.raises(ConfigError, match="lr-drop-patience"):
        TrainConfig(lr_drop_patience=-1)


def test_weight_decay_shrinks_the_weights_by_hand():
    """train.weight-decay: AdamW's decoupled decay, worked by hand. With a zero gradient Adam's moments stay
    zero, so one step is the decay alone, w <- w (1 - lr wd); without the option the weights stay put."""
    w0 = torch.tensor([1.5, -0.25, 3.0])
    for wd, factor in ((0.0, 1.0), (0.1, 1 - 2e-3 * 0.1)):
        w = torch.nn.Parameter(w0.clone())
        opt = make_adam([w], TrainConfig(lr=2e-3, weight_decay=wd))
        assert isinstance(opt, torch.optim.AdamW) == (wd > 0)
        w.grad = torch.zeros_like(w)
        opt.step()
        assert torch.allclose(w.detach(), w0 * factor, rtol=0, atol=1e-6)
    for bad in (-0.1, 2.0, float("nan"), True):
        with pytest.raises(ConfigError, match="weight-decay"):
            TrainConfig(weight_decay=bad)


def test_drift_correction_adds_to_every_gradient_and_reports_the_loss_mean_gradient(left_arm):
    """SCAFFOLD's correction (``train_local(correction=...)``), by hand: three full-batch steps of a plain Adam
    on the loss's gradient plus the fixed correction give the same weights, and ``mean_gradient`` is the
    mean of the loss's own gradients (the correction not in it); an empty correction is a plain run, bit for
    bit; a correction naming no parameter is refused. Measured on an AMD EPYC (AVX-512): the weights equal,
    the mean gradients 7.5e-9 apart (the loop divides the sum once, the hand adds each step's share)."""
    from ifl_hybrid.training import encode_checked, loss_function

    s = paper_scaling(left_arm)
    ws = make_windows([_synthetic(300, 4)])
    cfg = TrainConfig(epochs=3, lr=1e-2, batch_size=100_000, device="cpu", seed=2)
    names = [k for k, _ in build_model(ModelConfig("brnn"), s, seed=0).named_parameters()]
    rng = np.random.default_rng(1)
    shapes = {k: tuple(p.shape) for k, p in build_model(ModelConfig("brnn"), s, seed=0).named_parameters()}
    corr = {k: rng.normal(scale=0.05, size=shapes[k]).astype(np.float32) for k in names[::2]}  # some, not all

    model = build_model(ModelConfig("brnn"), s, seed=0)
    res = train_local(model, ws, cfg, correction=corr)
    by_hand = build_model(ModelConfig("brnn"), s, seed=0)
    params = dict(by_hand.named_parameters())
    opt = torch.optim.Adam(params.values(), lr=cfg.lr)
    enc = encode_checked(by_hand, ws, torch.device("cpu"), "training")
    gen = torch.Generator().manual_seed(cfg.seed)
    raw = {k: torch.zeros_like(p) for k, p in params.items()}
    by_hand.train()
    for _ in range(cfg.epochs):
        xd, c = enc.gather(torch.randperm(len(enc), generator=gen))
        opt.zero_grad()
        loss_function(cfg.loss)(by_hand(xd), enc.target[c]).backward()
        for k, p in params.items():
            assert p.grad is not None
            raw[k] += p.grad / cfg.epochs
            if k in corr:
                p.grad += torch.as_tensor(corr[k])
        opt.step()
    assert res.mean_gradient is not None
    for k, p in model.named_parameters():
        torch.testing.assert_close(p.detach(), params[k].detach(), rtol=0, atol=1e-6)
        np.testing.assert_allclose(res.mean_gradient[k], raw[k].numpy(), rtol=0, atol=1e-7)
    plain = build_model(ModelConfig("brnn"), s, seed=0)
    assert train_local(plain, ws, cfg).mean_gradient is None
    moved = max(float((p.detach() - q.detach()).abs().max()) for p, q in zip(plain.parameters(), model.parameters(),
                                                                          strict=True))
    assert moved > 1e-3, "the correction changed nothing: the test checks nothing"
    empty = build_model(ModelConfig("brnn"), s, seed=0)
    assert set(train_local(empty, ws, cfg, correction={}).mean_gradient or {}) == set(names)
    for p, q in zip(plain.parameters(), empty.parameters(), strict=True):
        assert torch.equal(p, q)
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) nope"):
        train_local(build_model(ModelConfig("brnn"), s, seed=0), ws, cfg, correction={"nope": np.zeros(3)})
    with pytest.raises(ConfigError, match=re.escape(f"drift correction '{names[0]}'")):
        train_local(build_model(ModelConfig("brnn"), s, seed=0), ws, cfg, correction={names[0]: np.zeros(3)})


def test_weight_average_is_the_moving_average_of_the_trained_weights_by_hand(left_arm):
    """train.weight-average d: one optimizer step an epoch (a batch over every window), the trained weights
    recorded after each epoch equal a plain run's (the average does not touch training), and the model ends
    with their mean weighted d^(t-i) / sum (bias-corrected, the start weighs nothing), by hand; with early stopping the
    reported validation is the averaged weights' and the model holds them."""
    s = paper_scaling(left_arm)
    split = split_windows([_synthetic(500, 1), _synthetic(400, 2)], DataConfig(), seed=0)
    d = 0.6

    def run(cfg: TrainConfig):
        model = build_model(ModelConfig("brnn"), s, seed=0)
        trained = [[p.detach().clone() for p in model.parameters()]]
        res = train_local(model, split.train, cfg, val=split.val,
                          on_epoch=lambda _: trained.append([p.detach().clone() for p in model.parameters()]))
        return model, trained, res

    base = TrainConfig(epochs=4, lr=3e-2, batch_size=100_000, device="cpu")
    _, plain, _ = run(base)
    model, trained, res = run(TrainConfig(**{**base.to_dict(), "weight_average": d}))
    for a, b in zip(plain, trained, strict=True):  # the same steps, bit for bit (swapping weights is exact)
        for pa, pb in zip(a, b, strict=True):
            assert torch.equal(pa, pb)
    t = len(trained) - 1  # the steps' weights w_1..w_t, weighted d^(t-i) and normalised (the start weighs nothing)
    average = [sum(d ** (t - i) * (1 - d) * w[k] for i, w in enumerate(trained) if i) / (1 - d**t)
               for k in range(len(trained[0]))]
    moved = max(float((a - p).abs().max()) for a, p in zip(average, trained[-1], strict=True))
    assert moved > 1e-3, "the average equals the last weights: the test checks nothing"
    for p, a in zip(model.parameters(), average, strict=True):  # float32 recursion against the sum: 3e-8 measured
        torch.testing.assert_close(p.detach(), a, rtol=0, atol=1e-6)
    assert res.validation["mean_mae"] == pytest.approx(evaluate(model, split.val)["mean_mae"], rel=1e-12)
    stopping = TrainConfig(**{**base.to_dict(), "weight_average": 0.9, "batch_size": 64, "epochs": 12,
                              "patience": 3})
    model, _, res = run(stopping)
    assert res.best_epoch > 0
    assert evaluate(model, split.val)["mean_mae"] == pytest.approx(res.history[res.best_epoch - 1]["val_mean_mae"],
                                                                 rel=1e-12)
    for bad in (-0.1, 1.0, float("nan"), True):
        with pytest.raises(ConfigError, match="weight-average"):
            TrainConfig(weight_average=bad)
    with pytest.raises(ConfigError, match=r"train\.refit must be true or false"):
        TrainConfig(refit="yes")  # type: ignore[arg-type]


def test_hybrid_trains_on_the_residual(left_arm):
    split = split_windows([_synthetic(600, 3, prior=True)], DataConfig(), seed=0)
    model = build_model(ModelConfig("hybrid"), paper_scaling(left_arm), seed=0)
    before = evaluate(model, split.val)["mean_mae"]
    train_local(model, split.train, TrainConfig(epochs=5, lr=3e-3, batch_size=128, device="cpu"))
    assert evaluate(model, split.val)["mean_mae"] < before


def test_bad_settings_and_data_are_clear_errors(left_arm):
    for lr in (0.0, -1e-3, float("nan")):
        with pytest.raises(ConfigError, match="learning rate must be > 0"):
            TrainConfig(lr=lr)
    with pytest.raises(ConfigError, match="FedProx mu"):
        TrainConfig(prox_mu=-1)
    with pytest.raises(ConfigError, match="device must be"):
        TrainConfig(device="tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA device"):
            resolve_device("cuda")
    assert resolve_device("auto").type in ("cpu", "cuda")
    model = build_model(ModelConfig("brnn"), paper_scaling(left_arm), seed=0)
    enc = model.encode(make_windows([_synthetic(60)]))
    enc.rows[5, 3] = float("nan")
    with pytest.raises(DataFormatError, match="training data contain a non-finite value"):
        train_local(model, enc, TrainConfig(epochs=1, device="cpu"))


def test_persistent_optimizer_state_continues_adam_and_fresh_restarts_it(left_arm):
    """Full-batch steps: two calls of 2 epochs with Adam's state carried on equal one call of 4 epochs
    (the second call's Adam starts from the first's moments and step count); a fresh Adam differs."""
    s = paper_scaling(left_arm)
    ws = make_windows([_synthetic(300)])
    cfg = TrainConfig(epochs=2, lr=1e-2, batch_size=4096, device="cpu")

    def weights(m):
        return torch.cat([p.detach().reshape(-1) for p in m.parameters()])

    whole = build_model(ModelConfig("brnn"), s, seed=0)
    train_local(whole, ws, TrainConfig(epochs=4, lr=1e-2, batch_size=4096, device="cpu"))
    carried, fresh = build_model(ModelConfig("brnn"), s, seed=0), build_model(ModelConfig("brnn"), s, seed=0)
    first = train_local(carried, ws, cfg)
    train_local(fresh, ws, cfg)
    state = first.optimizer_state
    assert state is not None and float(state["0/step"]) == 2.0
    second = train_local(carried, ws, cfg, optimizer_state=state)
    train_local(fresh, ws, cfg)
    assert float(second.optimizer_state["0/step"]) == 4.0  # type: ignore[index]
    torch.testing.assert_close(weights(carried), weights(whole), rtol=1e-5, atol=1e-6)
    assert float((weights(fresh) - weights(whole)).abs().max()) > 1e-4
    assert "optimizer_state" not in first.to_dict()
    with pytest.raises(ConfigError, match="optimizer state"):
        train_local(build_model(ModelConfig("brnn"), s, seed=0), ws, cfg, optimizer_state={"0/exp_avg": np.zeros(3)})
