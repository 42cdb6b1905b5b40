"""The learned torque models (pure BRNN, hybrid) and the rigid-body prior as ``casadi.Function`` s.

Every model here has one interface, a Function of one window of desired states:

    inputs   q, dq, ddq: windows, shape (n, L), rad, rad/s, rad/s^2; column k is the
             sample at t_c + (k - h) / rate_hz (h = L // 2, column h the centre t_c)
    outputs  tau: torque at the centre, shape (n, 1), N m;
             prior: its rigid-body part (zero for the pure BRNN), residual = tau - prior

- the BRNN (models/brnn.py) reads the features X (F, L) built here once (for every form of the
  network: ``model_function``'s ``network``, MX expressions by default, or the compiled kernel of
  control/gru_kernel.py, which takes the same X); as MX expressions built from the torch weights
  (``BRNN.gru_state_dicts``): inputs min-max scaled as in training (with ``model.history-gain`` their
  scaled change from the centre column appended, as ``models.window_features``), GRU "forward"
  over columns 0..h, GRU "backward" over columns L-1..h, torch.nn.GRU's equations
  (gates r, z, n), the linear head on [h_fwd; h_bwd], then the model's decode
  (``tau_max`` un-scaling for ``brnn``, ``prior + stage + scale * out`` for ``hybrid``, the
  linear stage ``stage_expr`` and the residual scale as in models/hybrid.py);
- the prior is symbolic too: RNEA as an SX expression of Pinocchio's model data
  (:func:`~ifl_hybrid.control.symbolic_rnea.rnea_function`) at the centre column (every
  column when the hybrid has ``prior_feature``), minus the s1 spring (a CasADi expression of
  :class:`~ifl_hybrid.prior.spring.S1Spring`); an identified prior adds its viscous, Coulomb
  (tanh) and bias terms, on RNEA of its own body (``identified-rbd``: the fitted inertial
  parameters). The whole Function is therefore code-generated as it is (control/export.py)
  and differentiated exactly. ``rnea=RneaCallback`` (control/pinocchio_callbacks.py) puts
  Pinocchio's C++ RNEA in its place through a Python callback, for benchmarks against it.

The pure BRNN ignores ``ddq``; a prior-only model reads only the centre column.
Weights are taken in float64, so the Function equals the torch model run in
float64 to ~1e-12 N m (tests/test_casadi_model.py); against the float32 torch model
the difference is float32 rounding (~1e-5 N m).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from ifl_hybrid.control.symbolic_rnea import rnea_function
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.brnn import BRNN
from ifl_hybrid.models.hybrid import BRNNModel, HybridModel
from ifl_hybrid.models.linear_stage import TANH_VELOCITIES, angle_features
from ifl_hybrid.prior.choice import QuasiStaticPrior
from ifl_hybrid.prior.design import COULOMB_SMOOTHING
from ifl_hybrid.prior.identified import IdentifiedPrior
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.torque_model import TorqueModel

IN_NAMES = ("q", "dq", "ddq")
RneaFactory = Callable[[pin.Model], ca.Function]
"""Builds ``rnea(q, v, a) -> tau`` for a ``pin.Model``: ``rnea_function`` (symbolic) or ``RneaCallback``."""
OUT_NAMES = ("tau", "prior", "residual")


def s1_spring_expr(spring: S1Spring, q_s1: Any) -> Any:
    """The s1 spring torque (N m) of ``spring`` at q_s1 (rad) as a CasADi expression (S1Spring.torque)."""
    q = q_s1 + spring.offset
    a = spring.anchor_z - spring.lever * ca.sin(q)
    b = spring.anchor_x + spring.lever * ca.cos(q)
    force = spring.k * (ca.sqrt(a**2 + b**2) - spring.l0)
    return -spring.lever * force * ca.sin(ca.atan(a / b) + q) / 1000.0


def _dm(t) -> ca.DM:  # a torch tensor
    return ca.DM(t.detach().double().cpu().numpy())


def _sigmoid(x: ca.MX) -> ca.MX:
    return 1.0 / (1.0 + ca.exp(-x))


def gru_last_state(state: dict, X: ca.MX) -> ca.MX:
    """Last hidden state (H, 1) of a torch.nn.GRU state dict (gates r, z, n) over the columns of X (F, S)."""
    w_ih, w_hh = _dm(state["weight_ih_l0"]), _dm(state["weight_hh_l0"])
    b_ih, b_hh = _dm(state["bias_ih_l0"]), _dm(state["bias_hh_l0"])
    H, S = w_hh.shape[1], X.shape[1]
    gi = ca.mtimes(w_ih, X) + ca.repmat(b_ih, 1, S)             # (3H, S): all input projections at once
    h = None
    for t in range(S):
        gh = b_hh if h is None else ca.mtimes(w_hh, h) + b_hh
        g = gi[:, t]
        r = _sigmoid(g[:H] + gh[:H])
        z = _sigmoid(g[H:2 * H] + gh[H:2 * H])
        n = ca.tanh(g[2 * H:] + r * gh[2 * H:])
        h = (1 - z) * n if h is None else (1 - z) * n + z * h
    assert h is not None, "a GRU needs at least one step"
    return h


def brnn_expr(net: BRNN, X: ca.MX) -> ca.MX:
    """The BRNN's scaled output (n_out, 1) for one scaled window X, shape (F, L) (column = sample)."""
    L, h = net.window, net.half_window
    fwd, bwd = net.gru_state_dicts()
    h_f = gru_last_state(fwd, X[:, list(range(0, h + 1))])
    h_b = gru_last_state(bwd, X[:, list(range(L - 1, h - 1, -1))])
    return ca.mtimes(_dm(net.head.weight), ca.vertcat(h_f, h_b)) + _dm(net.head.bias)


