"""The measurement chain: what the simulated arm logs, as a real Baxter's joint_states would.

A real Baxter publishes joint position, velocity and effort (``/robot/joint_states``, about
100 Hz). Rethink's SDK documents the effort as measured: ``actual_effort`` is the "measured
effort ... via the spring deflection sensors in each series elastic actuator"
(sdk.rethinkrobotics.com/wiki/Gravity_Compensation, baxter_core_msgs/SEAJointState; the wiki's
Arms page: the spring lets the SEA "measure torque output"). So the logged effort is the SEA
spring torque K dz(theta - q), not the motor command: motor inertia and motor-side friction do
not reach it, link-side friction and the cables do. The real recordings in shared/data show the
rest of the chain (docs/simulator.md): positions on a grid of 2 pi / 16384 rad, velocities on a
grid of pi / 8000 rad/s, efforts on a grid of 0.004 N m, and a velocity that lags the central
difference of the positions by about 1.5 samples at 100 Hz (15 ms).

:class:`LogChain` models it per controller tick (rate f_c, period dt_c):

    q_log   = quantise(q, 2 pi / encoder_counts)
    v_raw   = (q_log[k] - q_log[k-1]) / dt_c                  backward difference of the encoder
    v_est  += dt_c / (tau_v + dt_c) (v_raw - v_est)            first-order low-pass, time constant tau_v
    dq_log  = quantise(v_est, velocity_step)
    tau_log = quantise(K dz(theta - q), effort_step)          (effort = "sea"; "command": tau_cmd)

and logs a row every f_c / record_hz ticks, each row taken ``jitter`` ticks early or late
(Gaussian of std ``jitter_s``, rounded to ticks, within half a period): the files have no time
column, so jitter becomes an error of the toolkit's differentiated accelerations, as on the
real arm. ``LogChain()`` (all zero, effort "command") logs what the controller measured and
commanded, today's chain.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ifl_hybrid.errors import ConfigError

EFFORTS = ("command", "sea")


@dataclass(frozen=True)
class LogChain:
    """How the logged q, dq and tau are made (see the module docstring).

    Attributes:
        effort: ``sea`` (the spring-deflection torque, what Baxter logs) or ``command`` (tau_cmd).
        encoder_counts: counts per turn of the logged position (0: log the controller's noisy q).
        velocity_time_constant_s: tau_v of the velocity estimate, s (0: log the controller's noisy dq).
        velocity_step: grid of the logged velocity, rad/s (0: none).
        effort_step: grid of the logged effort, N m (0: none).
        jitter_s: standard deviation of the log stamps' jitter, s (0: none).
    """

    effort: str = "command"
    encoder_counts: int = 0
    velocity_time_constant_s: float = 0.0
    velocity_step: float = 0.0
    effort_step: float = 0.0
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        if self.effort not in EFFORTS:
            raise ConfigError(f"log.effort must be one of {', '.join(EFFORTS)}, got {self.effort!r}")
        if int(self.encoder_counts) != self.encoder_counts or self.encoder_counts < 0:
            raise ConfigError(f"log.encoder_counts must be an integer >= 0, got {self.encoder_counts!r}")
        for k in ("velocity_time_constant_s", "velocity_step", "effort_step", "jitter_s"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"log.{k} must be a finite value >= 0, got {v!r}")
        if self.velocity_time_constant_s and not self.encoder_counts:
            raise ConfigError("log.velocity_time_constant_s needs log.encoder_counts (the estimate differentiates "
                              "the encoder)")

    @property
    def estimates(self) -> bool:
        """Whether the logged q and dq come from the encoder chain (else from the controller's measurement)."""
        return bool(self.encoder_counts)

    def as_dict(self) -> dict[str, object]:
        """The chain's settings as a dict."""
        return asdict(self)


def quantise(x: np.ndarray, step: float) -> np.ndarray:
    """The values x rounded to the grid ``step`` (unchanged for step 0)."""
    return np.rint(x / step) * step if step else x


def jitter_ticks(chain: LogChain, rows: int, per_rec: int, controller_hz: float,
                 rng: np.random.Generator) -> np.ndarray | None:
    """Tick offsets (rows,) of the logged rows: round(N(0, jitter_s) f_c), within +-(per_rec - 1) // 2;
    the first and last rows are not moved (they stay inside their trajectory). None without jitter."""
    limit = (per_rec - 1) // 2
    if not chain.jitter_s or not limit:
        return None
    j = np.clip(np.round(rng.normal(0.0, chain.jitter_s * controller_hz, rows)), -limit, limit).astype(np.int64)
    j[0] = j[-1] = 0
    return j


@dataclass
class VelocityEstimator:
    """The encoder chain of B lanes: quantised positions and the filtered velocity estimate, per tick.

    ``encoder_step`` (rad) and ``gain`` (the low-pass's dt_c / (tau_v + dt_c)) are derived once in
    :meth:`start`, not every tick."""

    chain: LogChain
    dt: float
    encoder_step: float
    gain: float
    q_prev: np.ndarray
    v: np.ndarray

    @classmethod
    def start(cls, chain: LogChain, dt: float, q: np.ndarray, dq: np.ndarray) -> VelocityEstimator:
        """An estimator at rest-consistent start states q, dq (B, n)."""
        step = 2 * np.pi / chain.encoder_counts
        gain = dt / (chain.velocity_time_constant_s + dt)
        return cls(chain, dt, step, gain, quantise(q, step), dq.copy())

    def reset(self, lanes: list[int], q: np.ndarray, dq: np.ndarray) -> None:
        """Restart ``lanes`` at true states q, dq (len(lanes), n)."""
        self.q_prev[lanes] = quantise(q, self.encoder_step)
        self.v[lanes] = dq

    def update(self, q: np.ndarray) -> None:
        """One controller tick at true link angles q (B, n)."""
        qq = quantise(q, self.encoder_step)
        self.v += self.gain * ((qq - self.q_prev) / self.dt - self.v)
        self.q_prev = qq

    def logged(self) -> tuple[np.ndarray, np.ndarray]:
        """The logged q (rad) and dq (rad/s), (B, n)."""
        return self.q_prev, quantise(self.v, self.chain.velocity_step)

    def run(self, q: np.ndarray, dq: np.ndarray, resets: dict[int, list[int]]) -> tuple[np.ndarray, np.ndarray]:
        """``update`` over a chunk of T ticks at once: true link angles q (T, B, n) and velocities dq
        (T, B, n), ``resets`` {tick in the chunk: lanes restarted there at (q, dq) of that tick}, as
        ``reset`` then ``update`` at that tick. Returns, after each tick's update, the quantised q (T, B, n)
        and the velocity estimate (T, B, n) (not yet on the velocity grid: ``quantise`` what is logged).
        The same operations as tick by tick (the same numbers); the encoder and its difference are
        vectorised over the chunk, only the first-order filter's recursion runs per tick."""
        qq = quantise(q, self.encoder_step)
        r = np.empty_like(qq)
        np.subtract(qq[0], self.q_prev, out=r[0])
        np.subtract(qq[1:], qq[:-1], out=r[1:])
        for k, lanes in resets.items():          # reset then update: q_prev = quantise(q) there, no step
            r[k, lanes] = 0.0
        r /= self.dt
        v = np.empty((len(qq) + 1, *qq.shape[1:]))
        v[0] = self.v
        g = self.gain
        for k in range(len(qq)):                 # v += gain (r - v), as update does
            prev = v[k]
            if k in resets:
                prev = prev.copy()
                prev[resets[k]] = dq[k, resets[k]]
            nxt = v[k + 1]
            np.subtract(r[k], prev, out=nxt)
            np.multiply(g, nxt, out=nxt)
            np.add(prev, nxt, out=nxt)
        self.q_prev, self.v = qq[-1].copy(), v[-1].copy()
        return qq, v[1:]


__all__ = ["EFFORTS", "LogChain", "VelocityEstimator", "jitter_ticks", "quantise"]
