"""Temporal windows for the learned models, and the validation block of each trajectory.

Preparation (``prepare_trajectory``): a trajectory recorded at another rate than the
model's (100 Hz by default; the simulated dataset is 500 Hz) first gets its
accelerations at its native rate, then keeps every k-th row when the rate is an
integer multiple (the paper's protocol), else is resampled, anti-aliased
(``Trajectory.resample``, :mod:`ifl_hybrid.data.resample`; the prepared trajectory
records ``resampled_from_hz``). Columns are put in the arm's joint order. For the hybrid model
the rigid-body prior torque is computed here, once, at every prepared sample: on the client,
never in training.

Windows (``WindowSet``): a window is ``length`` consecutive samples (25 at 100 Hz
= 250 ms) of [q, dq]; its target is the torque at the centre sample
``c`` (rows ``c - h .. c + h``, ``h = length // 2``). A window set keeps the rows of
all its trajectories in one contiguous (R, n) array per quantity and only the
centre row of each window, shape (N,): a batch gathers its windows by index, so
no window is ever stored 25 times. A window never crosses a trajectory boundary.

Validation (``split_windows``), ``validation = "blocks"``: one contiguous block of
``val_fraction`` of each trajectory's samples, its start drawn uniformly from the run seed
and the trajectory's name (the same block at every fit of the run, and on every client
that holds the trajectory; it does not wrap round). Validation windows lie wholly
inside the block, training windows wholly outside it: no window straddles an edge.
``validation = "files"``: with at least ``MIN_FILES_FOR_FILE_VALIDATION`` trajectories,
``round(val_fraction x count)`` (at least one) whole trajectories, drawn from the run seed,
are the validation set and the others are trained on whole: a block inside a periodic
motion repeats what the model trained on, so it flatters; held-out files do not. With
fewer trajectories it falls back to blocks.
"""

from __future__ import annotations

import itertools
import os
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.robot import Arm
from ifl_hybrid.settings import setting
from ifl_hybrid.torque_model import TorqueModel

VALIDATION_KINDS = ("blocks", "files")
"""How ``split_windows`` holds out validation data (module docstring)."""
MIN_FILES_FOR_FILE_VALIDATION = 3
"""Fewer trajectories than this are validated on blocks even with ``validation = "files"``."""