def prior_rnea(prior: TorqueModel, rnea: RneaFactory = rnea_function) -> ca.Function:
    """The RNEA Function ``prior_expr`` calls: on the nominal arm for the nominal priors, on the identified
    prior's own body (its fitted inertial parameters for ``identified-rbd``) for an identified one; where
    the identification's guard kept the nominal rigid body at some joints (``IdentifiedPrior.nominal_mask``),
    those rows come from the nominal arm's RNEA (both Functions kept alive on the composed one)."""
    rigid = _rigid_part(prior)
    fitted = rnea(rigid.arm.model)
    mask = prior.nominal_mask if isinstance(prior, IdentifiedPrior) else None
    if mask is None:
        return fitted
    nominal = rnea(prior.arm.model)  # type: ignore[attr-defined]
    n = len(mask)
    q, v, a = (ca.MX.sym(k, n) for k in ("q", "v", "a"))
    m = ca.DM(mask.astype(float))
    fn = ca.Function("rnea_guarded", [q, v, a], [(1 - m) * fitted(q, v, a) + m * nominal(q, v, a)],
                     ["q", "v", "a"], ["tau"])
    setattr(fn, "_parts", (fitted, nominal))  # noqa: B010 - a Callback must outlive every Function calling it
    return fn


def _rigid_part(prior: TorqueModel) -> RigidBodyPrior:
    if isinstance(prior, IdentifiedPrior):
        return prior.rigid
    if isinstance(prior, RigidBodyPrior):
        return prior
    raise ConfigError(f"no CasADi form for a prior of type {type(prior).__name__} (nominal, nominal-no-accel, "
                      "identified and identified-rbd priors have one)")


