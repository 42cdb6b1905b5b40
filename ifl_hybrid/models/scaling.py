"""Fixed scaling of the learned models' inputs and targets (not data statistics).

The paper scales every quantity min-max to [0, 1] with fixed limits, so that a
model trained on one client means the same on every other:

- joint positions by the arm's joint limits (URDF), rad;
- joint velocities by +-2 rad/s (s0, s1, e0, e1) and +-4 rad/s (w0, w1, w2), Baxter;
- torques by +-50 N m (s0, s1, e0, e1) and +-15 N m (w0, w1, w2), Baxter.

``x_s = (x - low) / (high - low)``; targets are un-scaled the same way before any
error in N m is computed. Other arms take their velocity and effort limits from
the URDF.

The hybrid model's *residual* target (measured torque minus prior, N m) is small
and centred on zero, so it has its own fixed scale: ``r_s = r / r_max`` with
``r_max = residual_fraction * tau_max`` per joint (default 0.2: +-10 N m on
s0..e1, +-3 N m on the wrist, about the size of the real Baxter's residuals).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.robot import BAXTER_JOINTS, Arm

BAXTER_VELOCITY_LIMIT = (2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0)
"""rad/s, joints s0 s1 e0 e1 w0 w1 w2 (the paper's scaling)."""
BAXTER_TORQUE_LIMIT = (50.0, 50.0, 50.0, 50.0, 15.0, 15.0, 15.0)
"""N m, joints s0 s1 e0 e1 w0 w1 w2 (the paper's scaling)."""


def _vec(name: str, values: Sequence[float], n: int) -> tuple[float, ...]:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.shape[0] != n:
        raise ConfigError(f"scaling: {name} has {a.shape[0]} values for {n} joints")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"scaling: {name} must be finite, got {a.tolist()}")
    return tuple(float(v) for v in a)


