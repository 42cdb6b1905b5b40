"""The one local training loop, and evaluation in N m.

``train_local(model, train, cfg)`` is what centralised training calls once and every
federated client calls each round: Adam (``cfg.lr``, 1e-3), the loss ``cfg.loss`` (MSE,
Huber with delta 1, or L1) on the model's scaled targets, batches of ``cfg.batch_size``
(1024) windows, at most ``cfg.epochs`` passes, shuffled by a generator seeded with
``cfg.seed``. With validation windows and ``cfg.patience`` > 0 it stops early: after
``patience`` epochs without a lower validation MAE, and the model keeps the weights of its
best validation epoch (``TrainResult.best_epoch``). With ``cfg.prox_mu > 0`` the
FedProx proximal term ``mu / 2 * ||w - w_global||^2`` is added to the loss (autograd
gives its gradient ``mu (w - w_global)``); ``w_global`` is ``global_weights``, or
the model's weights when the call starts (the model the server sent). Adam starts
fresh at every call unless ``optimizer_state`` (``TrainResult.optimizer_state`` of an earlier
call, as numpy arrays: ``adam_arrays``) carries its moments and step count on. With
``cfg.weight_average`` = d > 0 the loop keeps an exponential moving average of the weights after
each optimizer step, bias-corrected like Adam's moments (``WeightAverage``: the weighted mean of the
steps' weights w_1..w_t with weights d^(t-i), so the starting weights weigh nothing): validation,
early stopping and the weights the model ends with are the average's. With ``correction`` (SCAFFOLD's
c - c_i, federation.drift-correction) every step's gradient is the loss's plus that fixed correction
(``DriftCorrection``), and ``TrainResult.mean_gradient`` is the mean of the loss's own gradients over the
call's steps: the client's next control variate c_i.

Data are encoded once (scaled, on the device) and each batch gathers its windows
from the contiguous rows by index. ``evaluate`` returns ``metrics.error_report``:
MAE per joint in N m, mean MAE, RMSE and the paper's pooled r^2 (eq. 6).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ifl_hybrid.data.windows import WindowSet
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.metrics import error_report
from ifl_hybrid.models.brnn import gru_kernel
from ifl_hybrid.models.hybrid import BRNNModel, EncodedWindows
from ifl_hybrid.settings import setting

LOSSES = ("mse", "huber", "l1")
"""Training losses on the scaled targets (Huber: delta 1, one residual RMS for the hybrid's stage scale)."""


def loss_function(name: str) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """The loss ``name`` (``LOSSES``) as a function (prediction, target) -> mean loss."""
    if name == "huber":
        return lambda a, b: F.huber_loss(a, b, delta=1.0)
    return F.l1_loss if name == "l1" else F.mse_loss


@dataclass(frozen=True)
class TrainConfig:
    """Local training settings: epochs (the most, with early stopping), Adam learning rate, batch size,
    shuffling seed, FedProx mu (0: plain), device (auto | cpu | cuda[:k]), torch CPU threads (None: as
    set), the loss (mse | huber | l1), the early-stopping patience in epochs (0: off) and, with early
    stopping, the learning-rate drop: after ``lr_drop_patience`` epochs without a better validation MAE
    (counted from the best epoch or the last drop, whichever is later) the learning rate is multiplied by
    ``lr_drop_factor`` (0: never); the decoupled weight decay (AdamW, 0: plain Adam) and the weight
    average's decay per optimizer step (0: off; ``WeightAverage``); ``refit`` is
    ``centralised.train_on_files``' (the loop itself ignores it)."""

    epochs: int = setting(10, flag="--epochs", help="passes over the training windows (the most, with early "
                          "stopping; federated: per round, --local-epochs)")
    lr: float = setting(1e-3, flag="--lr", help="Adam learning rate")
    batch_size: int = setting(1024, flag="--batch-size", help="windows per batch")
    seed: int = setting(0, flag="--seed", help="run seed: weights, shuffling, validation blocks")
    prox_mu: float = setting(0.0, help="FedProx proximal weight of a centralised run's library use (federated: "
                             "federation.mu)")
    device: str = setting("auto", flag="--device", help="auto | cpu | cuda[:k]")
    threads: int | None = setting(None, flag="--threads", help="torch CPU threads (none: as set)")
    loss: str = setting("mse", flag="--loss", choices=LOSSES, help="training loss on the scaled targets")
    patience: int = setting(0, flag="--patience", help="early stopping: epochs without a better validation MAE "
                            "(0: off)")
    lr_drop_patience: int = setting(0, flag="--lr-drop-patience", help="with early stopping: epochs without a "
                                    "better validation MAE (since the best or the last drop) after which the "
                                    "learning rate is multiplied by lr-drop-factor (0: off)")
    lr_drop_factor: float = setting(0.5, flag="--lr-drop-factor", help="the learning rate's factor at each drop")
    weight_decay: float = setting(0.0, flag="--weight-decay", help="decoupled weight decay of the network's "
                                  "weights (AdamW; 0: plain Adam)")
    refit: bool = setting(False, flag="--refit", help="centralised, with early stopping on held-out data: a "
                          "fresh model (same seed, its linear stage on every file) trained on all the data, "
                          "validation included, for the best epoch's count of epochs; the checkpoint's validation "
                          "figures are the first fit's")
    weight_average: float = setting(0.0, flag="--weight-average", help="decay per optimizer step of a "
                                    "bias-corrected exponential moving average of the weights that validation, "
                                    "early stopping and the result use (0: off, the last weights)")

    def __post_init__(self) -> None:
        if int(self.epochs) != self.epochs or self.epochs < 0:
            raise ConfigError(f"epochs must be an integer >= 0, got {self.epochs}")
        if not (isinstance(self.lr, int | float) and math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"learning rate must be > 0, got {self.lr}")
        if int(self.batch_size) != self.batch_size or self.batch_size < 1:
            raise ConfigError(f"batch size must be an integer >= 1, got {self.batch_size}")
        if not (math.isfinite(self.prox_mu) and self.prox_mu >= 0):
            raise ConfigError(f"FedProx mu must be >= 0, got {self.prox_mu}")
        if self.threads is not None and (int(self.threads) != self.threads or self.threads < 1):
            raise ConfigError(f"threads must be an integer >= 1, got {self.threads}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ConfigError(f"device must be auto, cpu or cuda[:k], got {self.device!r}")
        if self.loss not in LOSSES:
            raise ConfigError(f"train.loss must be one of {', '.join(LOSSES)}, got {self.loss!r}")
        if isinstance(self.patience, bool) or int(self.patience) != self.patience or self.patience < 0:
            raise ConfigError(f"train.patience (early-stopping epochs) must be an integer >= 0, got {self.patience}")
        if (isinstance(self.lr_drop_patience, bool) or int(self.lr_drop_patience) != self.lr_drop_patience
                or self.lr_drop_patience < 0):
            raise ConfigError(f"train.lr-drop-patience must be an integer >= 0, got {self.lr_drop_patience}")
        if not (isinstance(self.lr_drop_factor, int | float) and 0 < self.lr_drop_factor < 1):
            raise ConfigError(f"train.lr-drop-factor must be in (0, 1), got {self.lr_drop_factor}")
        wd = self.weight_decay
        if isinstance(wd, bool) or not (isinstance(wd, int | float) and math.isfinite(wd) and 0 <= wd <= 1):
            raise ConfigError(f"train.weight-decay must be a number in [0, 1] (0: off), got {wd!r}")
        if not isinstance(self.refit, bool):
            raise ConfigError(f"train.refit must be true or false, got {self.refit!r}")
        wa = self.weight_average
        if isinstance(wa, bool) or not (isinstance(wa, int | float) and math.isfinite(wa) and 0 <= wa < 1):
            raise ConfigError(f"train.weight-average must be a number in [0, 1) (0: off), got {wa!r}")

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """From ``to_dict()`` or a ``[train]`` table; unknown keys are a ConfigError."""
        from ifl_hybrid.data.windows import checked_keys

        return cls(**checked_keys(cls, d, "train"))


def resolve_device(name: str) -> torch.device:
    """``auto`` -> cuda when available, else cpu; an unavailable cuda is an error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device {name!r} requested but torch sees no CUDA device (torch {torch.__version__})")
    return torch.device(name)


@dataclass
class TrainResult:
    """What a call of ``train_local`` did.

    Attributes:
        epochs: epochs run; window_passes: windows trained on (epochs x windows).
        seconds: wall time of the epochs; windows_per_s: window_passes / seconds.
        history: per epoch {"epoch", "train_loss" (scaled, ``cfg.loss``), "window_passes", "lr" (the learning
            rate the epoch trained with), "val_mean_mae" (N m, if val)}.
        validation: the validation report (``evaluate``) of the weights the model holds at the end (the
            best epoch's with early stopping, else the last), or None.
        best_epoch: the epoch whose weights the model holds (0: the starting weights; the last epoch
            without early stopping).
        gru_kernel: the GRU recurrence that ran: ``native`` (ifl_hybrid.native) or ``torch``.
        optimizer_state: Adam's state after the last step as numpy arrays (``adam_arrays``): pass it as
            ``train_local(optimizer_state=...)`` to carry the moments on; not in ``to_dict``.
        refit: with ``train.refit`` (``centralised.train_on_files``): the refit on all the data,
            {"epochs", "train_windows", "window_passes", "seconds"}; the fields above are the first fit's.
        mean_gradient: with a drift correction (``train_local(correction=...)``): the loss's own gradient
            (the correction not in it) averaged over the call's steps, by parameter name (float32): SCAFFOLD's
            c_i; not in ``to_dict``.
        members: with ``model.ensemble`` K > 1 (``centralised.train_on_files``): each member's {"seed", "epochs",
            "best_epoch", "window_passes", "seconds", "held_out_files", "validation" (its report on its own
            validation files), "refit"}; the fields above are the first member's.
    """

    epochs: int
    window_passes: int
    seconds: float
    windows_per_s: float
    history: list[dict[str, float]] = field(default_factory=list)
    validation: dict[str, Any] | None = None
    gru_kernel: str = ""
    best_epoch: int = 0
    optimizer_state: dict[str, np.ndarray] | None = field(default=None, repr=False)
    refit: dict[str, Any] | None = None
    members: list[dict[str, Any]] | None = None
    mean_gradient: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The result as a plain dict (without the optimizer state and mean gradient)."""
        d = asdict(self)
        d.pop("optimizer_state")
        d.pop("mean_gradient")
        return d


ADAM_KEYS = ("step", "exp_avg", "exp_avg_sq")
"""Adam's per-parameter state: step count (scalar), first and second moments (the parameter's shape)."""


def adam_arrays(opt: torch.optim.Optimizer) -> dict[str, np.ndarray]:
    """Adam's per-parameter state as numpy arrays ``"<param index>/<key>"`` (index in the optimizer's
    parameter order; keys ``ADAM_KEYS``), float32 moments, float64 step; parameters never stepped are absent."""
    out = {}
    for i, st in opt.state_dict()["state"].items():
        for k in ADAM_KEYS:
            out[f"{i}/{k}"] = st[k].detach().cpu().numpy().copy()
    return out


def load_adam_arrays(opt: torch.optim.Optimizer, arrays: dict[str, np.ndarray]) -> None:
    """Restore ``adam_arrays`` into ``opt`` (its hyper-parameters stay: only moments and step counts
    move); ConfigError when the arrays do not fit its parameters."""
    params = [p for g in opt.param_groups for p in g["params"]]
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, value in arrays.items():
        index, _, key = name.partition("/")
        if not index.isdigit() or key not in ADAM_KEYS or int(index) >= len(params):
            raise ConfigError(f"optimizer state: unknown entry {name!r} for {len(params)} parameters")
        state.setdefault(int(index), {})[key] = torch.as_tensor(np.array(value))
    for k, st in state.items():
        p = params[k]
        if set(st) != set(ADAM_KEYS) or st["exp_avg"].shape != p.shape or st["exp_avg_sq"].shape != p.shape:
            raise ConfigError(f"optimizer state of parameter {k} does not fit it (shape {tuple(p.shape)})")
        st["step"] = st["step"].to(torch.float32)
    sd = opt.state_dict()
    sd["state"] = state
    opt.load_state_dict(sd)


class DriftCorrection:
    """SCAFFOLD's correction of a client's steps (Karimireddy et al. 2020, with Adam as the local optimizer):
    after each backward pass ``apply()`` adds the fixed ``correction`` c - c_i to every parameter's gradient,
    having first summed the loss's own gradient; ``mean()`` is that gradient's mean over the steps, the
    client's next c_i. ``correction``: by parameter name, each the parameter's shape; a name it lacks
    counts as zeros (a client's first round). ConfigError naming the entry when one does not fit."""

    def __init__(self, named: Mapping[str, torch.Tensor], correction: Mapping[str, np.ndarray], what: str = "") -> None:
        unknown = sorted(set(correction) - set(named))
        if unknown:
            raise ConfigError(f"{what}drift correction for unknown parameter(s) {', '.join(unknown)}")
        self.named = named
        self.add: dict[str, torch.Tensor] = {}
        for k, v in correction.items():
            t = torch.as_tensor(np.asarray(v), dtype=named[k].dtype, device=named[k].device)
            if t.shape != named[k].shape or not torch.isfinite(t).all():
                raise ConfigError(f"{what}drift correction {k!r}: shape {tuple(t.shape)} for a parameter of shape "
                                  f"{tuple(named[k].shape)}, or not finite")
            self.add[k] = t
        self.sums = {k: torch.zeros_like(p) for k, p in named.items()}
        self.steps = 0

    def apply(self) -> None:
        """After ``backward()``: note the loss's gradients, then add the correction to them."""
        self.steps += 1
        for k, p in self.named.items():
            if p.grad is None:
                continue
            self.sums[k] += p.grad
            if k in self.add:
                p.grad += self.add[k]

    def mean(self) -> dict[str, np.ndarray]:
        """The loss's gradient averaged over the steps so far (zeros before the first), float32 numpy."""
        n = max(self.steps, 1)
        return {k: (v / n).detach().cpu().numpy().astype(np.float32) for k, v in self.sums.items()}


def proximal_term(params: Sequence[torch.Tensor], global_params: Sequence[torch.Tensor], mu: float) -> torch.Tensor:
    """FedProx's ``mu / 2 * sum ||w - w_global||^2`` over the parameters (differentiable in ``params``)."""
    total = params[0].new_zeros(())
    for p, g in zip(params, global_params, strict=True):
        total = total + (p - g).pow(2).sum()
    return 0.5 * mu * total


def prox_reference(params: Sequence[torch.Tensor], global_weights: Sequence[torch.Tensor] | None,
                   device: torch.device, what: str = "") -> list[torch.Tensor]:
    """FedProx's reference weights: copies of ``global_weights`` (None: of ``params`` as they are now) on
    ``device`` in each parameter's dtype; ConfigError (prefixed by ``what``) when they do not match."""
    src = list(global_weights) if global_weights is not None else [p.detach() for p in params]
    if len(src) != len(params) or any(g.shape != p.shape for g, p in zip(src, params, strict=False)):
        raise ConfigError(f"{what}global_weights must match the model's parameters in number and shape")
    return [g.detach().to(device=device, dtype=p.dtype).clone() for g, p in zip(src, params, strict=True)]


def encode_checked(model: BRNNModel, data: WindowSet | EncodedWindows, device: torch.device,
                   what: str) -> EncodedWindows:
    """``data`` encoded by ``model`` on ``device`` (encoded windows: moved), every value finite
    (DataFormatError naming ``what`` and the array otherwise)."""
    enc = data.to_device(device) if isinstance(data, EncodedWindows) else model.encode(data, device)
    for name in ("rows", "target", "tau"):
        if not bool(torch.isfinite(getattr(enc, name)).all()):
            raise DataFormatError(f"{what} data contain a non-finite value ({name})")
    return enc


def make_adam(params: Sequence[torch.Tensor], cfg: TrainConfig,
              optimizer_state: dict[str, np.ndarray] | None = None) -> torch.optim.Adam:
    """The local optimizer: Adam at ``cfg.lr`` over ``params`` (AdamW, decoupled decay, with
    ``cfg.weight_decay`` > 0), from ``optimizer_state`` (``adam_arrays``) when given, else fresh."""
    opt: torch.optim.Adam = (torch.optim.AdamW(list(params), lr=cfg.lr, weight_decay=cfg.weight_decay)
                             if cfg.weight_decay else torch.optim.Adam(list(params), lr=cfg.lr))
    if optimizer_state:
        load_adam_arrays(opt, optimizer_state)
    return opt


class WeightAverage:
    """The bias-corrected exponential moving average of parameters over ``update()`` calls (one after
    each optimizer step): after t updates with weights w_1..w_t,
    ``a_t = sum_i d^(t-i) (1 - d) w_i / (1 - d^t)``, by the recursion ``a_t = a_(t-1) + c_t (w_t - a_(t-1))``,
    ``c_t = (1 - d) / (1 - d^t)`` (``a_1 = w_1``; before any update, the weights as made). ``applied()``
    holds the average in the parameters for its block and puts the trained weights back after;
    ``load()`` keeps it there."""

    def __init__(self, params: Sequence[torch.Tensor], decay: float) -> None:
        self.params = list(params)
        self.decay = float(decay)
        self.steps = 0
        self.average = [p.detach().clone() for p in self.params]

    @torch.no_grad()
    def update(self) -> None:
        """One step of the average towards the parameters as they are now."""
        self.steps += 1
        c = (1.0 - self.decay) / (1.0 - self.decay**self.steps)
        for a, p in zip(self.average, self.params, strict=True):
            a.lerp_(p.detach(), c)

    @torch.no_grad()
    def load(self) -> None:
        """Copy the average into the parameters."""
        for a, p in zip(self.average, self.params, strict=True):
            p.copy_(a)

    @contextmanager
    def applied(self) -> Iterator[None]:
        """The average in the parameters inside the block, the trained weights back after it."""
        trained = [p.detach().clone() for p in self.params]
        self.load()
        try:
            yield
        finally:
            with torch.no_grad():
                for t, p in zip(trained, self.params, strict=True):
                    p.copy_(t)


def _weights_copy(model: BRNNModel) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def train_local(
    model: BRNNModel,
    train: WindowSet | EncodedWindows,
    cfg: TrainConfig,
    *,
    val: WindowSet | EncodedWindows | None = None,
    global_weights: Sequence[torch.Tensor] | None = None,
    progress: bool = False,
    on_epoch: Callable[[dict[str, float]], None] | None = None,
    optimizer_state: dict[str, np.ndarray] | None = None,
    correction: dict[str, np.ndarray] | None = None,
) -> TrainResult:
    """Train ``model`` in place on ``train`` windows; returns what was done and the validation figures.

    Args:
        model: a BRNNModel or HybridModel (moved to ``cfg.device``).
        train: training windows (WindowSet, encoded here once) or already encoded windows.
        val: validation windows, likewise (None: no validation).
        cfg: the training settings.
        global_weights: FedProx reference weights, in ``model.parameters()`` order.
        progress: show a tqdm bar over the epochs.
        on_epoch: called with each epoch's history record.
        optimizer_state: Adam's state to start from (``TrainResult.optimizer_state`` of an earlier call on
            the same model kind); None: a fresh Adam.
        correction: SCAFFOLD's c - c_i by parameter name, added to every step's gradient (``DriftCorrection``;
            {}: zeros); the result's ``mean_gradient`` is then set. None: no correction.
    """
    device = resolve_device(cfg.device)
    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    model.to(device)
    enc = encode_checked(model, train, device, "training")
    venc = encode_checked(model, val, device, "validation") if val is not None and len(val) else None
    n = len(enc)
    if n == 0 and cfg.epochs > 0:
        raise DataFormatError("no training windows (every trajectory shorter than a window, or all in validation)")
    named = {k: p for k, p in model.named_parameters() if p.requires_grad}
    params = list(named.values())
    ref = prox_reference(params, global_weights, device) if cfg.prox_mu > 0 else []
    opt = make_adam(params, cfg, optimizer_state)
    drift = DriftCorrection(named, correction) if correction is not None else None
    average = WeightAverage(params, cfg.weight_average) if cfg.weight_average > 0 else None
    gen = torch.Generator().manual_seed(int(cfg.seed))
    result = TrainResult(0, 0, 0.0, 0.0, gru_kernel=gru_kernel(model.net.hidden, device))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.epochs, unit="epoch", desc=f"train {model.kind}", leave=True)
    loss_fn = loss_function(cfg.loss)
    stopping = venc is not None and cfg.patience > 0
    best: tuple[float, int, dict[str, torch.Tensor] | None] = (math.inf, 0, None)
    if stopping:
        assert venc is not None
        start = evaluate(model, venc)
        best = (float(start["mean_mae"]), 0, _weights_copy(model))
        result.validation = start
    last_drop = 0  # the epoch of the learning rate's last drop
    model.train()
    t0 = time.perf_counter()
    for epoch in range(cfg.epochs):
        perm = torch.randperm(n, generator=gen).to(device)
        total = torch.zeros((), device=device)
        for i in range(0, n, cfg.batch_size):
            xd, c = enc.gather(perm[i : i + cfg.batch_size])
            loss = loss_fn(model(xd), enc.target[c])
            total += loss.detach() * c.shape[0]
            if ref:
                loss = loss + proximal_term(params, ref, cfg.prox_mu)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if drift is not None:
                drift.apply()
            opt.step()
            if average is not None:
                average.update()
        result.epochs, result.window_passes = epoch + 1, result.window_passes + n
        rec = {"epoch": epoch + 1, "train_loss": float(total) / n, "window_passes": result.window_passes,
               "lr": float(opt.param_groups[0]["lr"])}
        with average.applied() if average is not None else nullcontext():
            report = evaluate(model, venc) if venc is not None else None
            if report is not None:
                rec["val_mean_mae"] = float(report["mean_mae"])
            improved = report is not None and rec["val_mean_mae"] < best[0]
            if stopping and improved:
                best = (rec["val_mean_mae"], epoch + 1, _weights_copy(model))
        result.history.append(rec)
        if on_epoch:
            on_epoch(rec)
        if bar is not None:
            bar.set_postfix({k: f"{v:.4g}" for k, v in rec.items() if k in ("train_loss", "val_mean_mae")})
            bar.update()
        if not stopping:
            result.validation, result.best_epoch = report, epoch + 1
            continue
        assert report is not None
        if improved:
            result.validation = report
        elif epoch + 1 - best[1] >= cfg.patience:
            break
        elif cfg.lr_drop_patience and epoch + 1 - max(best[1], last_drop) >= cfg.lr_drop_patience:
            for group in opt.param_groups:
                group["lr"] *= cfg.lr_drop_factor
            last_drop = epoch + 1
    if stopping and best[2] is not None:
        model.load_state_dict(best[2])
        result.best_epoch = best[1]
    elif average is not None:
        average.load()
    result.seconds = time.perf_counter() - t0
    result.optimizer_state = adam_arrays(opt)
    if drift is not None:
        result.mean_gradient = drift.mean()
    result.windows_per_s = result.window_passes / result.seconds if result.seconds > 0 else 0.0
    if bar is not None:
        bar.close()
    return result


def evaluate(model: BRNNModel, data: WindowSet | EncodedWindows, joint_names: Sequence[str] | None = None,
             batch_size: int = 1024) -> dict[str, Any]:
    """Error report of the model's torque at the window centres against the measured torque:
    ``{"mae": {joint: N m}, "rmse": ..., "r2": ..., "mean_mae": N m, "r2_pooled": eq. 6, "samples": N}``."""
    device = next(model.parameters()).device
    enc = encode_checked(model, data, device, "evaluation")
    if len(enc) == 0:
        raise DataFormatError("no windows to evaluate")
    pred = model.predict(enc, batch_size=batch_size)
    target = enc.tau[enc.centres].double().cpu().numpy()
    names = list(joint_names) if joint_names is not None else list(model.scaling.joint_names)
    return error_report(target, pred.torque, names)


def prior_report(data: WindowSet, joint_names: Sequence[str]) -> dict[str, Any]:
    """Error report of the prior torque alone at the window centres (data prepared with a prior)."""
    if data.prior is None:
        raise DataFormatError("these windows carry no prior torque")
    return error_report(np.asarray(data.target(), float), np.asarray(data.prior[data.centres], float),
                        list(joint_names))