def prior_expr(prior: TorqueModel, rnea: ca.Function, q: Any, dq: Any, ddq: Any) -> Any:
    """The prior's torque as an expression of (n, 1) columns, N m: RNEA(q, dq, ddq) - tau_s1(q_s1) for the
    nominal prior (ddq = 0 for the quasi-static one); for an identified prior the same on its own body plus
    ``viscous * dq + coulomb * tanh(dq / COULOMB_SMOOTHING) + bias`` (``IdentifiedPrior.torque``)."""
    rigid = _rigid_part(prior)
    tau = rnea(q, dq, ca.DM.zeros(ddq.shape) if isinstance(rigid, QuasiStaticPrior) else ddq)
    if rigid.spring is not None and rigid.s1_index is not None:
        i = rigid.s1_index
        e = ca.DM.zeros(rigid.arm.n, 1)
        e[i] = 1.0
        tau = tau - e * s1_spring_expr(rigid.spring, q[i])
    if isinstance(prior, IdentifiedPrior):
        tau = tau + ca.DM(prior.viscous) * dq + ca.DM(prior.coulomb) * ca.tanh(dq / COULOMB_SMOOTHING) \
            + ca.DM(prior.bias)
    return tau


@dataclass
class CasadiModel:
    """A torque model as a casadi.Function of one window (see the module docstring).

    Attributes:
        function: inputs q, dq, ddq (n, L); outputs tau, prior, residual (n, 1), N m.
        name: ``brnn``, ``hybrid`` or ``prior``; window: L samples; rate_hz: sample rate of a window.
        callbacks: the RNEA Functions it calls and a compiled kernel (kept alive with it: CasADi does not own a
            Python callback, nor the folder of a kernel's library).
    """

    function: ca.Function
    name: str
    window: int
    rate_hz: float
    callbacks: tuple = field(default=(), repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.function.size1_in(0))

    def evaluate(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, chunk: int = 2000) -> dict[str, np.ndarray]:
        """Outputs for N windows at once: q, dq, ddq of shape (N, L, n) -> tau, prior, residual (N, n), N m.

        One ``Function.map`` (serial: an RNEA callback, when one is used, is not thread-safe) per chunk of windows.
        """
        N, L, n = np.shape(q)
        if L != self.window or n != self.n:  # noqa: SIM300 - L is the window length, not a constant
            raise ConfigError(f"{self.name}: windows must be (N, {self.window}, {self.n}), got {np.shape(q)}")
        out = {k: np.empty((N, n)) for k in OUT_NAMES}
        maps: dict[int, ca.Function] = {}
        for a in range(0, N, chunk):
            b = min(N, a + chunk)
            f = maps.setdefault(b - a, self.function.map(b - a))
            args = [np.asarray(x[a:b], float).transpose(2, 0, 1).reshape(n, -1) for x in (q, dq, ddq)]
            res = f(*args)
            for k, r in zip(OUT_NAMES, res, strict=True):
                out[k][a:b] = np.asarray(r).T
        return out


def _window_symbols(n: int, L: int) -> list[ca.MX]:
    return [ca.MX.sym(k, n, L) for k in IN_NAMES]


Network = Callable[[BRNN, ca.MX], ca.MX]
"""The network of a model as an expression: ``(net, X) -> out``, X the features (F, L) ``net`` reads per window,
out its raw output (n_out, 1): ``brnn_expr`` (MX operations) or a compiled kernel (control/gru_kernel.py)."""