@dataclass(frozen=True)
class DataConfig:
    """How recordings become model inputs (the ``[data]`` table of a run config).

    Attributes:
        window: samples per window (odd); the one place the window length is set.
        stride: training window stride, samples.
        rate_hz: the model rate, Hz (faster files are brought down to it).
        val_fraction: the validation block of each trajectory, fraction of its samples.
        file_rate_hz: the rate of files that record none (no time column), Hz; None: from the files.
        ddq: the acceleration estimator spec (``auto``: the default for the file's rate; see
            ``data/derivatives.py``), used wherever a prior needs ddq.
        validation: ``blocks`` (a block of each trajectory) or ``files`` (whole held-out trajectories
            when there are enough; module docstring).
    """

    window: int = setting(25, flag="--window", help="samples per window, odd")
    stride: int = setting(1, flag="--stride", help="training window stride, samples")
    rate_hz: float = setting(100.0, flag="--rate", help="model rate, Hz; other rates are brought to it")
    val_fraction: float = setting(0.2, flag="--val-fraction", help="validation block per trajectory, fraction")
    file_rate_hz: float | None = setting(None, flag="--file-rate", help="rate of the files, Hz, when they record none")
    ddq: str = setting("auto", flag="--ddq", help="acceleration estimator: auto (default per rate), "
                       "savgol:ORDER:WINDOW_S, spline:..., central:CUTOFF_HZ (docs/prior.md)")
    validation: str = setting("blocks", flag="--validation", choices=VALIDATION_KINDS,
                              help="validation data: blocks (a block of each file) or files (whole held-out files)")

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 3 or self.window % 2 == 0:
            raise ConfigError(f"data.window (window length) must be an odd integer >= 3, got {self.window}")
        if isinstance(self.stride, bool) or int(self.stride) != self.stride or self.stride < 1:
            raise ConfigError(f"data.stride (window stride) must be an integer >= 1, got {self.stride}")
        if not (isinstance(self.rate_hz, int | float) and self.rate_hz > 0 and np.isfinite(self.rate_hz)):
            raise ConfigError(f"data.rate-hz (model rate) must be > 0 Hz, got {self.rate_hz}")
        if not (isinstance(self.val_fraction, int | float) and 0 <= self.val_fraction < 1):
            raise ConfigError(f"data.val-fraction (validation fraction) must be in [0, 1), got {self.val_fraction}")
        if self.file_rate_hz is not None and not (self.file_rate_hz > 0 and np.isfinite(self.file_rate_hz)):
            raise ConfigError(f"data.file-rate-hz must be > 0 Hz (or absent), got {self.file_rate_hz}")
        if self.validation not in VALIDATION_KINDS:
            raise ConfigError(f"data.validation must be one of {', '.join(VALIDATION_KINDS)}, got {self.validation!r}")
        if not isinstance(self.ddq, str) or not self.ddq:
            raise ConfigError(f"data.ddq must be an estimator spec such as 'auto' or 'savgol:2:0.21', got {self.ddq!r}")
        if self.ddq != "auto":
            from ifl_hybrid.data.derivatives import parse_ddq

            object.__setattr__(self, "ddq", str(parse_ddq(self.ddq)))

    @property
    def length(self) -> int:
        """The window length (``window``), samples."""
        return int(self.window)

    def to_dict(self) -> dict[str, Any]:
        """The table as a plain dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DataConfig:
        """From ``to_dict()`` or a ``[data]`` table; unknown keys are a ConfigError."""
        return cls(**checked_keys(cls, d, "data"))


def checked_keys(cls: type, d: dict[str, Any], table: str) -> dict[str, Any]:
    """``d`` with dashes as underscores, refusing keys that are not fields of dataclass ``cls``."""
    known = [f.name for f in fields(cls)]
    out = {str(k).replace("-", "_"): v for k, v in d.items()}
    unknown = sorted(k for k in out if k not in known)
    if unknown:
        raise ConfigError(f"[{table}]: unknown key(s) {', '.join(k.replace('_', '-') for k in unknown)}; "
                          f"keys: {', '.join(k.replace('_', '-') for k in known)}")
    return out


@dataclass(frozen=True, eq=False)
class PreparedTrajectory:
    """A trajectory at the model rate, in the arm's joint order, with its prior torque.

    Attributes:
        name: label used for the validation block and in messages.
        q, dq, tau: shape (T, n); rad, rad/s, N m.
        prior: prior torque at every sample, shape (T, n), N m, or None (pure model).
        rate_hz: the model rate.
        resampled_from_hz: the file's native rate when it was resampled (not an integer multiple
            of the model rate; see :mod:`ifl_hybrid.data.resample`), else None.
        antialias_hz: cutoff of the anti-aliasing low-pass of that resampling, Hz (None: no filter).
    """

    name: str
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    rate_hz: float
    prior: np.ndarray | None = None
    resampled_from_hz: float | None = None
    antialias_hz: float | None = None

    def __post_init__(self) -> None:
        arrays = {"q": self.q, "dq": self.dq, "tau": self.tau}
        if self.prior is not None:
            arrays["prior"] = self.prior
        shape = self.q.shape
        for key, a in arrays.items():
            if a.ndim != 2 or a.shape != shape:
                raise DataFormatError(f"{self.name}: {key} has shape {a.shape}, expected {shape}")
            bad = ~np.isfinite(a)
            if bad.any():
                row, col = np.argwhere(bad)[0]
                raise DataFormatError(f"{self.name}: non-finite {key} value at row {row}, joint column {col}")

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def slice(self, start: int, stop: int, name: str | None = None) -> PreparedTrajectory:
        """Rows [start, stop) as a new prepared trajectory."""
        p = None if self.prior is None else self.prior[start:stop]
        return PreparedTrajectory(name or f"{self.name}[{start}:{stop}]", self.q[start:stop],
                                  self.dq[start:stop], self.tau[start:stop], self.rate_hz, p,
                                  self.resampled_from_hz, self.antialias_hz)

    @property
    def resampling(self) -> str | None:
        """One line saying how the trajectory was resampled, or None when it was not."""
        if self.resampled_from_hz is None:
            return None
        how = f"anti-aliased at {self.antialias_hz:g} Hz" if self.antialias_hz else "interpolated, no filter needed"
        return f"resampled from {self.resampled_from_hz:.6g} Hz to {self.rate_hz:g} Hz ({how})"

    def cut(self, parts: int) -> list[PreparedTrajectory]:
        """``parts`` contiguous pieces of (nearly) equal length, named ``<name>_<i>`` (i from 1),
        with the same edges as ``Trajectory.cut``."""
        if int(parts) != parts or parts < 1:
            raise ConfigError(f"{self.name}: number of parts must be an integer >= 1, got {parts}")
        edges = np.linspace(0, len(self), int(parts) + 1).round().astype(int)
        return [self.slice(int(a), int(b), f"{self.name}_{i + 1}")
                for i, (a, b) in enumerate(itertools.pairwise(edges))]


def with_ddq(traj: Trajectory, ddq: str = "auto") -> Trajectory:
    """``traj`` with its accelerations estimated by the ``ddq`` spec (``auto``: the default for its rate)."""
    return traj.with_accelerations(None if ddq == "auto" else ddq)


def prepare_trajectory(traj: Trajectory, arm: Arm, rate_hz: float = 100.0,
                       prior: TorqueModel | None = None, ddq: str = "auto") -> PreparedTrajectory:
    """Bring a trajectory to the model rate and the arm's joint order; add the prior torque.

    Accelerations (only needed by the prior) come from the native rate; then
    ``Trajectory.resample(rate_hz)``: every k-th row when the rate is an integer multiple
    (exactly today's ``downsample(k)``), else anti-aliased resampling of q, dq, tau and ddq
    alike (recorded in ``resampled_from_hz`` / ``antialias_hz``).
    """
    cols = trajectory_columns(arm, traj)
    t = with_ddq(traj, ddq) if prior is not None else traj
    t = t.resample(rate_hz)
    q, dq, tau = t.q[:, cols], t.dq[:, cols], t.tau[:, cols]
    p = None
    if prior is not None:
        assert t.ddq is not None
        p = np.asarray(prior.torque(q, dq, t.ddq[:, cols]), dtype=float)
    return PreparedTrajectory(traj.name, q, dq, tau, rate_hz, p, _hz(t.meta, "resampled_from_hz"),
                              _hz(t.meta, "antialias_hz"))


def _hz(meta: dict[str, object], key: str) -> float | None:
    v = meta.get(key)
    return float(v) if isinstance(v, int | float) else None


@dataclass(frozen=True, eq=False)
class WindowSet:
    """Windows over the rows of one or more trajectories.

    Attributes:
        q, dq, tau: all rows, shape (R, n), float32; rad, rad/s, N m.
        prior: prior torque of every row, shape (R, n), N m, or None.
        centres: the centre row of each window, shape (N,), int64.
        length: samples per window (odd).
        segments: (name, first row, stop row) of each trajectory in the row arrays.
    """

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    prior: np.ndarray | None
    centres: np.ndarray
    length: int
    segments: tuple[tuple[str, int, int], ...] = field(default=())

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def half(self) -> int:
        """Samples on each side of a window's centre."""
        return self.length // 2

    def rows(self) -> np.ndarray:
        """Row index of every sample of every window, shape (N, length)."""
        return self.centres[:, None] + np.arange(-self.half, self.half + 1)[None, :]

    def target(self) -> np.ndarray:
        """Torque at each window's centre, shape (N, n), N m."""
        return self.tau[self.centres]

    def segment_groups(self) -> np.ndarray:
        """The trajectory (index into ``segments``) of each window's centre, shape (N,), int64; all 0
        without segments."""
        if not self.segments:
            return np.zeros(len(self), np.int64)
        starts = np.asarray([s[1] for s in self.segments])
        return np.searchsorted(starts, self.centres, side="right").astype(np.int64) - 1

    def with_centres(self, centres: np.ndarray) -> WindowSet:
        """The same rows with another selection of windows."""
        return WindowSet(self.q, self.dq, self.tau, self.prior, np.asarray(centres, dtype=np.int64),
                         self.length, self.segments)


def _stack(trajs: Sequence[PreparedTrajectory], length: int) -> tuple[dict[str, np.ndarray | None], list[int]]:
    if not trajs:
        raise DataFormatError("no trajectories to make windows from")
    has_prior = {t.prior is not None for t in trajs}
    if len(has_prior) > 1:
        raise DataFormatError("some trajectories have a prior torque and others not")
    n = {t.q.shape[1] for t in trajs}
    if len(n) > 1:
        raise DataFormatError(f"trajectories differ in joint count: {sorted(n)}")
    for t in trajs:
        if len(t) < length:
            raise DataFormatError(f"{t.name}: {len(t)} samples at {t.rate_hz:g} Hz, fewer than one "
                                  f"{length}-sample window ({1000 * length / t.rate_hz:g} ms)")
    offsets = np.cumsum([0] + [len(t) for t in trajs]).tolist()

    def cat(key: str) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([getattr(t, key) for t in trajs]), dtype=np.float32)

    arrays: dict[str, np.ndarray | None] = {k: cat(k) for k in ("q", "dq", "tau")}
    arrays["prior"] = cat("prior") if True in has_prior else None
    return arrays, offsets