@dataclass(frozen=True)
class MinMaxScaling:
    """Fixed min-max limits of positions (rad), velocities (rad/s) and torques (N m).

    Attributes:
        joint_names: the n joints, in column order.
        q_low, q_high: position limits, n values each, rad.
        dq_max: velocity limits (the range is [-dq_max, dq_max]), n values, rad/s.
        tau_max: torque limits (range [-tau_max, tau_max]), n values, N m.
        residual_fraction: the hybrid's residual scale as a fraction of tau_max.
    """

    joint_names: tuple[str, ...]
    q_low: tuple[float, ...]
    q_high: tuple[float, ...]
    dq_max: tuple[float, ...]
    tau_max: tuple[float, ...]
    residual_fraction: float = 0.2

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if n == 0:
            raise ConfigError("scaling: no joints")
        for name in ("q_low", "q_high", "dq_max", "tau_max"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), n))
        bad = [j for j, lo, hi in zip(self.joint_names, self.q_low, self.q_high, strict=True) if not hi > lo]
        if bad:
            raise ConfigError(f"scaling: position limits need high > low; not so for joint(s) {', '.join(bad)}")
        for name in ("dq_max", "tau_max"):
            bad = [j for j, v in zip(self.joint_names, getattr(self, name), strict=True) if not v > 0]
            if bad:
                raise ConfigError(f"scaling: {name} must be > 0; not so for joint(s) {', '.join(bad)}")
        if not (self.residual_fraction > 0 and np.isfinite(self.residual_fraction)):
            raise ConfigError(f"scaling: residual_fraction must be > 0, got {self.residual_fraction}")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    # ------------------------------------------------------------------ arrays
    def input_low(self) -> np.ndarray:
        """Lower limits of the 2n inputs [q, dq], shape (2n,)."""
        return np.concatenate([self.q_low, -np.asarray(self.dq_max)])

    def input_range(self) -> np.ndarray:
        """The span high - low of the 2n inputs [q, dq], shape (2n,)."""
        return np.concatenate([np.subtract(self.q_high, self.q_low), 2 * np.asarray(self.dq_max)])

    def residual_max(self) -> np.ndarray:
        """The hybrid's residual scale r_max per joint, shape (n,), N m."""
        return self.residual_fraction * np.asarray(self.tau_max)

    # ------------------------------------------------------------------ maps
    def scale_inputs(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """[q, dq] (T, n) each -> scaled inputs (T, 2n) in [0, 1] inside the limits, float32."""
        x = np.concatenate([np.asarray(q, dtype=float), np.asarray(dq, dtype=float)], axis=-1)
        return ((x - self.input_low()) / self.input_range()).astype(np.float32)

    def scale_torque(self, tau: np.ndarray) -> np.ndarray:
        """Torques (T, n), N m -> [0, 1] inside +-tau_max."""
        t = np.asarray(self.tau_max)
        return (np.asarray(tau, dtype=float) + t) / (2 * t)

    def unscale_torque(self, tau_s: np.ndarray) -> np.ndarray:
        """Scaled torques (T, n) -> N m (the inverse of ``scale_torque``)."""
        t = np.asarray(self.tau_max)
        return np.asarray(tau_s, dtype=float) * (2 * t) - t

    def scale_residual(self, r: np.ndarray) -> np.ndarray:
        """Residual torques (T, n), N m -> r / r_max."""
        return np.asarray(r, dtype=float) / self.residual_max()

    def unscale_residual(self, r_s: np.ndarray) -> np.ndarray:
        """Scaled residuals (T, n) -> N m."""
        return np.asarray(r_s, dtype=float) * self.residual_max()

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """The scaling as a JSON-ready dict."""
        return {
            "joint_names": list(self.joint_names),
            "q_low": list(self.q_low),
            "q_high": list(self.q_high),
            "dq_max": list(self.dq_max),
            "tau_max": list(self.tau_max),
            "residual_fraction": self.residual_fraction,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MinMaxScaling:
        """The scaling of a ``to_dict`` mapping (ConfigError when it is incomplete)."""
        try:
            return cls(tuple(d["joint_names"]), d["q_low"], d["q_high"], d["dq_max"], d["tau_max"],
                       float(d.get("residual_fraction", 0.2)))
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"scaling: incomplete scaling record ({exc})") from exc

    def check_same(self, other: MinMaxScaling, where: str) -> None:
        """Raise ConfigError naming the first difference between two scalings."""
        if self.n != other.n:
            raise ConfigError(f"{where}: the model has {self.n} joints, the data {other.n}")
        if tuple(self.joint_names) != tuple(other.joint_names):
            raise ConfigError(f"{where}: joint names differ: model {list(self.joint_names)}, "
                              f"data {list(other.joint_names)}")
        for name in ("q_low", "q_high", "dq_max", "tau_max"):
            a, b = np.asarray(getattr(self, name)), np.asarray(getattr(other, name))
            if not np.allclose(a, b, rtol=1e-9, atol=1e-12):
                j = int(np.argmax(np.abs(a - b)))
                raise ConfigError(f"{where}: scaling {name} differs on joint {self.joint_names[j]}: "
                                  f"model {a[j]:g}, data {b[j]:g}")


def paper_scaling(arm: Arm, residual_fraction: float = 0.2) -> MinMaxScaling:
    """The paper's fixed limits for a Baxter arm; URDF velocity and effort limits for other arms."""
    names = arm.short_joint_names
    if tuple(names) == BAXTER_JOINTS:
        dq, tau = BAXTER_VELOCITY_LIMIT, BAXTER_TORQUE_LIMIT
    else:
        dq, tau = tuple(arm.v_max), tuple(arm.effort_max)
        bad = [j for j, v, t in zip(names, dq, tau, strict=True) if not (v > 0 and t > 0 and np.isfinite(v + t))]
        if bad:
            raise ConfigError(f"arm {arm.name}: no usable velocity/effort limit in the URDF for joint(s) "
                              f"{', '.join(bad)}; give the scaling limits explicitly")
    return MinMaxScaling(tuple(names), tuple(arm.q_lower), tuple(arm.q_upper), dq, tau, residual_fraction)
