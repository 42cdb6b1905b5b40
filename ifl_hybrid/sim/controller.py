"""Joint-level tracking controller and the batched closed-loop simulation.

The controller sees only measured states: link angle and velocity and the motor
velocity, each with Gaussian sensor noise. Per joint, at ``rate_hz``:

    e    = q_d - q_meas,   z += e / rate_hz  (clamped to +-integral_limit)
    tau  = u_ff + Kp e + Ki z + Kd (dq_d - dq_meas) - Dm (dtheta_meas - dtheta_d)
    tau_cmd = clip(tau, -effort_max, effort_max)          (recorded)

with the feedforward u_ff from the NOMINAL model (:class:`Feedforward`: the
prior torque RNEA_nominal - tau_s1_nominal, carried through the nominal
series-elastic actuator). Link-side feedback through a series spring is stable
only for Kp below the spring stiffness and for motor damping Dm large enough
against the link damping Kd (per joint, a fourth-order Routh condition gives
Dm > B Kd / m_link); the gains were chosen from the closed-loop eigenvalues of
the arm linearised at the six workspaces' rest postures, discretised at 1 kHz,
and checked in simulation (docs/simulator.md).

The closed loop runs B lanes together; a lane plays several trajectories (or
pieces of long ones) one after another, so a profile packs into lanes of similar
length and one ABA call per step serves all of them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm
from ifl_hybrid.sim.ik import JointPath
from ifl_hybrid.sim.lane_plant import LaneFeedforward, LanePlant
from ifl_hybrid.sim.plant import SEAPlant, _per_joint
from ifl_hybrid.sim.sensing import LogChain, VelocityEstimator, quantise


@dataclass(frozen=True)
class Gains:
    """Controller gains per joint (s0..w2) and rate."""

    kp: tuple[float, ...] = _per_joint(520.0, 120.0)      # N m/rad
    ki: tuple[float, ...] = _per_joint(2600.0, 600.0)     # N m/(rad s)
    kd: tuple[float, ...] = _per_joint(4.0, 0.2)          # N m s/rad, on link velocity
    dm: tuple[float, ...] = _per_joint(35.0, 2.0)         # N m s/rad, on motor velocity
    integral_limit: float = 0.02                          # rad s
    rate_hz: float = 1000.0

    def as_dict(self) -> dict[str, object]:
        """The gains as a dict."""
        return asdict(self)


@dataclass(frozen=True)
class Noise:
    """Sensor noise standard deviations (white, Gaussian, per controller tick).

    q: 2.2e-4 rad, the spread of the 13-bit (2 pi / 8192) quantisation of the real recordings;
    dq: 5e-3 rad/s, about two steps of their velocity resolution (3 pi / 4000 rad/s);
    motor velocity: 2e-3 rad/s (motor-side encoder, finer before the gearbox).
    """

    q_std: float = 2.2e-4
    dq_std: float = 5e-3
    motor_dq_std: float = 2e-3

    def as_dict(self) -> dict[str, object]:
        """The noise settings as a dict."""
        return asdict(self)


@dataclass
class LaneResult:
    """Records of all lanes at the record rate, arrays (N, B, n): logged q (rad), dq (rad/s) and tau (N m)
    (the controller's measurement and command, or the :class:`LogChain`'s), true link q (rad), and the
    number of clipped controller ticks per row."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    q_true: np.ndarray
    saturated: np.ndarray


@dataclass(frozen=True)
class LaneItem:
    """One trajectory, or one piece of it, in a lane.

    Attributes:
        path: the trajectory's joint path.
        records: rows to keep, rows ``row0 .. row0 + records - 1`` of the trajectory (record rate).
        rng: the noise generator of this item.
        row0: first kept row; a piece with row0 > 0 starts ``warmup`` rows earlier, from the state
            that tracks the desired motion there, and its warm-up rows are simulated, then dropped.
        warmup: rows simulated before row0 (0 for a trajectory's first piece).
        jitter: tick offsets of the logged rows (rows,), see ``sensing.jitter_ticks``; None: none.
        session_s: session time at the item's first simulated tick, s (the warm-up clock of friction).
    """

    path: JointPath
    records: int
    rng: np.random.Generator
    row0: int = 0
    warmup: int = 0
    jitter: np.ndarray | None = None
    session_s: float = 0.0

    @property
    def rows(self) -> int:
        """Rows simulated: warm-up and recorded."""
        return self.warmup + self.records


