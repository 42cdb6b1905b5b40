"""Trajectory: one recorded (or simulated) joint-space motion of an arm.

Arrays are shaped (T, n): T samples, n joints in the arm's chain order. Units:
q in rad, dq in rad/s, ddq in rad/s^2, tau (the commanded or measured joint
torque) in N m. ``rate_hz`` is the sampling rate of the rows.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ifl_hybrid.data.resample import every_kth, resample_rows, time_column
from ifl_hybrid.errors import DataFormatError

if TYPE_CHECKING:
    from ifl_hybrid.data.derivatives import DdqEstimator


@dataclass(frozen=True)
class Trajectory:
    """Joint positions, velocities, torques (and optionally accelerations) of one motion.

    Attributes:
        q: joint positions, shape (T, n), rad.
        dq: joint velocities, shape (T, n), rad/s.
        tau: joint torques, shape (T, n), N m.
        rate_hz: sampling rate of the rows, Hz.
        joint_names: names of the n joints, in column order.
        ddq: joint accelerations, shape (T, n), rad/s^2, or None when not known.
        source: where it came from (a file path, or a label), used in error messages.
    """

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    rate_hz: float
    joint_names: tuple[str, ...]
    ddq: np.ndarray | None = None
    source: str = "<array>"
    meta: dict[str, object] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        arrays = {"q": self.q, "dq": self.dq, "tau": self.tau}
        if self.ddq is not None:
            arrays["ddq"] = self.ddq
        T = None
        for name, a in arrays.items():
            if a.ndim != 2 or a.shape[1] != n:
                raise DataFormatError(f"{self.source}: {name} must have shape (T, {n}), got {a.shape}")
            if T is None:
                T = a.shape[0]
            elif a.shape[0] != T:
                raise DataFormatError(f"{self.source}: {name} has {a.shape[0]} rows, expected {T}")
            bad = ~np.isfinite(a)
            if bad.any():
                row, col = np.argwhere(bad)[0]
                raise DataFormatError(
                    f"{self.source}: non-finite value in {name}_{self.joint_names[col]} at row {row}"
                )
        if not (self.rate_hz > 0 and np.isfinite(self.rate_hz)):
            raise DataFormatError(f"{self.source}: sampling rate must be > 0 Hz, got {self.rate_hz}")

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def duration_s(self) -> float:
        """Length of the trajectory, s."""
        return len(self) / self.rate_hz

    @property
    def name(self) -> str:
        """File stem of the source (or the source label)."""
        from pathlib import Path

        return Path(self.source).name.split(".")[0] if self.source else "<array>"

    def _meta_rows(self, index: slice) -> dict[str, object]:
        """``meta`` with its per-row arrays (the time column) cut like the rows."""
        return {k: v[index] if isinstance(v, np.ndarray) and v.shape[:1] == (len(self),) else v
                for k, v in self.meta.items()}

    def downsample(self, factor: int) -> Trajectory:
        """Keep every ``factor``-th row (the paper keeps every 5th: 500 Hz -> 100 Hz)."""
        if int(factor) != factor or factor < 1:
            raise DataFormatError(f"{self.source}: downsampling factor must be an integer >= 1, got {factor}")
        if factor == 1:
            return self
        k = int(factor)
        return replace(
            self,
            q=self.q[::k],
            dq=self.dq[::k],
            tau=self.tau[::k],
            ddq=None if self.ddq is None else self.ddq[::k],
            rate_hz=self.rate_hz / k,
            meta=self._meta_rows(slice(None, None, k)),
        )

    def resample(self, rate_hz: float) -> Trajectory:
        """This trajectory at ``rate_hz`` (Hz), rows (T', n).

        Every k-th row when that is exact (an integer rate ratio: the paper's 500 Hz -> 100 Hz,
        bit-equal to ``downsample(k)``), otherwise anti-aliased resampling from the time column
        (``meta["time"]``) or the rate: see :mod:`ifl_hybrid.data.resample`. A resampled result
        records ``meta["resampled_from_hz"]`` and ``meta["antialias_hz"]``.
        """
        if not (rate_hz > 0 and np.isfinite(rate_hz)):
            raise DataFormatError(f"{self.source}: resampling rate must be > 0 Hz, got {rate_hz}")
        k = every_kth(self, rate_hz)
        if k is not None:
            return self.downsample(k)
        names = ("q", "dq", "tau") + (("ddq",) if self.ddq is not None else ())
        time = time_column(self.meta, len(self))
        block, grid, cutoff = resample_rows(np.concatenate([getattr(self, key) for key in names], axis=1),
                                            time, float(self.rate_hz), rate_hz, self.source)
        n = self.n_joints
        parts = {key: np.ascontiguousarray(block[:, i * n:(i + 1) * n]) for i, key in enumerate(names)}
        meta = {key: v for key, v in self.meta.items()
                if not (isinstance(v, np.ndarray) and v.shape[:1] == (len(self),))}  # per-row entries dropped
        meta |= {"time": grid if time is not None else self.meta.get("time"),
                 "resampled_from_hz": float(self.rate_hz), "antialias_hz": cutoff}
        return replace(self, q=parts["q"], dq=parts["dq"], tau=parts["tau"], ddq=parts.get("ddq"),
                       rate_hz=float(rate_hz), meta=meta)

    def slice(self, start: int, stop: int, label: str | None = None) -> Trajectory:
        """Rows [start, stop) as a new trajectory."""
        return replace(
            self,
            q=self.q[start:stop],
            dq=self.dq[start:stop],
            tau=self.tau[start:stop],
            ddq=None if self.ddq is None else self.ddq[start:stop],
            source=label or f"{self.source}[{start}:{stop}]",
            meta=self._meta_rows(slice(start, stop)),
        )

    def with_accelerations(self, estimator: DdqEstimator | str | None = None) -> Trajectory:
        """This trajectory with ddq (T, n) rad/s^2 estimated from dq when it had none.

        ``estimator``: a :class:`~ifl_hybrid.data.derivatives.DdqEstimator` or its spec
        (``savgol:2:0.21``, ``spline:4``, ``central:5``); None: ``default_ddq(self.rate_hz)``.
        The time column (``meta["time"]``), when present, sets the sampling. A trajectory
        that already holds ddq is returned unchanged, whatever the estimator.
        """
        if self.ddq is not None:
            return self
        from ifl_hybrid.data.derivatives import as_ddq

        time = self.meta.get("time")
        ddq = as_ddq(estimator, self.rate_hz).estimate(
            self.dq, rate_hz=self.rate_hz, time=time if isinstance(time, np.ndarray) else None, source=self.source
        )
        return replace(self, ddq=ddq)

    def cut(self, parts: int) -> list[Trajectory]:
        """Cut into ``parts`` contiguous pieces of (nearly) equal length, named ``<source>_<i>`` (i from 1)."""
        if int(parts) != parts or parts < 1:
            raise DataFormatError(f"{self.source}: number of parts must be an integer >= 1, got {parts}")
        edges = np.linspace(0, len(self), int(parts) + 1).round().astype(int)
        return [
            self.slice(int(a), int(b), label=f"{self.source}_{i + 1}")
            for i, (a, b) in enumerate(itertools.pairwise(edges))
        ]
