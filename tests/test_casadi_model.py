"""CasADi forms: Pinocchio callbacks (values, Jacobians vs finite differences), BRNN/hybrid == torch."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import torch

from ifl_hybrid.control.casadi_model import model_function, prior_function, s1_spring_expr
from ifl_hybrid.control.pinocchio_callbacks import AbaCallback, RneaCallback
from ifl_hybrid.data.windows import PreparedTrajectory, make_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import HybridModel, ModelConfig, build_model, paper_scaling
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring

N_WIN, L, H = 24, 25, 12


def _windows(arm, seed: int = 0, N: int = N_WIN):
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.q_lower, arm.q_upper, (N, L, arm.n))
    dq = rng.uniform(-1.5, 1.5, (N, L, arm.n))
    ddq = rng.uniform(-3, 3, (N, L, arm.n))
    return q, dq, ddq


def _torch_float64(model, q, dq, ddq, prior):
    """The torch model in float64 on the same windows: inputs scaled as the model's ``_inputs``, then decode."""
    s, n = model.scaling, model.scaling.n
    x = (np.concatenate([q, dq], -1) - s.input_low()) / s.input_range()
    P = None
    if prior is not None:
        P = prior.torque(q.reshape(-1, n), dq.reshape(-1, n), ddq.reshape(-1, n)).reshape(q.shape)
        if model.config.prior_feature:
            x = np.concatenate([x, s.scale_torque(P)], -1)
    if model.config.history_gain:  # the relative history, by hand: [x_k, g (x_k - x_centre)]
        x = np.concatenate([x, model.config.history_gain * (x - x[:, L // 2][:, None])], -1)
    m = model.double()
    base = None
    if P is not None:
        base = P[:, L // 2]
        if model.config.linear_stage:  # the stage's features of each window, by hand (models/linear_stage.py)
            c = L // 2
            angles = {"none": [], "sincos": [np.sin(q[:, c]), np.cos(q[:, c])], "linear": [q[:, c]]}[
                model.config.stage_angles]
            phi = np.concatenate([P[:, c], *angles, dq[:, c], np.tanh(dq[:, c] / 0.02), np.tanh(dq[:, c] / 0.2)]
                                 + [dq[:, c + k] - dq[:, c] for k in range(-c, c + 1) if k != 0]
                                 + [np.ones((q.shape[0], 1))], axis=1)
            base = base + phi @ model.stage_coef.numpy()
    with torch.no_grad():
        out = m.net(torch.as_tensor(x))
        return m.decode(out, None if base is None else torch.as_tensor(base)).numpy()


@pytest.mark.parametrize("kind,prior_feature,stage,gain", [
    ("brnn", False, False, 0.0), ("hybrid", False, False, 0.0), ("hybrid", True, False, 0.0),
    ("hybrid", False, "linear", 0.0), ("hybrid", False, "sincos", 10.0), ("hybrid", False, "none", 10.0),
    ("hybrid", True, False, 10.0)])
def test_casadi_model_equals_torch(left_arm, kind, prior_feature, stage, gain):
    angles = {"stage_angles": stage} if stage else {}
    model = build_model(ModelConfig(kind, hidden=H, prior_feature=prior_feature, linear_stage=bool(stage),
                                    history_gain=gain, **angles), paper_scaling(left_arm), seed=3)
    with torch.no_grad():  # random weights of a useful size: the outputs span tens of N m
        for p in model.parameters():
            p.mul_(4.0)
        g = torch.Generator().manual_seed(4)  # the test's own stream (build_model forks the global one)
        model.net.head.weight.uniform_(-1.0, 1.0, generator=g)  # the hybrid's head starts at zero: give it weights
        if stage:  # a stage of random coefficients (its scale 0.5 N m)
            assert isinstance(model, HybridModel)
            model.stage_coef.copy_(0.05 * torch.randn(model.stage_coef.shape, generator=g, dtype=torch.float64))
            model.stage_scale.fill_(0.5)
    prior = model.make_prior(left_arm)
    cm = model_function(model, prior)
    q, dq, ddq = _windows(left_arm)
    out = cm.evaluate(q, dq, ddq)
    ref = _torch_float64(model, q, dq, ddq, prior)
    assert np.abs(ref).max() > 5.0
    assert np.abs(out["tau"] - ref).max() < 1e-6
    np.testing.assert_allclose(out["tau"], out["prior"] + out["residual"], atol=1e-12)
    if kind == "hybrid":
        c = prior.torque(q[:, L // 2], dq[:, L // 2], ddq[:, L // 2])  # type: ignore[union-attr]
        assert np.abs(out["prior"] - c).max() < 1e-9
    # and the float32 torch model as trained and served (window set -> predict): float32 rounding only
    n = left_arm.n
    T = 40
    rng = np.random.default_rng(5)
    qs, dqs, ddqs = rng.uniform(-0.5, 0.5, (T, n)), rng.uniform(-1, 1, (T, n)), rng.uniform(-2, 2, (T, n))
    pr = prior.torque(qs, dqs, ddqs) if prior is not None else None
    ws = make_windows([PreparedTrajectory("x", qs, dqs, np.zeros((T, n)), 100.0, pr)], L)
    pred = model.float().predict(ws).torque
    rows = ws.rows()
    mine = cm.evaluate(ws.q[rows].astype(float), ws.dq[rows].astype(float), ddqs[rows])
    if kind == "hybrid":  # the window set stores the prior in float32: compare on the same prior
        mine["tau"] = mine["residual"] + ws.prior[ws.centres]  # type: ignore[index]
    assert np.abs(mine["tau"] - pred).max() < 2e-3


def _random_hybrid(arm, seed: int) -> HybridModel:
    """A hybrid with its angle-free stage and relative history, random weights and stage (outputs of tens of N m)."""
    model = build_model(ModelConfig("hybrid", hidden=H, linear_stage=True, stage_angles="none", history_gain=10.0),
                        paper_scaling(arm), seed=seed)
    assert isinstance(model, HybridModel)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(4.0)
        g = torch.Generator().manual_seed(seed + 100)
        model.net.head.weight.uniform_(-1.0, 1.0, generator=g)
        model.stage_coef.copy_(0.05 * torch.randn(model.stage_coef.shape, generator=g, dtype=torch.float64))
        model.stage_scale.copy_(0.2 + torch.rand(arm.n, generator=g, dtype=torch.float64))
    return model


def test_casadi_model_of_an_ensemble_is_the_mean_of_its_members(left_arm):
    """``average_members``: the CasADi model of the ensemble (one block-diagonal BiGRU of 3 x H units, the
    members' mean stage, their residual scales in its head) equals the mean of the members' float64 torch
    models, each computed by hand on the same windows (measured 8.7e-8 N m on torques of tens of N m: the
    gains rounded into the float32 head; 1e-6 asserted)."""
    from ifl_hybrid.models.ensemble import average_members

    members = [_random_hybrid(left_arm, s) for s in (3, 4, 5)]
    ens = average_members(members)
    assert ens.config.ensemble == 3 and ens.net.hidden == 3 * H
    prior = ens.make_prior(left_arm)
    q, dq, ddq = _windows(left_arm)
    out = model_function(ens, prior).evaluate(q, dq, ddq)
    refs = [_torch_float64(m, q, dq, ddq, prior) for m in members]
    assert np.abs(refs[0] - refs[1]).max() > 1.0
    assert np.abs(out["tau"] - np.mean(refs, 0)).max() < 1e-6
    with pytest.raises(ConfigError, match="share"):
        average_members([members[0], build_model(ModelConfig("hybrid", hidden=H), paper_scaling(left_arm), seed=1)])


def test_prior_function_and_spring_expression(left_arm):
    spring = S1Spring(k=9.9, offset=0.03)
    x = ca.SX.sym("q")
    f = ca.Function("s", [x], [s1_spring_expr(spring, x)])
    qs = np.linspace(-2.2, 1.1, 50)
    np.testing.assert_allclose(np.array(f.map(50)(qs)).ravel(), spring.torque(qs), atol=1e-12)
    prior = RigidBodyPrior(left_arm, S1Spring())
    cm = prior_function(prior)
    q, dq, ddq = _windows(left_arm, 1, 6)
    out = cm.evaluate(q, dq, ddq)
    np.testing.assert_allclose(out["tau"], prior.torque(q[:, 12], dq[:, 12], ddq[:, 12]), atol=1e-9)


def test_hybrid_needs_prior_and_matching_arm(left_arm):
    model = build_model(ModelConfig("hybrid", hidden=4), paper_scaling(left_arm), seed=0)
    with pytest.raises(ConfigError, match="needs its prior"):
        model_function(model)


def _fd_jacobian(f, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    return np.stack([(f(x + eps * e) - f(x - eps * e)) / (2 * eps) for e in np.eye(len(x))], axis=1)


@pytest.mark.parametrize("cls,ref", [(RneaCallback, pin.rnea), (AbaCallback, pin.aba)])
def test_callback_values_and_jacobians(left_arm, cls, ref):
    model, data = left_arm.model, left_arm.model.createData()
    cb = cls(model)
    rng = np.random.default_rng(2)
    args = [rng.uniform(left_arm.q_lower, left_arm.q_upper), rng.normal(size=7), rng.normal(size=7) * 3]
    np.testing.assert_allclose(np.array(cb(*args)).ravel(), ref(model, data, *args), atol=1e-12)
    np.testing.assert_allclose(np.array(cb.eval([ca.DM(a) for a in args])[0]).ravel(),  # the DM fallback
                               ref(model, data, *args), atol=1e-12)
    X = [ca.MX.sym(s, 7) for s in ("a", "b", "c")]
    y = cb(*X)
    jac = ca.Function("J", X, [ca.jacobian(y, x) for x in X])
    blocks = jac(*args)
    dm_path = cb._jac.eval([ca.DM(a) for a in args] + [ca.DM.zeros(7)])  # the Jacobian's DM fallback
    for J, J_dm in zip(blocks, dm_path, strict=True):
        np.testing.assert_allclose(np.array(J), np.array(J_dm), atol=1e-12)
    for k, J in enumerate(blocks):
        def g(z, k=k):
            a = list(args)
            a[k] = z
            return ref(model, data, *a)

        fd = _fd_jacobian(g, args[k])
        np.testing.assert_allclose(np.array(J), fd, atol=1e-5 * max(1.0, np.abs(fd).max()))


def test_hybrid_function_jacobian_matches_finite_differences(left_arm):
    """Through the GRU expressions and the RNEA callback's analytic Jacobian at once."""
    model = build_model(ModelConfig("hybrid", hidden=6), paper_scaling(left_arm), seed=4)
    cm = model_function(model, model.make_prior(left_arm))
    q, dq, ddq = (a[0] for a in _windows(left_arm, 3, 1))
    Q = ca.MX.sym("q", 7, L)
    tau = cm.function(Q, dq.T, ddq.T)[0]
    J = np.array(ca.Function("J", [Q], [ca.jacobian(tau, ca.vec(Q))])(q.T))

    def f(v):
        return np.array(cm.function(v.reshape((7, L), order="F"), dq.T, ddq.T)[0]).ravel()

    x0 = q.T.reshape(-1, order="F")  # vec(Q), column-major like casadi's
    cols = np.r_[7 * 10: 7 * 14]  # samples 10..13 around the centre (the prior reads sample 12)
    eye = np.eye(len(x0))
    fd = np.stack([(f(x0 + 1e-6 * eye[c]) - f(x0 - 1e-6 * eye[c])) / 2e-6 for c in cols], axis=1)
    np.testing.assert_allclose(J[:, cols], fd, atol=1e-5 * max(1.0, np.abs(fd).max()))


@pytest.mark.parametrize("kind", ["nominal-no-accel", "identified", "identified-rbd"])
def test_casadi_model_on_every_prior_kind_equals_torch(left_arm, valencia_dir, kind):
    """The hybrid on each prior choice: the CasADi form (quasi-static RNEA, or the identified prior's own
    torque, symbolic) equals the torch model in float64, prior and total."""
    from ifl_hybrid.data import load_trajectory
    from ifl_hybrid.prior.choice import PriorConfig, fit_prior

    pcfg = PriorConfig(kind)
    trajs = [load_trajectory(f).slice(0, 2000).with_accelerations() for f in sorted(valencia_dir.glob("*.csv"))[:3]]
    fit = fit_prior(left_arm, pcfg, trajs)
    model = build_model(ModelConfig("hybrid", hidden=H), paper_scaling(left_arm), seed=3, prior=pcfg, prior_fit=fit)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(4.0)
    prior = model.make_prior(left_arm)
    q, dq, ddq = _windows(left_arm, N=8)
    out = model_function(model, prior).evaluate(q, dq, ddq)
    c = prior.torque(q[:, L // 2], dq[:, L // 2], ddq[:, L // 2])  # type: ignore[union-attr]
    assert np.abs(out["prior"] - c).max() < 1e-9
    assert np.abs(out["tau"] - _torch_float64(model, q, dq, ddq, prior)).max() < 1e-6
    if kind == "nominal-no-accel":  # ddq does not enter
        again = model_function(model, prior).evaluate(q, dq, 10 * ddq)
        assert np.abs(again["prior"] - out["prior"]).max() < 1e-12