@dataclass
class Feedforward:
    """Model-based feedforward from the NOMINAL arm and actuator (flexible-joint inverse dynamics).

    tau_l   = RNEA_nominal(q_d, dq_d, ddq_d) - tau_s1_nominal(q_d_s1)        link torque the springs must carry
    theta_d = q_d + tau_l / K  (so dtheta_d = dq_d + dtau_l / K, ddtheta_d = ddq_d + ddtau_l / K)
    u_ff    = tau_l + B ddtheta_d + D dtau_l / K + tau_fric_nominal(dtheta_d)

    with K, B, D and friction at their nominal (catalogue) values (``actuator``, no as-built spread).
    """

    nominal: Arm
    spring: S1Spring
    actuator: SEAPlant

    def link_torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """tau_l of (T, n) desired states, N m: the nominal prior torque."""
        tau = self.nominal.rnea(q, dq, ddq)
        tau[:, 1] -= self.spring.torque(q[:, 1])
        return tau

    def __call__(self, Q: np.ndarray, V: np.ndarray, A: np.ndarray, same: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        """u_ff and dtheta_d for desired states (T + 2, B, n) with one margin tick each side.

        ``same`` (T, B) marks ticks whose neighbours belong to the same trajectory (elsewhere the
        time derivatives of tau_l are taken as 0: trajectories start and end at rest).
        """
        n = Q.shape[-1]
        tl = self.link_torque(Q.reshape(-1, n), V.reshape(-1, n), A.reshape(-1, n)).reshape(Q.shape)
        m = same[..., None]
        d1 = np.where(m, (tl[2:] - tl[:-2]) / (2 * dt), 0.0)
        d2 = np.where(m, (tl[2:] - 2 * tl[1:-1] + tl[:-2]) / dt**2, 0.0)
        act = self.actuator
        w_d = V[1:-1] + d1 / act.K
        u = tl[1:-1] + act.Bm * (A[1:-1] + d2 / act.K) + act.D * d1 / act.K + act.friction(w_d)
        return u, w_d


def simulate_lanes(plant: LanePlant, ff: LaneFeedforward, lanes: list[list[LaneItem]], gains: Gains,
                   noise: Noise, record_hz: float = 500.0, chunk_s: float = 0.5,
                   progress: Callable[[float], None] | None = None, log: LogChain | None = None) -> LaneResult:
    """Run the closed loop on all lanes at once; each lane plays its trajectories in turn.

    An item of ``rows`` rows lasts rows / record_hz s of simulated time; at its first tick the lane
    is reset: at a trajectory's start to the static state holding the start pose, with the
    integrator holding what the feedforward misses there (as after holding the pose for a while:
    no start-up transient); for a later piece to the state tracking the desired motion at its
    warm-up start, with the integrator cleared (it settles within the warm-up).
    Desired states, feedforward and sensor noise are prepared per chunk of ``chunk_s`` s; the
    plant steps ``plant.params.rate_hz / gains.rate_hz`` times per controller tick. Lanes shorter
    than the longest hold their last desired point at the end. ``progress`` gets simulated seconds.
    ``log`` makes the logged rows (:mod:`ifl_hybrid.sim.sensing`; None: the controller's measured q, dq
    and its command, every ``gains.rate_hz / record_hz`` ticks).
    """
    B, n = len(lanes), ff.nominal.n
    per_rec = round(gains.rate_hz / record_hz)
    sub = round(plant.params.rate_hz / gains.rate_hz)
    n_rec = max(sum(it.rows for it in lane) for lane in lanes)
    n_tick = n_rec * per_rec
    chunk = max(per_rec, round(chunk_s * gains.rate_hz) // per_rec * per_rec)
    kp, ki, kd, dm = (np.asarray(g, float) for g in (gains.kp, gains.ki, gains.kd, gains.dm))
    tmax, dt_c, lim = ff.nominal.effort_max, 1.0 / gains.rate_hz, gains.integral_limit
    std = np.array([noise.q_std, noise.dq_std, noise.motor_dq_std])[:, None]
    starts = [np.cumsum([0] + [it.rows * per_rec for it in lane])[:-1] for lane in lanes]
    offset = [np.array([(it.row0 - it.warmup) / record_hz for it in lane]) for lane in lanes]
    resets: dict[int, list[int]] = {}
    for b, st in enumerate(starts):
        for t0 in st:
            resets.setdefault(int(t0), []).append(b)
    shape = (n_rec, B, n)
    out = LaneResult(np.zeros(shape), np.zeros(shape), np.zeros(shape), np.zeros(shape), np.zeros(shape, np.uint8))
    S = np.zeros((4, B, n))
    q = S[0]
    z = np.zeros((B, n))
    chain = log or LogChain()
    est = VelocityEstimator.start(chain, dt_c, S[0], S[1]) if chain.estimates else None
    sea_effort, e_step = chain.effort == "sea", chain.effort_step
    plant.reset_lanes(list(range(B)), B)
    # jitter: row k of lane b is logged at tick k per_rec + J[k, b]
    J = None
    if any(it.jitter is not None for lane in lanes for it in lane):
        J = np.zeros((n_rec, B), dtype=np.int64)
        for b, lane in enumerate(lanes):
            r0 = 0
            for it in lane:
                if it.jitter is not None:
                    J[r0:r0 + it.rows, b] = it.jitter
                r0 += it.rows
    # session time of lane b at tick t: clock[b][item] + t dt_c; the warm-up factor is updated at every
    # record tick (items start on record ticks, so no packing changes what a trajectory sees)
    clock = [np.array([it.session_s for it in lane]) - st * dt_c for lane, st in zip(lanes, starts, strict=True)]
    lane_clock = np.array([c[0] for c in clock])
    drifting = plant.drifting
    plant.set_session_time(lane_clock)

    # the log chain runs per chunk: the tick loop keeps the state (and the command) of the ticks that log
    # a row; row k of lane b is logged at tick row_tick[k, b] (k per_rec, plus its jitter)
    row_tick = np.arange(n_rec)[:, None] * per_rec + (np.zeros((1, B), np.int64) if J is None else J)
    every_tick = J is not None or est is not None       # (the estimator filters every tick)
    Sb = np.empty((chunk, 4, B, n))
    Tb = None if sea_effort else np.empty((chunk, B, n))

    def log_chunk(c0: int, c1: int, N: np.ndarray, chunk_resets: dict[int, list[int]]) -> None:
        T = c1 - c0
        if est is not None:
            qq, v = est.run(Sb[:T, 0], Sb[:T, 1], chunk_resets)
        w0 = max(0, c0 // per_rec - 1)
        w = row_tick[w0:min(n_rec, -(-c1 // per_rec) + 1)]
        kr, b = np.nonzero((w >= c0) & (w < c1))
        kr += w0
        li = row_tick[kr, b] - c0                       # the rows' ticks in this chunk
        G = Sb[li, :, b]                                # their states (M, 4, n)
        if est is None:
            out.q[kr, b], out.dq[kr, b] = G[:, 0] + N[0, li, b], G[:, 1] + N[1, li, b]
        else:
            out.q[kr, b], out.dq[kr, b] = qq[li, b], quantise(v[li, b], chain.velocity_step)
        eff = plant.sensed_torque(G.transpose(1, 0, 2)) if Tb is None else Tb[li, b]
        out.tau[kr, b], out.q_true[kr, b] = quantise(eff, e_step), G[:, 0]

    # the control law's arrays at the lanes' shape (numpy's broadcasting costs more than the arithmetic)
    full = (B, n)
    kif = np.ascontiguousarray(np.broadcast_to(ki, full))
    gain4 = np.ascontiguousarray(np.broadcast_to(np.stack([kp, kd, np.zeros(n), dm])[:, None], (4, *full)))
    dtf = np.full(full, dt_c)
    prod, err, mag = np.empty((4, *full)), np.empty(full), np.empty(full)
    sat, tau = np.empty(full, dtype=bool), np.empty(full)

    for c0 in range(0, n_tick, chunk):
        c1 = min(n_tick, c0 + chunk)
        ticks = np.arange(c0 - 1, c1 + 1)
        Qd, Vd, Ad = (np.empty((len(ticks), B, n)) for _ in range(3))
        same = np.empty((len(ticks) - 2, B), dtype=bool)
        N = np.empty((3, c1 - c0, B, n))
        for b, lane in enumerate(lanes):
            seg = np.minimum(np.maximum(np.searchsorted(starts[b], ticks, side="right") - 1, 0), len(lane) - 1)
            inside = np.empty(len(ticks), dtype=bool)
            for s in np.unique(seg):
                m = seg == s
                t_local = (ticks[m] - starts[b][s]) * dt_c + offset[b][s]
                Qd[m, b], Vd[m, b], Ad[m, b] = lane[s].path.sample(t_local)
                inside[m] = (t_local >= 0) & (t_local <= lane[s].path.duration)
                k = int(m[1:-1].sum())
                if k:
                    # time-major draws: the same noise whatever the chunking (lane packing)
                    N[:, m[1:-1], b] = lane[s].rng.standard_normal((k, 3, n)).transpose(1, 0, 2) * std[:, :, None]
            same[:, b] = (seg[2:] == seg[:-2]) & inside[2:] & inside[:-2]
        FF, Wd = ff(Qd, Vd, Ad, same, dt_c)
        # everything of the control law that does not depend on the state, for the whole chunk:
        # tau = FF + kp (q_d - q - n_q) + kd (dq_d - dq - n_v) - dm (dtheta + n_w - dtheta_d) + ki z
        E0 = Qd[1:-1] - N[0]
        C = FF + kp * E0 + kd * (Vd[1:-1] - N[1]) + dm * (Wd - N[2])
        Qd = Qd[1:-1]
        chunk_resets: dict[int, list[int]] = {}
        for i, tick in enumerate(range(c0, c1)):
            for b in resets.get(tick, ()):  # a new item starts in lane b: reset its state
                if offset[b][np.searchsorted(starts[b], tick)] > 0:
                    S[:, b] = plant.tracking_state(Qd[i, b][None], Vd[1 + i, b][None], Ad[1 + i, b][None])[:, 0]
                    z[b] = 0.0
                else:  # at rest: the arm has been holding this pose, its integrator holds the rest
                    S[:, b] = plant.static_state(Qd[i, b][None])[:, 0]
                    z[b] = np.clip((plant.holding_torque(S[:, b]) - FF[i, b]) / ki, -lim, lim)
                plant.reset_lanes([b], B)
                lane_clock[b] = clock[b][np.searchsorted(starts[b], tick)]
                chunk_resets.setdefault(i, []).append(b)
            if drifting and tick % per_rec == 0:
                plant.set_session_time(lane_clock + tick * dt_c)
            # z += (e0 - q) dt_c, clipped; tau = C + ki z - kp q - kd dq - dm dtheta
            np.subtract(E0[i], q, out=err)
            np.multiply(err, dtf, out=err)
            np.add(z, err, out=z)
            np.maximum(z, -lim, out=z)
            np.minimum(z, lim, out=z)
            np.multiply(kif, z, out=tau)
            np.add(C[i], tau, out=tau)
            np.multiply(gain4, S, out=prod)
            np.subtract(tau, prod[0], out=tau)
            np.subtract(tau, prod[1], out=tau)
            np.subtract(tau, prod[3], out=tau)
            np.abs(tau, out=mag)
            np.greater(mag, tmax, out=sat)
            if sat.any():
                out.saturated[tick // per_rec] += sat
                np.clip(tau, -tmax, tmax, out=tau)
            if every_tick or tick % per_rec == 0:
                Sb[i] = S
                if Tb is not None:
                    Tb[i] = tau
            for _ in range(sub):
                plant.step(S, tau)
        log_chunk(c0, c1, N, chunk_resets)
        if progress is not None:
            progress((c1 - c0) * dt_c)
    return out
