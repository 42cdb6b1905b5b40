"""Torque models on the BRNN: the pure model, and the hybrid prior + learned residual.

- ``BRNNModel`` (kind ``brnn``, the paper's model): inputs [q, dq] min-max scaled,
  output the centre-sample torque min-max scaled; ``tau = unscale(out)``.
- ``HybridModel`` (kind ``hybrid``): ``tau = tau_prior(centre) [+ stage] + scale * out``, the
  rigid-body prior (RNEA on the nominal URDF, plus Baxter's s1 spring) at the
  window's centre sample, with ``model.linear-stage`` a ridge stage on window features
  (models/linear_stage.py, fitted from summed statistics before the network trains:
  ``fit_stage``), plus a BRNN residual. The prior torque is computed once per
  sample when the data are prepared (``make_prior`` -> ``prepare_trajectory``), on the
  client; the network never sees the robot model. The residual target is
  ``(tau - base) / scale``: with the stage, ``scale`` is the RMS per joint of what the
  stage leaves on the training data (``residual_scale``); without it the fixed
  ``r_max`` of ``MinMaxScaling.residual_max`` (see models/scaling.py). The head starts at
  zero, so an untrained hybrid is exactly its base (prior and stage). With ``prior_feature`` the
  prior torque at every window sample, min-max scaled, is an extra input (F = 3n). With
  ``history_gain`` g each step also reads g (x_k - x_c), its inputs' change from the window's centre
  sample (F doubles; ``window_features``): the window's shape at the network's scale.
  Which prior is the model's ``PriorConfig`` (prior/choice.py: nominal, nominal-no-accel,
  identified, identified-rbd; an identified one carries its fitted parameters).

Both share one interface used by the training loop: ``encode`` turns a WindowSet
into device tensors once (scaled input rows, scaled targets, the prior), ``forward``
maps direction-stacked scaled windows to the scaled output, ``decode`` maps the
output back to N m.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from ifl_hybrid.data.windows import DataConfig, WindowSet
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.brnn import BRNN, HIDDEN
from ifl_hybrid.models.linear_stage import (
    HUBER_DELTA,
    STAGE_ANGLES,
    StageFit,
    StageStatistics,
    StageWeighting,
    check_stage_angles,
    n_stage_features,
    robust_stage,
    stage_statistics,
    stage_torque,
)
from ifl_hybrid.models.scaling import MinMaxScaling
from ifl_hybrid.prior.choice import PriorConfig, QuasiStaticPrior, build_prior
from ifl_hybrid.robot import Arm
from ifl_hybrid.settings import setting
from ifl_hybrid.torque_model import TorqueModel

__all__ = ["MODEL_KINDS", "BRNNModel", "EncodedWindows", "HybridModel", "ModelConfig", "Prediction",
           "QuasiStaticPrior", "build_model", "window_features"]

MODEL_KINDS = ("brnn", "hybrid")


@dataclass(frozen=True)
class ModelConfig:
    """What network to build (the ``[model]`` table): kind (brnn | hybrid), GRU width, the prior torque
    as extra inputs, the hybrid residual's scale (fraction of the torque limits; used without the linear
    stage), the hybrid's linear residual stage (models/linear_stage.py). The window length is the data's
    (``DataConfig.window``); the prior is its own choice (``PriorConfig``)."""

    kind: str = setting("brnn", flag="--model", choices=MODEL_KINDS, help="model kind: the paper's pure BRNN, or the "
                        "hybrid (the prior plus a learned residual)")
    hidden: int = setting(HIDDEN, flag="--hidden", help="GRU units per direction")
    ensemble: int = setting(1, flag="--ensemble", help="networks trained independently (seeds seed .. seed + K - 1, "
                            "each with its own validation files and early stop) and averaged; centralised only")
    """K: the model is the average of K independently trained members (models/ensemble.py), stored as one
    BiGRU of K x ``hidden`` units with block-diagonal recurrent weights, so every consumer of a model
    (evaluate, track, the CasADi model, export) takes it as it is. A federated run trains one network (1)."""
    prior_feature: bool = setting(False, flag="--prior-feature", help="hybrid: the prior torque as extra inputs")
    residual_fraction: float = setting(0.2, flag="--residual-fraction", help="hybrid without the linear stage: the "
                                       "residual scale, fraction of the torque limits")
    linear_stage: bool = setting(False, flag="--linear-stage", negative="--no-linear-stage",
                                 help="hybrid: a ridge stage on window features between the prior and the network")
    stage_angles: str = setting("linear", flag="--stage-angles", choices=STAGE_ANGLES,
                                help="hybrid's linear stage: the joint angles not at all, as sin q and cos q "
                                "(bounded), or as q")
    stage_huber_passes: int = setting(0, flag="--stage-huber-passes", help="hybrid's linear stage: passes of Huber "
                                      "reweighting after the least-squares fit (0: least squares)")
    stage_huber_delta: float = setting(HUBER_DELTA, flag="--stage-huber-delta", help="hybrid's linear stage: the "
                                       "Huber threshold, in units of each joint's residual RMS after the plain fit")
    history_gain: float = setting(0.0, flag="--history-gain", help="hybrid: the network also reads each sample's "
                                  "scaled change from the window's centre, times this gain (0: the paper's inputs)")
    """The hybrid network's relative history: beside each sample's scaled inputs x_k, ``history_gain *
    (x_k - x_c)``, their change from the window's centre sample (0: off, the paper's inputs; the pure
    BRNN always keeps the paper's, like the linear stage it ignores it). Min-max scaled over the whole
    range, a sample-to-sample change of dq is under 1 % of its input; this brings the window's shape to
    the network's scale (``window_features``)."""

    def __post_init__(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise ConfigError(f"model.kind: unknown model kind {self.kind!r}; kinds: {', '.join(MODEL_KINDS)}")
        if isinstance(self.hidden, bool) or int(self.hidden) != self.hidden or self.hidden < 1:
            raise ConfigError(f"model.hidden (GRU units) must be an integer >= 1, got {self.hidden}")
        e = self.ensemble
        if isinstance(e, bool) or not isinstance(e, int) or not 1 <= e <= 16:
            raise ConfigError(f"model.ensemble (independently trained networks) must be an integer in [1, 16], "
                              f"got {e!r}")
        if self.prior_feature and self.kind != "hybrid":
            raise ConfigError("model.prior-feature needs the hybrid model (the pure BRNN has no prior)")
        if not isinstance(self.linear_stage, bool):
            raise ConfigError(f"model.linear-stage must be true or false, got {self.linear_stage!r}")
        check_stage_angles(self.stage_angles)
        k = self.stage_huber_passes
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ConfigError(f"model.stage-huber-passes must be an integer >= 0, got {k!r}")
        d = self.stage_huber_delta
        if isinstance(d, bool) or not isinstance(d, int | float) or not d > 0:
            raise ConfigError(f"model.stage-huber-delta must be a number > 0, got {d!r}")
        r = self.residual_fraction
        if isinstance(r, bool) or not isinstance(r, int | float) or not 0 < r <= 10:
            raise ConfigError(f"model.residual-fraction must be in (0, 10], got {r!r}")
        g = self.history_gain
        if isinstance(g, bool) or not isinstance(g, int | float) or not 0 <= g <= 1e4:
            raise ConfigError(f"model.history-gain must be a number in [0, 1e4] (0: off), got {g!r}")

    @property
    def stage_robust_options(self) -> dict[str, Any]:
        """The robust stage's options, as ``linear_stage.robust_stage`` takes them."""
        return {"huber_passes": int(self.stage_huber_passes), "huber_delta": float(self.stage_huber_delta)}

    @property
    def network_history_gain(self) -> float:
        """The relative history's gain the network uses: ``history_gain`` for the hybrid, 0 for the pure BRNN."""
        return float(self.history_gain) if self.kind == "hybrid" else 0.0

    def n_features(self, n_joints: int) -> int:
        """The network's inputs per step: q, dq (and the prior torque with ``prior_feature``) for each joint,
        and with a history gain their change from the centre (twice as many)."""
        return (3 if self.prior_feature else 2) * n_joints * (2 if self.network_history_gain else 1)

    def to_dict(self) -> dict[str, Any]:
        """The table as a plain dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        """From ``to_dict()`` or a ``[model]`` table; unknown keys are a ConfigError."""
        from ifl_hybrid.data.windows import checked_keys

        return cls(**checked_keys(cls, d, "model"))


def window_features(x: torch.Tensor, history_gain: float) -> torch.Tensor:
    """The network's features of whole windows: scaled inputs x (..., L, F) -> (..., L, F) as they are, or
    with ``history_gain`` (..., L, 2 F): [x_k, history_gain (x_k - x_c)], x_c the centre sample (L // 2).
    What ``EncodedWindows.gather`` gives per direction; the CasADi model builds the same (control/)."""
    if not history_gain:
        return x
    c = x.shape[-2] // 2
    return with_history(x, x[..., c : c + 1, :], history_gain)


def with_history(x: torch.Tensor, centre: torch.Tensor, history_gain: float) -> torch.Tensor:
    """[x, history_gain (x - centre)] along the last axis; ``centre`` broadcasts against x (..., F)."""
    return torch.cat([x, history_gain * (x - centre)], -1)


@dataclass(frozen=True, eq=False)
class EncodedWindows:
    """A WindowSet as device tensors, ready for batches.

    Attributes:
        rows: scaled inputs of every row with a trailing ones column, shape (R, F + 1).
        target: the model's scaled target at every row, shape (R, n).
        base: torque added to the decoded output at every row (the prior, and the linear stage at the
            window centres), shape (R, n), N m, or None.
        tau: measured torque of every row, shape (R, n), N m.
        centres: centre row of each window, shape (N,), int64.
        offsets: row offsets read by each GRU direction at each step, shape (2, h + 1), int64.
        prior: the analytic prior alone at every row, shape (R, n), N m, or None (the pure model).
        history_gain: the model's ``history_gain`` (``gather`` appends the scaled change from the centre).
    """

    rows: torch.Tensor
    target: torch.Tensor
    base: torch.Tensor | None
    tau: torch.Tensor
    centres: torch.Tensor
    offsets: torch.Tensor
    prior: torch.Tensor | None = None
    history_gain: float = 0.0

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    @property
    def device(self) -> torch.device:
        """The device of the encoded arrays."""
        return self.rows.device

    def to_device(self, device: torch.device | str) -> EncodedWindows:
        """The same windows on ``device`` (self when already there)."""
        dev = torch.device(device)
        if self.rows.device == dev:
            return self
        moved: dict[str, Any] = {k: None if (a := getattr(self, k)) is None else a.to(dev)
                                 for k in ("rows", "target", "base", "tau", "centres", "offsets", "prior")}
        return replace(self, **moved)

    def gather(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Windows ``index`` (b,) -> direction-stacked inputs (2, h + 1, b, F + 1) and centre rows (b,);
        F the network's features (``window_features``), the last column ones."""
        c = self.centres[index]
        xd = self.rows[c[None, None, :] + self.offsets[:, :, None]]
        if not self.history_gain:
            return xd, c
        return torch.cat([with_history(xd[..., :-1], self.rows[c][:, :-1], self.history_gain), xd[..., -1:]], -1), c


class Prediction(NamedTuple):
    """Torques at window centres, each (N, n), N m: total = prior + residual (prior 0 for the pure model)."""

    torque: np.ndarray
    prior: np.ndarray
    residual: np.ndarray


class BRNNModel(nn.Module):
    """The paper's pure BRNN inverse-dynamics model (kind ``brnn``)."""

    kind = "brnn"

    def __init__(self, config: ModelConfig, scaling: MinMaxScaling, window: int = 25,
                 prior: PriorConfig | None = None, prior_fit: dict[str, Any] | None = None) -> None:
        super().__init__()
        if config.kind != self.kind:
            raise ConfigError(f"{type(self).__name__} needs kind {self.kind!r}, got {config.kind!r}")
        DataConfig(window=window)
        if abs(scaling.residual_fraction - config.residual_fraction) > 1e-12:
            raise ConfigError(f"the scaling's residual fraction {scaling.residual_fraction:g} differs from "
                              f"model.residual-fraction {config.residual_fraction:g}")
        self.config, self.scaling, self.window = config, scaling, int(window)
        self.prior_config = prior if prior is not None else PriorConfig()
        self.prior_fit = prior_fit
        if self.kind == "hybrid" and self.prior_config.identified and not prior_fit:
            raise ConfigError(f"the hybrid on prior {self.prior_config.kind!r} needs the prior's fitted parameters")
        self.net = BRNN(config.n_features(scaling.n), scaling.n, config.hidden * config.ensemble, self.window)

    # ------------------------------------------------------------------ data
    def make_prior(self, arm: Arm) -> TorqueModel | None:
        """The prior the data must be prepared with (None: the pure model needs none)."""
        return None

    def reference_prior(self, arm: Arm) -> TorqueModel:
        """The analytic prior of this model's ``[prior]`` choice, for reports beside the model."""
        return build_prior(arm, self.prior_config, self.prior_fit)

    def _check(self, ws: WindowSet) -> None:
        if ws.n_joints != self.scaling.n:
            raise ConfigError(f"the model is for {self.scaling.n} joints, the data have {ws.n_joints}")
        if ws.length != self.window:
            raise ConfigError(f"the model reads {self.window}-sample windows, the data have {ws.length}")

    def _inputs(self, ws: WindowSet) -> np.ndarray:
        return self.scaling.scale_inputs(ws.q, ws.dq)

    def _target(self, ws: WindowSet, base: np.ndarray | None) -> np.ndarray:
        return self.scaling.scale_torque(ws.tau)

    def _base(self, ws: WindowSet) -> np.ndarray | None:
        return None

    def encode(self, ws: WindowSet, device: torch.device | str | None = None) -> EncodedWindows:
        """Scale a window set once and move it to ``device`` (default: the model's)."""
        self._check(ws)
        dev = torch.device(device) if device is not None else next(self.parameters()).device
        x = self._inputs(ws)
        rows = np.concatenate([x, np.ones((x.shape[0], 1), np.float32)], axis=1)

        def t(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.ascontiguousarray(a, dtype=np.float32), device=dev)

        base = self._base(ws)
        return EncodedWindows(t(rows), t(self._target(ws, base)), None if base is None else t(base), t(ws.tau),
                              torch.as_tensor(ws.centres, dtype=torch.int64, device=dev),
                              self.net.direction_offsets().to(dev), None if ws.prior is None else t(ws.prior),
                              self.config.network_history_gain)

    # ------------------------------------------------------------------ model
    def forward(self, xd: torch.Tensor) -> torch.Tensor:
        """Direction-stacked scaled windows (2, h + 1, B, F [+ 1]) -> scaled output (B, n)."""
        return self.net.forward_directions(xd)

    def decode(self, out: torch.Tensor, base: torch.Tensor | None) -> torch.Tensor:
        """Scaled output (B, n) -> torque (B, n), N m."""
        t = torch.as_tensor(self.scaling.tau_max, dtype=out.dtype, device=out.device)
        return out * (2 * t) - t

    @torch.no_grad()
    def predict(self, data: WindowSet | EncodedWindows, batch_size: int = 1024) -> Prediction:
        """Torque at every window centre, in N m (eval mode, no gradients)."""
        enc = data if isinstance(data, EncodedWindows) else self.encode(data)
        was_training = self.training
        self.eval()
        tot, pri = [], []
        try:
            for i in range(0, len(enc), batch_size):
                xd, c = enc.gather(torch.arange(i, min(i + batch_size, len(enc)), device=enc.device))
                base = None if enc.base is None else enc.base[c]
                tot.append(self.decode(self(xd), base).double().cpu().numpy())
                pri.append(np.zeros_like(tot[-1]) if enc.prior is None else enc.prior[c].double().cpu().numpy())
        finally:
            self.train(was_training)
        n = self.scaling.n
        torque = np.concatenate(tot) if tot else np.zeros((0, n))
        prior = np.concatenate(pri) if pri else np.zeros((0, n))
        return Prediction(torque, prior, torque - prior)


class HybridModel(BRNNModel):
    """Rigid-body prior at the centre sample + BRNN residual (kind ``hybrid``)."""

    kind = "hybrid"
    stage_coef: torch.Tensor
    """The linear stage's coefficients (p, n), float64 (a buffer; only with ``model.linear-stage``)."""
    stage_scale: torch.Tensor
    """The network output's scale per joint (n,), N m, float64 (a buffer; zero until the stage is fitted)."""

    def __init__(self, config: ModelConfig, scaling: MinMaxScaling, window: int = 25,
                 prior: PriorConfig | None = None, prior_fit: dict[str, Any] | None = None) -> None:
        super().__init__(config, scaling, window, prior, prior_fit)
        nn.init.zeros_(self.net.head.weight)  # an untrained hybrid is exactly its base (prior + stage)
        nn.init.zeros_(self.net.head.bias)
        if config.linear_stage:  # fitted from statistics (fit_stage), not by the optimizer; travel with the weights
            n = scaling.n
            self.register_buffer("stage_coef", torch.zeros(n_stage_features(n, self.window, config.stage_angles), n,
                                                          dtype=torch.float64))
            self.register_buffer("stage_scale", torch.zeros(n, dtype=torch.float64))

    # ------------------------------------------------------------------ linear stage
    @property
    def stage_fitted(self) -> bool:
        """True when the model has no linear stage or its stage has been fitted (``set_stage``)."""
        return not self.config.linear_stage or bool(torch.any(self.stage_scale > 0))

    def stage_statistics(self, ws: WindowSet, by_segment: bool = True,
                         around: StageWeighting | None = None) -> StageStatistics:
        """The linear stage's statistics of ``ws``'s windows: one group per trajectory (``by_segment``,
        the folds of the ridge's cross-validation) or one group for them all (a federated client's);
        ``around``: a robust pass's, weighted around its coefficients."""
        self._check(ws)
        assert ws.prior is not None
        groups = ws.segment_groups() if by_segment else np.zeros(len(ws), np.int64)
        return stage_statistics(ws.q, ws.dq, ws.tau, ws.prior, ws.centres, groups, self.window,
                                self.config.stage_angles, around)

    def set_stage(self, fit: StageFit) -> None:
        """Fix the stage's coefficients and the network's residual scale."""
        if not self.config.linear_stage:
            raise ConfigError("this hybrid has no linear stage (model.linear-stage = false)")
        coef = torch.as_tensor(np.asarray(fit.coef, np.float64))
        if coef.shape != self.stage_coef.shape:
            raise ConfigError(f"linear stage coefficients of shape {tuple(coef.shape)}, the model needs "
                              f"{tuple(self.stage_coef.shape)}")
        self.stage_coef.copy_(coef)
        self.stage_scale.copy_(torch.as_tensor(np.asarray(fit.residual_scale, np.float64)))

    def fit_stage(self, ws: WindowSet) -> StageFit:
        """Fit the linear stage on the training windows ``ws`` (ridge by leave-one-trajectory-out CV; with
        ``stage-huber-passes``, Huber's loss by reweighting)."""
        fit = robust_stage(self.stage_statistics(ws), lambda around: self.stage_statistics(ws, around=around),
                           **self.config.stage_robust_options)
        self.set_stage(fit)
        return fit

    def residual_scale(self) -> np.ndarray:
        """The network output's scale per joint, N m: the stage's residual RMS, or r_max without a stage."""
        if self.config.linear_stage:
            return self.stage_scale.detach().cpu().numpy().astype(np.float64)
        return self.scaling.residual_max()

    def stage_torque(self, ws: WindowSet) -> np.ndarray:
        """The linear stage's torque at ``ws``'s window centres, (N, n), N m (zero without a stage)."""
        assert ws.prior is not None
        if not self.config.linear_stage:
            return np.zeros((len(ws), self.scaling.n))
        return stage_torque(ws.q, ws.dq, ws.prior, ws.centres, self.window, self.stage_coef.detach().cpu().numpy(),
                            self.config.stage_angles)

    def make_prior(self, arm: Arm) -> TorqueModel:
        """The analytic prior of the residual: the reference prior on ``arm``."""
        return self.reference_prior(arm)

    def _check(self, ws: WindowSet) -> None:
        super()._check(ws)
        if ws.prior is None:
            raise ConfigError("the hybrid model needs the prior torque in the data: prepare the trajectories "
                              "with prior=model.make_prior(arm)")

    def _inputs(self, ws: WindowSet) -> np.ndarray:
        x = super()._inputs(ws)
        if not self.config.prior_feature:
            return x
        assert ws.prior is not None
        return np.concatenate([x, self.scaling.scale_torque(ws.prior).astype(np.float32)], axis=1)

    def _target(self, ws: WindowSet, base: np.ndarray | None) -> np.ndarray:
        assert base is not None
        return (np.asarray(ws.tau, np.float64) - base) / self.residual_scale()

    def _base(self, ws: WindowSet) -> np.ndarray | None:
        assert ws.prior is not None
        if not self.config.linear_stage:
            return ws.prior
        if not self.stage_fitted:
            raise ConfigError("the hybrid's linear stage is not fitted: call model.fit_stage(training windows) "
                              "(or set_stage) before training or evaluating")
        base = np.array(ws.prior, dtype=np.float64)
        base[ws.centres] += self.stage_torque(ws)
        return base

    def decode(self, out: torch.Tensor, base: torch.Tensor | None) -> torch.Tensor:
        """Torque, N m: the prior torque ``base`` plus the network's scaled residual ``out``."""
        if base is None:
            raise ConfigError("the hybrid model's decode needs the prior torque at the window centres")
        r = torch.as_tensor(self.residual_scale(), dtype=out.dtype, device=out.device)
        return base + out * r


def build_model(config: ModelConfig, scaling: MinMaxScaling, seed: int | None = None, *, window: int = 25,
                prior: PriorConfig | None = None, prior_fit: dict[str, Any] | None = None) -> BRNNModel:
    """The model of ``config.kind`` over ``window``-sample windows, on the ``prior`` choice (with its
    fitted parameters for an identified prior); ``seed`` fixes the initial weights."""
    cls = HybridModel if config.kind == "hybrid" else BRNNModel
    if seed is None:
        return cls(config, scaling, window, prior, prior_fit)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return cls(config, scaling, window, prior, prior_fit)
