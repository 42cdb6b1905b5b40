"""Computed-torque tracking on the simulated as-built plant: feedforward, loop, metrics, plots.

Control law at every tick t_k of the loop (``dt`` <= 1 ms, zero-order hold over the tick):

    tau   = u_ff(t_k + dt/2) + Kp (q_d - q) + Kd (dq_d - dq) - Dm (dtheta - w_d)
    tau_c = clip(tau, -effort_max, effort_max)                      (clipped ticks counted)

on the plant's link states q, dq and motor velocity dtheta (noise-free), one RK4 step of
the CasADi plant per tick. Without the motor damping Dm, link-side PD through a series
spring is not robustly stable (see sim/controller.py); the default gains are the
dataset controller's Kp, Kd and Dm, without its integral term (so the feedforward's
errors show). The feedforward depends only on the desired motion and is computed for the
whole run before the loop:

- a window model (:class:`~ifl_hybrid.control.casadi_model.CasadiModel`: BRNN, hybrid,
  prior): its torque at every centre of the model's own grid (100 Hz), from the 25-sample
  window of desired (q, dq, ddq) around it, one ``Function.map`` for all centres, then a
  cubic spline read at the tick midpoints; w_d = dq_d + u_ff' / K (K the catalogue spring
  stiffness: the motor leads the link by the spring deflection the feedforward asks for);
- ``pd``: u_ff = 0, w_d = dq_d (no model: gravity not compensated either);
- ``plant``: the plant's own flexible-joint inverse dynamics (exact u_ff and w_d).

The loop is one CasADi Function per tick (control law + RK4), ``mapaccum`` over chunks of
ticks; a run starts ``settle_s`` before the motion at the state holding the start pose,
with the desired state held there, and every metric is taken over the motion, t in [0, T].
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from ifl_hybrid.atomic_io import save_figure_atomic
from ifl_hybrid.control.casadi_model import CasadiModel
from ifl_hybrid.control.plant_casadi import CasadiPlant, plant_inverse_dynamics
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.robot import Arm
from ifl_hybrid.sim.controller import Gains
from ifl_hybrid.sim.plant import PlantParams


class Motion(Protocol):
    """A desired joint motion: ``sample(t)`` -> q, dq, ddq, each (T, n), at times t (T,) s."""

    @property
    def duration(self) -> float:
        """Length of the motion, s."""
        ...

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired q, dq, ddq, each (len(t), n), at times ``t`` s from the motion's start."""
        ...


@dataclass
class SampledMotion:
    """A desired motion given by samples (a trajectory file): t (N,) s; q, dq, ddq (N, n), cubic in between,
    held at rest outside [t[0], t[-1]]."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def __post_init__(self) -> None:
        self._splines = [CubicSpline(self.t, a, axis=0) for a in (self.q, self.dq, self.ddq)]

    @property
    def duration(self) -> float:
        """Length of the motion, s."""
        return float(self.t[-1] - self.t[0])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired q, dq, ddq, each (len(t), n), at times ``t`` s from the motion's start."""
        tt = np.asarray(t, float) + self.t[0]
        inside = ((tt >= self.t[0]) & (tt <= self.t[-1]))[:, None]
        tc = np.clip(tt, self.t[0], self.t[-1])
        q, dq, ddq = (s(tc) for s in self._splines)
        return q, dq * inside, ddq * inside


@dataclass(frozen=True)
class PDGains:
    """Feedback gains per joint: Kp (N m/rad), Kd (N m s/rad, link velocity), Dm (N m s/rad, motor velocity)."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    dm: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "dm"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            bad = np.flatnonzero(~(np.isfinite(v) & (v > 0)))
            if bad.size:
                raise ConfigError(f"gain {name} must be > 0 on every joint, got {v[bad[0]]:g} on joint {bad[0]}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if not len(self.kp) == len(self.kd) == len(self.dm):
            raise ConfigError(f"gains kp, kd, dm have {len(self.kp)}, {len(self.kd)}, {len(self.dm)} values")

    @classmethod
    def default(cls) -> PDGains:
        """The dataset controller's Kp, Kd, Dm (sim/controller.py Gains), no integral term."""
        g = Gains()
        return cls(g.kp, g.kd, g.dm)

    def check(self, n: int) -> None:
        """Raise ConfigError unless there is one value per joint of an ``n``-joint arm."""
        if len(self.kp) != n:
            raise ConfigError(f"gains have {len(self.kp)} values per gain, the arm has {n} joints")