def model_function(model: BRNNModel, prior: TorqueModel | None = None, rate_hz: float = 100.0,
                   rnea: RneaFactory = rnea_function, network: Network = brnn_expr,
                   keep: tuple = ()) -> CasadiModel:
    """The CasADi form of a trained ``BRNNModel`` (kind brnn) or ``HybridModel`` (kind hybrid).

    ``prior`` (the hybrid's ``model.make_prior(arm)`` on the nominal arm) is required for the hybrid;
    ``rnea`` builds its rigid-body part (default: symbolic); ``network`` the BRNN from its input features
    (default: MX expressions; ``keep``: objects the result must hold alive, e.g. a compiled kernel's folder).
    The features X are built here, once, for every network form.
    """
    s, cfg = model.scaling, model.config
    n, L, h = s.n, model.window, model.window // 2
    if model.kind == "hybrid" and prior is None:
        raise ConfigError("the hybrid model's CasADi form needs its prior (model.make_prior(arm))")
    if prior is not None and prior.arm.n != n:  # type: ignore[attr-defined]
        raise ConfigError(f"the prior's arm has {prior.arm.n} joints, the model {n}")  # type: ignore[attr-defined]
    q, dq, ddq = _window_symbols(n, L)
    low, rng = ca.DM(s.input_low()), ca.DM(s.input_range())
    X = (ca.vertcat(q, dq) - ca.repmat(low, 1, L)) / ca.repmat(rng, 1, L)
    tau_max = ca.DM(np.asarray(s.tau_max, float))
    callbacks: tuple = ()
    tau_p: Any
    if model.kind == "hybrid":
        assert prior is not None
        rnea_fn = prior_rnea(prior, rnea)
        callbacks = (rnea_fn,)
        cols = range(L) if cfg.prior_feature else (h,)
        p = {k: prior_expr(prior, rnea_fn, q[:, k], dq[:, k], ddq[:, k]) for k in cols}
        if cfg.prior_feature:
            P = ca.horzcat(*[p[k] for k in range(L)])
            X = ca.vertcat(X, (P + ca.repmat(tau_max, 1, L)) / ca.repmat(2 * tau_max, 1, L))
        tau_p = p[h]
    if cfg.network_history_gain:  # the network's relative history (models/hybrid.py window_features)
        X = ca.vertcat(X, cfg.network_history_gain * (X - ca.repmat(X[:, h], 1, L)))
    if model.kind == "hybrid":
        assert isinstance(model, HybridModel)
        residual = stage_expr(model, q, dq, tau_p) + network(model.net, X) * ca.DM(model.residual_scale())
    else:
        tau_p = ca.DM.zeros(n, 1)
        residual = network(model.net, X) * (2 * tau_max) - tau_max
    fn = ca.Function(model.kind, [q, dq, ddq], [tau_p + residual, tau_p, residual], list(IN_NAMES), list(OUT_NAMES))
    return CasadiModel(fn, model.kind, L, rate_hz, callbacks + tuple(keep))


def stage_expr(model: HybridModel, q: Any, dq: Any, tau_prior: Any) -> Any:
    """The hybrid's linear stage (models/linear_stage.py) at the window's centre as a CasADi expression
    (n, 1), N m, of the windows q, dq (n, L) and the prior torque at the centre (n, 1); zero without a stage."""
    n, L = model.scaling.n, model.window
    if not model.config.linear_stage:
        return ca.DM.zeros(n, 1)
    h = L // 2
    dqc = dq[:, h]
    qc = q[:, h]
    parts = [tau_prior, *angle_features(qc, model.config.stage_angles, ca.sin, ca.cos), dqc]
    parts += [ca.tanh(dqc / v) for v in TANH_VELOCITIES]
    parts += [dq[:, h + k] - dqc for k in range(-h, h + 1) if k != 0]
    phi = ca.vertcat(*parts, ca.DM.ones(1, 1))
    coef = ca.DM(model.stage_coef.detach().cpu().numpy())
    return ca.mtimes(coef.T, phi)


def prior_function(prior: TorqueModel, window: int = 25, rate_hz: float = 100.0,
                   rnea: RneaFactory = rnea_function) -> CasadiModel:
    """An analytic prior (RNEA + s1 spring, or an identified one) with the window interface: the torque at
    the centre column."""
    n, h = prior.arm.n, window // 2  # type: ignore[attr-defined]
    q, dq, ddq = _window_symbols(n, window)
    rnea_fn = prior_rnea(prior, rnea)
    tau = prior_expr(prior, rnea_fn, q[:, h], dq[:, h], ddq[:, h])
    fn = ca.Function("prior", [q, dq, ddq], [tau, tau, ca.DM.zeros(n, 1)], list(IN_NAMES), list(OUT_NAMES))
    return CasadiModel(fn, "prior", window, rate_hz, (rnea_fn,))


__all__ = ["CasadiModel", "Network", "RneaFactory", "brnn_expr", "gru_last_state", "model_function", "prior_expr",
           "prior_function", "prior_rnea", "s1_spring_expr", "stage_expr"]
