"""Torque models on the BRNN: the pure model, and the hybrid prior + learned residual.

- ``BRNNModel`` (kind ``brnn``, the paper's model): inputs [q, dq] min-max scaled,
  output the centre-sample torque min-max scaled; ``tau = unscale(out)``.
- ``HybridModel`` (kind ``hybrid``): ``tau = tau_prior(centre) + r_max * out``, the
  rigid-body prior (RNEA on the nominal URDF, plus Baxter's s1 spring) at the
  window's centre sample plus a BRNN residual. The prior torque is computed once per
  sample when the data are prepared (``make_prior`` -> ``prepare_trajectory``), on the
  client; the network never sees the robot model. The residual target is
  ``(tau - tau_prior) / r_max`` with the fixed scale ``r_max`` of
  ``MinMaxScaling.residual_max`` (see models/scaling.py). With ``prior_feature`` the
  prior torque at every window sample, min-max scaled, is an extra input (F = 3n).
  Which prior is the model's ``PriorConfig`` (prior/choice.py: nominal, nominal-no-accel,
  identified, identified-rbd; an identified one carries its fitted parameters).

Both share one interface used by the training loop: ``encode`` turns a WindowSet
into device tensors once (scaled input rows, scaled targets, the prior), ``forward``
maps direction-stacked scaled windows to the scaled output, ``decode`` maps the
output back to N m.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from ifl_hybrid.data.windows import DataConfig, WindowSet
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.brnn import BRNN, HIDDEN
from ifl_hybrid.models.scaling import MinMaxScaling
from ifl_hybrid.prior.choice import PriorConfig, QuasiStaticPrior, build_prior
from ifl_hybrid.robot import Arm
from ifl_hybrid.torque_model import TorqueModel

__all__ = ["MODEL_KINDS", "BRNNModel", "EncodedWindows", "HybridModel", "ModelConfig", "Prediction",
           "QuasiStaticPrior", "build_model"]

MODEL_KINDS = ("brnn", "hybrid")


@dataclass(frozen=True)
class ModelConfig:
    """What network to build (the ``[model]`` table): kind (brnn | hybrid), GRU width, the prior torque
    as extra inputs, the hybrid residual's scale (fraction of the torque limits). The window length
    is the data's (``DataConfig.window``); the prior is its own choice (``PriorConfig``)."""

    kind: str = "brnn"
    hidden: int = HIDDEN
    prior_feature: bool = False
    residual_fraction: float = 0.2

    def __post_init__(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise ConfigError(f"model.kind: unknown model kind {self.kind!r}; kinds: {', '.join(MODEL_KINDS)}")
        if isinstance(self.hidden, bool) or int(self.hidden) != self.hidden or self.hidden < 1:
            raise ConfigError(f"model.hidden (GRU units) must be an integer >= 1, got {self.hidden}")
        if self.prior_feature and self.kind != "hybrid":
            raise ConfigError("model.prior-feature needs the hybrid model (the pure BRNN has no prior)")
        r = self.residual_fraction
        if isinstance(r, bool) or not isinstance(r, int | float) or not 0 < r <= 10:
            raise ConfigError(f"model.residual-fraction must be in (0, 10], got {r!r}")

    def n_features(self, n_joints: int) -> int:
        """Inputs per sample: q, dq (and the prior torque with ``prior_feature``) for each joint."""
        return (3 if self.prior_feature else 2) * n_joints

    def to_dict(self) -> dict[str, Any]:
        """The table as a plain dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        """From ``to_dict()`` or a ``[model]`` table; unknown keys are a ConfigError."""
        from ifl_hybrid.data.windows import checked_keys

        return cls(**checked_keys(cls, d, "model"))


@dataclass(frozen=True, eq=False)
class EncodedWindows:
    """A WindowSet as device tensors, ready for batches.

    Attributes:
        rows: scaled inputs of every row with a trailing ones column, shape (R, F + 1).
        target: the model's scaled target at every row, shape (R, n).
        base: torque added to the decoded output at every row (the prior), shape (R, n), N m, or None.
        tau: measured torque of every row, shape (R, n), N m.
        centres: centre row of each window, shape (N,), int64.
        offsets: row offsets read by each GRU direction at each step, shape (2, h + 1), int64.
    """

    rows: torch.Tensor
    target: torch.Tensor
    base: torch.Tensor | None
    tau: torch.Tensor
    centres: torch.Tensor
    offsets: torch.Tensor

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
        moved = [None if a is None else a.to(dev) for a in (
            self.rows, self.target, self.base, self.tau, self.centres, self.offsets)]
        return EncodedWindows(*moved)  # type: ignore[arg-type]

    def gather(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Windows ``index`` (b,) -> direction-stacked inputs (2, h + 1, b, F + 1) and centre rows (b,)."""
        c = self.centres[index]
        return self.rows[c[None, None, :] + self.offsets[:, :, None]], c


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
        self.net = BRNN(config.n_features(scaling.n), scaling.n, config.hidden, self.window)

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

    def _target(self, ws: WindowSet) -> np.ndarray:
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
        return EncodedWindows(t(rows), t(self._target(ws)), None if base is None else t(base), t(ws.tau),
                              torch.as_tensor(ws.centres, dtype=torch.int64, device=dev),
                              self.net.direction_offsets().to(dev))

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
                pri.append(np.zeros_like(tot[-1]) if base is None else base.double().cpu().numpy())
        finally:
            self.train(was_training)
        n = self.scaling.n
        torque = np.concatenate(tot) if tot else np.zeros((0, n))
        prior = np.concatenate(pri) if pri else np.zeros((0, n))
        return Prediction(torque, prior, torque - prior)


class HybridModel(BRNNModel):
    """Rigid-body prior at the centre sample + BRNN residual (kind ``hybrid``)."""

    kind = "hybrid"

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

    def _target(self, ws: WindowSet) -> np.ndarray:
        assert ws.prior is not None
        return self.scaling.scale_residual(ws.tau - ws.prior)

    def _base(self, ws: WindowSet) -> np.ndarray | None:
        return ws.prior

    def decode(self, out: torch.Tensor, base: torch.Tensor | None) -> torch.Tensor:
        """Torque, N m: the prior torque ``base`` plus the network's scaled residual ``out``."""
        if base is None:
            raise ConfigError("the hybrid model's decode needs the prior torque at the window centres")
        r = torch.as_tensor(self.scaling.residual_max(), dtype=out.dtype, device=out.device)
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