@dataclass
class Feedforward:
    """u_ff (N, n), N m, at the tick midpoints; w_d (N, n), rad/s, motor-velocity reference at the ticks."""

    name: str
    tau: np.ndarray
    motor_velocity: np.ndarray
    seconds: float = 0.0


def tick_times(duration: float, dt: float, settle_s: float) -> np.ndarray:
    """Tick times t_k (N,) s from -settle_s to the end of the motion (the last state is at t_N = duration)."""
    k0, k1 = round(settle_s / dt), round(duration / dt)
    return np.arange(-k0, k1) * dt


def window_feedforward(model: CasadiModel, motion: Motion, ticks: np.ndarray, dt: float,
                       stiffness: np.ndarray | None = None) -> Feedforward:
    """A window model's torque on its own grid (1 / model.rate_hz), interpolated to the tick midpoints."""
    t0 = time.perf_counter()
    r, L, h = model.rate_hz, model.window, model.window // 2
    centres = np.arange(int(np.floor(ticks[0] * r)) - 2, int(np.ceil((ticks[-1] + dt) * r)) + 3) / r
    times = centres[:, None] + (np.arange(L) - h)[None, :] / r
    q, dq, ddq = (a.reshape(len(centres), L, -1) for a in motion.sample(times.reshape(-1)))
    spline = CubicSpline(centres, model.evaluate(q, dq, ddq)["tau"], axis=0)
    K = np.asarray(PlantParams().stiffness if stiffness is None else stiffness, float)
    w = motion.sample(ticks)[1] + spline(ticks, 1) / K
    return Feedforward(model.name, spline(ticks + dt / 2), w, time.perf_counter() - t0)


def zero_feedforward(motion: Motion, ticks: np.ndarray, n: int) -> Feedforward:
    """PD only: no model, u_ff = 0 and w_d = dq_d."""
    return Feedforward("pd", np.zeros((len(ticks), n)), motion.sample(ticks)[1])


def oracle_feedforward(cplant: CasadiPlant, motion: Motion, ticks: np.ndarray, dt: float) -> Feedforward:
    """The plant's own inverse dynamics (exact): u_ff at the tick midpoints, w_d at the ticks."""
    t0 = time.perf_counter()
    pad = 4                                   # ticks beyond both ends: the derivatives' edges stay outside
    fine = np.concatenate([ticks[0] + dt * np.arange(-pad, 0), ticks, ticks[-1] + dt * np.arange(1, pad + 1)])
    grid = np.repeat(fine, 2) + np.tile([0.0, dt / 2], len(fine))         # ticks and midpoints
    u, w = plant_inverse_dynamics(cplant.plant, *motion.sample(grid), dt / 2)
    N = len(ticks)
    return Feedforward("plant", u[2 * pad + 1:2 * (pad + N):2], w[2 * pad:2 * (pad + N):2], time.perf_counter() - t0)