def make_windows(trajs: Sequence[PreparedTrajectory], length: int = 25, stride: int = 1) -> WindowSet:
    """Every full window of every trajectory, centres ``stride`` samples apart."""
    DataConfig(length, stride)
    arrays, offsets = _stack(trajs, length)
    h = length // 2
    centres = [o + np.arange(h, len(t) - h, stride) for t, o in zip(trajs, offsets, strict=False)]
    segs = tuple((t.name, o, o + len(t)) for t, o in zip(trajs, offsets, strict=False))
    return WindowSet(arrays["q"], arrays["dq"], arrays["tau"], arrays["prior"],  # type: ignore[arg-type]
                     np.concatenate(centres).astype(np.int64), length, segs)


def validation_block(n_rows: int, fraction: float, seed: int, name: str) -> tuple[int, int]:
    """Rows [start, stop) of the trajectory's validation block (stop - start = round(fraction * n_rows)).

    The start is uniform over the possible positions, drawn from (seed, crc32(name)), so
    it is the same every time for a given run seed and trajectory.
    """
    size = round(fraction * n_rows)
    if size <= 0:
        return (0, 0)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode())])
    start = int(rng.integers(0, n_rows - size + 1))
    return (start, start + size)


def validation_files(names: Sequence[str], fraction: float, seed: int) -> set[str] | None:
    """The trajectories held out whole for validation (``validation = "files"``): round(fraction x count),
    at least one, drawn from the seed and the sorted names; None (use blocks) with fewer than
    ``MIN_FILES_FOR_FILE_VALIDATION`` trajectories or a zero fraction."""
    if len(names) < MIN_FILES_FOR_FILE_VALIDATION or fraction <= 0:
        return None
    ordered = sorted(names)
    k = min(max(1, round(fraction * len(ordered))), len(ordered) - 1)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32("\n".join(ordered).encode())])
    return {ordered[i] for i in rng.choice(len(ordered), size=k, replace=False)}