@dataclass
class Rollout:
    """One closed-loop run: ticks t (N,) s, states x (N + 1, 4n) (x[k] at t_k, x[N] at the end),
    commanded (clipped) torques tau (N, n), N m, clipped flags sat (N, n), rollout wall time (s)."""

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    sat: np.ndarray
    wall_s: float
    dt: float

    @property
    def q(self) -> np.ndarray:
        """Joint positions of the rollout, rad."""
        return self.x[:, : self.tau.shape[1]]

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated seconds per wall second of the rollout."""
        return len(self.t) * self.dt / self.wall_s


class TrackingLoop:
    """The closed loop on one CasADi plant: one tick Function, ``mapaccum`` over ``chunk`` ticks."""

    def __init__(self, cplant: CasadiPlant, effort_max: np.ndarray, dt: float = 1e-3, chunk: int = 1000) -> None:
        if not 0 < dt <= 1e-3:
            raise ConfigError(f"loop step dt must be in (0, 1 ms], got {dt * 1e3:g} ms")
        n = cplant.n
        self.cplant, self.dt, self.chunk, self.n = cplant, float(dt), int(chunk), n
        self.effort_max = np.asarray(effort_max, float)
        x = ca.MX.sym("x", 4 * n)
        qd, dqd, wd, uff, kp, kd, dm = (ca.MX.sym(s, n) for s in ("q_d", "dq_d", "w_d", "u_ff", "kp", "kd", "dm"))
        tau = uff + kp * (qd - x[:n]) + kd * (dqd - x[n:2 * n]) - dm * (x[3 * n:] - wd)
        tmax = ca.DM(self.effort_max)
        tau_c = ca.fmin(ca.fmax(tau, -tmax), tmax)
        x_next = cplant.rk4(self.dt)(x, tau_c)
        self.step = ca.Function("tick", [x, qd, dqd, wd, uff, kp, kd, dm], [x_next, tau_c, ca.fabs(tau) > tmax],
                                ["x", "q_d", "dq_d", "w_d", "u_ff", "kp", "kd", "dm"], ["x_next", "tau", "sat"])
        self.rollout_fn = self.step.mapaccum("rollout", self.chunk, [0], [0])

    def run(self, motion: Motion, ff: Feedforward, gains: PDGains, ticks: np.ndarray,
            x0: np.ndarray | None = None) -> Rollout:
        """Run the loop over ``ticks`` from x0 (default: the state holding the desired start)."""
        gains.check(self.n)
        N, c = len(ticks), self.chunk
        qd, dqd, _ = motion.sample(ticks)
        if x0 is None:
            x0 = self.cplant.state(*(a[0] for a in motion.sample(ticks[:1])))
        pad = -N % c
        cols = [np.pad(a, ((0, pad), (0, 0)), mode="edge").T for a in (qd, dqd, ff.motor_velocity, ff.tau)]
        g = [np.asarray(v, float) for v in (gains.kp, gains.kd, gains.dm)]
        X, T, S = [np.asarray(x0, float).reshape(-1, 1)], [], []
        t0 = time.perf_counter()
        for a in range(0, N + pad, c):
            xs, tau, sat = self.rollout_fn(X[-1][:, -1], *(col[:, a:a + c] for col in cols), *g)
            X.append(np.asarray(xs))
            T.append(np.asarray(tau))
            S.append(np.asarray(sat))
        wall = time.perf_counter() - t0
        x = np.concatenate(X, axis=1).T[: N + 1]
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"{ff.name}: the closed loop diverged (non-finite state); lower the gains")
        return Rollout(ticks, x, np.concatenate(T, 1).T[:N], np.concatenate(S, 1).T[:N] > 0.5, wall, self.dt)


def tracking_metrics(arm: Arm, motion: Motion, run: Rollout, ff: Feedforward | None = None) -> dict[str, Any]:
    """Figures over the motion (t_k >= 0 and the final state): per joint RMS error (rad), EE RMS and max
    Cartesian error (mm, as-built FK = nominal kinematics), RMS torque (N m), clipped ticks, speed."""
    t = np.append(run.t, run.t[-1] + run.dt)
    m = t >= -1e-9
    qd = motion.sample(t[m])[0]
    e = qd - run.q[m]
    ee = np.linalg.norm(arm.fk(qd) - arm.fk(run.q[m]), axis=1) * 1e3
    mt = run.t >= -1e-9
    names = list(arm.short_joint_names)
    return {
        "joint_rms_rad": dict(zip(names, np.sqrt(np.mean(e**2, axis=0)).tolist(), strict=True)),
        "joint_max_rad": dict(zip(names, np.abs(e).max(axis=0).tolist(), strict=True)),
        "ee_rms_mm": float(np.sqrt(np.mean(ee**2))), "ee_max_mm": float(ee.max()),
        "effort_rms_nm": dict(zip(names, np.sqrt(np.mean(run.tau[mt] ** 2, axis=0)).tolist(), strict=True)),
        "effort_rms_total_nm": float(np.sqrt(np.mean(run.tau[mt] ** 2))),
        "saturations": dict(zip(names, run.sat[mt].sum(axis=0).astype(int).tolist(), strict=True)),
        "saturations_total": int(run.sat[mt].sum()),
        "rollout_wall_s": run.wall_s, "real_time_factor": run.rtf,
        "feedforward_s": 0.0 if ff is None else ff.seconds,
    }


def format_table(results: dict[str, dict[str, Any]]) -> str:
    """One row per model: joint RMS (mrad, mean over joints and max), EE RMS/max (mm), effort, clips, RTF."""
    head = (f"{'model':<10} {'joint RMS mrad (mean/max)':>25} {'EE RMS mm':>10} {'EE max mm':>10} "
            f"{'effort RMS N m':>15} {'clipped':>8} {'RTF':>6}")
    lines = [head, "-" * len(head)]
    for name, r in results.items():
        j = np.array(list(r["joint_rms_rad"].values())) * 1e3
        lines.append(f"{name:<10} {f'{j.mean():.3f} / {j.max():.3f}':>25} {r['ee_rms_mm']:>10.3f} "
                     f"{r['ee_max_mm']:>10.3f} {r['effort_rms_total_nm']:>15.2f} {r['saturations_total']:>8d} "
                     f"{r['real_time_factor']:>6.1f}")
    return "\n".join(lines)


def plot_tracking(path: str | Path, arm: Arm, motion: Motion, runs: dict[str, Rollout], title: str,
                  stride: int = 10) -> Path:
    """PNG: desired vs actual EE path (x-y and x-z, base frame, mm), EE error and per-joint errors over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = arm.n
    fig = plt.figure(figsize=(13, 10), constrained_layout=True)
    gs = fig.add_gridspec(4, 4)
    ax_xy, ax_xz, ax_e = fig.add_subplot(gs[0:2, 0:2]), fig.add_subplot(gs[0, 2:]), fig.add_subplot(gs[1, 2:])
    joint_axes = [fig.add_subplot(gs[2 + j // 4, j % 4]) for j in range(n)]
    any_run = next(iter(runs.values()))
    t = any_run.t[any_run.t >= -1e-9][::stride]
    p_d = arm.fk(motion.sample(t)[0]) * 1e3
    ax_xy.plot(p_d[:, 0], p_d[:, 1], "k--", lw=2, label="desired")
    ax_xz.plot(p_d[:, 0], p_d[:, 2], "k--", lw=2, label="desired")
    for name, run in runs.items():
        m = run.t >= -1e-9
        q = run.q[:-1][m][::stride]
        p = arm.fk(q) * 1e3
        ax_xy.plot(p[:, 0], p[:, 1], lw=1, label=name)
        ax_xz.plot(p[:, 0], p[:, 2], lw=1, label=name)
        ax_e.plot(t, np.linalg.norm(p - p_d, axis=1), lw=1, label=name)
        e = (motion.sample(t)[0] - q) * 1e3
        for j, ax in enumerate(joint_axes):
            ax.plot(t, e[:, j], lw=1, label=name)
    ax_xy.set(xlabel="x, mm (base frame)", ylabel="y, mm", title="end-effector path", aspect="equal")
    ax_xz.set(xlabel="x, mm", ylabel="z, mm")
    ax_e.set(xlabel="t, s", ylabel="EE error, mm", yscale="log")
    for j, ax in enumerate(joint_axes):
        ax.set(title=f"{arm.short_joint_names[j]} error", xlabel="t, s", ylabel="mrad")
    ax_xy.legend(fontsize=8)
    fig.suptitle(title)
    out = save_figure_atomic(fig, path, dpi=72, colors=64)  # a 64-colour palette: the PNG ~4x smaller
    plt.close(fig)
    return out


__all__ = ["Feedforward", "Motion", "PDGains", "Rollout", "SampledMotion", "TrackingLoop", "format_table",
           "oracle_feedforward", "plot_tracking", "tick_times", "tracking_metrics", "window_feedforward",
           "zero_feedforward"]