@dataclass(frozen=True, eq=False)
class Split:
    """Training and validation windows, and each trajectory's validation block (rows, local)."""

    train: WindowSet
    val: WindowSet
    blocks: dict[str, tuple[int, int]]
    held_out: tuple[str, ...] = ()
    """The trajectories held out whole for validation (``validation = "files"``), sorted; () for blocks."""


def split_windows(trajs: Sequence[PreparedTrajectory], cfg: DataConfig = DataConfig(),
                  seed: int = 0) -> Split:
    """Training windows (stride ``cfg.stride``) outside each trajectory's validation block,
    validation windows (stride 1) inside it. Both share the same row arrays."""
    arrays, offsets = _stack(trajs, cfg.length)
    h = cfg.length // 2
    train, val, blocks = [], [], {}
    held = validation_files([t.name for t in trajs], cfg.val_fraction, seed) if cfg.validation == "files" else None
    for t, o in zip(trajs, offsets, strict=False):
        if held is None:
            a, b = validation_block(len(t), cfg.val_fraction, seed, t.name)
        else:
            a, b = (0, len(t)) if t.name in held else (0, 0)
        blocks[t.name] = (a, b)
        c = np.arange(h, len(t) - h)
        outside = (c + h < a) | (c - h >= b)
        train.append(o + c[outside & ((c - h) % cfg.stride == 0)])
        val.append(o + c[(c - h >= a) & (c + h < b)])
    segs = tuple((t.name, o, o + len(t)) for t, o in zip(trajs, offsets, strict=False))
    base = WindowSet(arrays["q"], arrays["dq"], arrays["tau"], arrays["prior"],  # type: ignore[arg-type]
                     np.zeros(0, np.int64), cfg.length, segs)
    return Split(base.with_centres(np.concatenate(train)), base.with_centres(np.concatenate(val)), blocks,
                 tuple(sorted(held)) if held else ())


def prepare_files(paths: Sequence[str | os.PathLike[str]], arm: Arm, data: DataConfig | float = 100.0,
                  prior: TorqueModel | None = None, file_rate_hz: float | None = None) -> list[PreparedTrajectory]:
    """Load trajectory files (either layout) and prepare each for the model (see ``prepare_trajectory``).

    ``data``: the run's DataConfig (model rate, file rate, ddq estimator), or just the model rate
    in Hz (then ``file_rate_hz`` and the default estimator).
    """
    from ifl_hybrid.data import load_trajectory

    cfg = data if isinstance(data, DataConfig) else DataConfig(rate_hz=float(data), file_rate_hz=file_rate_hz)
    return [prepare_trajectory(load_trajectory(p, rate_hz=cfg.file_rate_hz), arm, cfg.rate_hz, prior, ddq=cfg.ddq)
            for p in paths]


def file_windows(paths: Sequence[str | os.PathLike[str]], arm: Arm, data: DataConfig,
                 prior: TorqueModel | None = None) -> WindowSet:
    """Every window (stride 1) of the trajectory files ``paths``, prepared for a model on ``prior``
    (``prepare_files`` with the run's DataConfig): the windows a model is scored on."""
    return make_windows(prepare_files(paths, arm, data, prior), data.window, 1)
