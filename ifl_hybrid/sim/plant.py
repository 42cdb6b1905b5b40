"""The as-built Baxter arm: rigid links on series-elastic joints, batched over B lanes.

State: one array S of shape (4, B, 7) (lanes B, joint order s0 s1 e0 e1 w0 w1 w2)
holding link angle q (rad), link velocity dq (rad/s), motor angle theta (rad,
reflected through the gearbox to the joint side) and motor velocity dtheta (rad/s).

    link:   M(q) ddq + h(q, dq) = tau_sea + tau_s1(q_s1) - b_l dq + tau_cab(q) - c(t) tau_lf(dq, z, tau_sea)
    motor:  B ddtheta + tau_sea + c(t) tau_fric(dtheta) = tau_motor
    spring: tau_sea = K dz(theta - q) + D (dtheta - dq) [outside the dead zone]
    friction (motor side, smooth Coulomb + Stribeck + viscous):
            tau_fric(w) = (F_c + (F_s - F_c) exp(-(w / v_s)^2)) tanh(w / v_eps) + F_v w

The unmodelled effects (``PlantParams.effects``, :mod:`ifl_hybrid.sim.effects`; all off by
default, today's plant): the dead zone dz of backlash, the cable torque tau_cab, the link-side
friction tau_lf (LuGre presliding friction with bristle state z, plus load-dependent Coulomb
mu |tau_sea| tanh(dq / v_eps)) and the warm-up factor c(t) of every friction force. The bristle
force w = sigma0 z (B, n) and c(t) (B, 1) are kept by the plant: ``reset_lanes`` relaxes z of restarted
lanes, ``set_session_time`` sets c(t).

M, h come from the as-built URDF (Pinocchio's ABA, ``abaInParallel`` over the
lanes, one thread: on two cores the threaded call costs more than it saves),
tau_s1 from the as-built s1 gravity spring. Integration is semi-implicit Euler
(velocities first, positions from the new velocities) at ``PlantParams``'
``rate_hz``; every force is evaluated from the state at the start of the step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import pinocchio as pin

from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm
from ifl_hybrid.sim.effects import Effects, dead_zone

try:  # np.interp less its Python checks (complex values, period): ~2 us a call, one call per plant step
    from numpy._core.multiarray import interp as _interp
except ImportError:  # pragma: no cover - numpy < 2
    _interp = np.core.multiarray.interp  # type: ignore[attr-defined]


def _per_joint(big: float, wrist: float) -> tuple[float, ...]:
    return (big,) * 4 + (wrist,) * 3


@dataclass(frozen=True)
class PlantParams:
    """Series-elastic actuator and friction parameters (per joint, order s0..w2).

    Defaults: K from published Baxter models (843 N m/rad on s0..e1, 250 on the wrist);
    B, D and friction are plausible orders of magnitude for Baxter's actuators, see
    docs/simulator.md. ``friction_scale`` multiplies F_c, F_s, F_v per joint (as-built spread).
    """

    stiffness: tuple[float, ...] = _per_joint(843.0, 250.0)        # K, N m/rad
    spring_damping: tuple[float, ...] = _per_joint(1.5, 0.15)      # D, N m s/rad
    motor_inertia: tuple[float, ...] = _per_joint(0.20, 0.015)     # B, kg m^2 (reflected)
    coulomb: tuple[float, ...] = _per_joint(0.9, 0.12)             # F_c, N m
    stiction: tuple[float, ...] = _per_joint(1.2, 0.16)            # F_s, N m (Stribeck peak)
    viscous: tuple[float, ...] = _per_joint(0.6, 0.06)             # F_v, N m s/rad
    stribeck_velocity: float = 0.08                                # v_s, rad/s
    smoothing_velocity: float = 0.02                               # v_eps, rad/s (tanh)
    link_damping: tuple[float, ...] = _per_joint(0.05, 0.005)      # b_l, N m s/rad (bearings)
    friction_scale: tuple[float, ...] = (1.0,) * 7
    s1_spring_k: float = 9.6 * 1.06                                # N/mm: the as-built spring is 6 % stiffer
    s1_spring_offset: float = 0.03                                 # rad: and acts 0.03 rad (1.7 deg) off
    rate_hz: float = 2000.0
    effects: Effects = field(default_factory=Effects)             # unmodelled effects (all off: today's plant)

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-joint parameters as float arrays, by field name."""
        return {k: np.asarray(v, dtype=float) for k, v in asdict(self).items() if isinstance(v, tuple)}

    def spring(self) -> S1Spring:
        """The s1 spring of these parameters."""
        return S1Spring(k=self.s1_spring_k, offset=self.s1_spring_offset)

    def as_dict(self) -> dict[str, object]:
        """The parameters as a dict."""
        return asdict(self)


def asbuilt_params(side: str, rate_hz: float = 2000.0, effects: Effects | None = None) -> PlantParams:
    """The plant parameters of one arm: friction spread +-25 % per joint, fixed seed per side;
    ``effects`` the unmodelled effects (None: none, today's plant)."""
    rng = np.random.default_rng({"left": 7101, "right": 7102}.get(side, 7100))
    scale = tuple(float(s) for s in 1 + rng.uniform(-0.25, 0.25, size=7))
    return PlantParams(friction_scale=scale, rate_hz=rate_hz, effects=effects or Effects())


@dataclass
class SEAPlant:
    """B lanes of the as-built arm, stepped together. ``arm`` is the as-built ``Arm``."""

    arm: Arm
    params: PlantParams = field(default_factory=PlantParams)

    def __post_init__(self) -> None:
        p = self.params.arrays()
        self.K, self.D, self.Bm = p["stiffness"], p["spring_damping"], p["motor_inertia"]
        fs = p["friction_scale"]
        self.Fc, self.Fs, self.Fv = p["coulomb"] * fs, p["stiction"] * fs, p["viscous"] * fs
        self.bl = p["link_damping"]
        self.dt = 1.0 / self.params.rate_hz
        self.spring = self.params.spring()
        self.s1 = 1
        self._pool = pin.ModelPool(self.arm.model, 1)
        self._dFs = self.Fs - self.Fc
        self._s1_grid = np.linspace(self.arm.q_lower[self.s1] - 0.5, self.arm.q_upper[self.s1] + 0.5, 8192)
        self._s1_table = self.spring.torque(self._s1_grid)
        self._inv_B = 1.0 / self.Bm
        e = self.params.effects
        self.backlash = np.asarray(e.backlash.half_width, float)
        self._has_backlash = bool(self.backlash.any())
        self._neg_backlash, self._no_gap = -self.backlash, self.backlash == 0
        pre = e.presliding
        self._lugre = pre.active
        self._pre_c, self._pre_s = np.asarray(pre.coulomb, float), np.asarray(pre.stiction, float)
        self._sigma0, self._sigma1 = np.asarray(pre.stiffness, float), np.asarray(pre.damping, float)
        self._pre_ds, self._neg_inv_vs2 = self._pre_s - self._pre_c, -1.0 / pre.stribeck_velocity**2
        self._may_vanish = bool((self._pre_c <= 0).any())
        self._stribeck, self._damped = bool(self._pre_ds.any()), bool(self._sigma1.any())
        self._neg_s0dt = -self._sigma0 * self.dt
        self._mu = np.asarray(e.load_friction.coefficient, float)
        self._has_load = bool(self._mu.any())
        self._cab_a = np.asarray(e.cables.amplitude, float)
        self._cab_k = np.asarray(e.cables.harmonics, float)[:, None]
        self._cab_phi = e.cables.phases()
        self._has_cables = bool(self._cab_a.any())
        self.w: np.ndarray | None = None         # LuGre bristle forces sigma0 z (B, n), N m
        self.drift: np.ndarray | float = 1.0     # warm-up factor c(t) per lane (B, 1)
        self._drifting = bool(e.drift.gain)
        # the fused step (``step``): the link (LuGre) and motor Stribeck exponentials in one exp call,
        # their levels in one multiply-add, on buffers kept per lane count
        self._vel_div = np.array([1.0, self.params.stribeck_velocity])[:, None, None]   # v / 1, w / v_s
        self._exp_gain = np.array([self._neg_inv_vs2, -1.0])[:, None, None]            # ... squared, x this
        self._buf_shape: tuple[int, ...] | None = None
        self._scale_levels()

    def reset_lanes(self, lanes: np.ndarray | list[int], n_lanes: int) -> None:
        """Relax the bristles of ``lanes`` (restarted) among ``n_lanes`` lanes."""
        if self.w is None or self.w.shape[0] != n_lanes:
            self.w = np.zeros((n_lanes, len(self.K)))
        self.w[lanes] = 0.0

    def set_session_time(self, t: np.ndarray) -> None:
        """Session time per lane (B,), s: sets the warm-up factor c(t) of every friction force."""
        drift = self.params.effects.drift
        self.drift = drift.factor(t)[:, None] if drift.gain else 1.0
        self._scale_levels()

    def _scale_levels(self) -> None:
        # the LuGre level's coefficients with the warm-up factor folded in (one multiply less per step)
        self._lv_c, self._lv_ds, self._lv_mu = (self.drift * x for x in (self._pre_c, self._pre_ds, self._mu))
        self._levels_due = True                                 # the step's copies, refilled at its next call

    def _fill_levels(self) -> None:
        # the fused level coefficients: row 0 the LuGre level's (g = c F_c + c (F_s - F_c) e_l), row 1 the
        # motor friction's (F_c + (F_s - F_c) e_m); no Stribeck part: a zero gain (exact: F_c + 0 e = F_c)
        self._lev0[0] = self._lv_c
        self._lev1[0] = self._lv_ds if self._stribeck else 0.0
        self._fdrift[...] = self.drift                          # c(t) per lane, at (B, n)
        self._levels_due = False

    def _buffers(self, shape: tuple[int, ...]) -> None:
        # work arrays of one step at (B, n) lanes and joints, allocated once per lane count, and every
        # coefficient broadcast to them (numpy's broadcasting costs more than the arithmetic at this size)
        two = (2, *shape)
        self._defl, self._e, self._acc = np.empty(two), np.empty(two), np.empty(two)
        self._sea, self._tl, self._t1, self._t2, self._fric = (np.empty(shape) for _ in range(5))
        self._mask = np.empty(shape, dtype=bool)
        self._cab = np.empty((len(self._cab_k), *shape))

        def full(x: np.ndarray | float, to: tuple[int, ...] = shape) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(x, to))

        self._fK, self._fD, self._fbl, self._fFv, self._finv_B = (full(x) for x in (self.K, self.D, self.bl, self.Fv,
                                                                                     self._inv_B))
        self._fb, self._fnb, self._fgap = full(self.backlash), full(self._neg_backlash), full(~self._no_gap)
        self._fcab_a, self._fsigma1, self._fneg_s0dt = full(self._cab_a), full(self._sigma1), full(self._neg_s0dt)
        hs = (len(self._cab_k), *shape)
        self._fcab_k, self._fcab_phi = full(self._cab_k[:, None], hs), full(self._cab_phi[:, None], hs)
        self._fvel_div, self._fexp_gain = full(self._vel_div, two), full(self._exp_gain, two)
        self._fve, self._fdt = full(self.params.smoothing_velocity), full(self.dt, two)
        self._lev0, self._lev1, self._fdrift = np.empty(two), np.empty(two), np.empty(shape)
        self._lev0[1], self._lev1[1] = self.Fc, self._dFs
        self._buf_shape = shape
        self._fill_levels()

    def transmission(self, defl: np.ndarray, ddefl: np.ndarray | float) -> np.ndarray:
        """Spring torque tau_sea (B, n), N m, at deflection theta - q (rad) and its rate (rad/s): no
        torque (neither spring nor damper) inside a backlash dead zone."""
        if not self._has_backlash:
            return self.K * defl + self.D * ddefl
        dz = defl - np.minimum(np.maximum(defl, self._neg_backlash), self.backlash)
        return self.K * dz + self.D * ddefl * ((dz != 0) | self._no_gap)

    def sensed_torque(self, S: np.ndarray) -> np.ndarray:
        """What the SEA's deflection sensor reads, K dz(theta - q) (B, n), N m (the spring part of tau_sea)."""
        defl = S[2] - S[0]
        return self.K * (dead_zone(defl, self.backlash) if self._has_backlash else defl)

    def deflection(self, tau: np.ndarray) -> np.ndarray:
        """The deflection theta - q (rad) at which the spring carries tau (N m) at rest."""
        return tau / self.K + np.sign(tau) * self.backlash

    def cable_torque(self, q: np.ndarray) -> np.ndarray:
        """Cable and hose torque (B, n), N m, at link angles q (B, n): sum_k a sin(k q + phi_k)."""
        if not self._has_cables:
            return np.zeros_like(q)
        arg = self._cab_k[:, None] * q
        arg += self._cab_phi[:, None]
        return self._cab_a * np.add.reduce(np.sin(arg, out=arg), axis=0)

    def link_friction(self, v: np.ndarray, sea: np.ndarray, advance: bool = False) -> np.ndarray:
        """Link-side friction (B, n), N m, at link velocities v (rad/s) and spring torques sea (N m), warm-up
        factor included. With presliding: LuGre on the bristle states, its level c(t) (g(v) + mu |sea|), so
        the load-dependent Coulomb slides with the bristles; without: c(t) mu |sea| tanh(v / v_eps).
        ``advance``: step the bristle states by one plant step at v."""
        if not self._lugre:
            eps = self.params.effects.load_friction.smoothing_velocity
            return self.drift * self._mu * np.abs(sea) * np.tanh(v / eps)
        if self.w is None or self.w.shape != v.shape:
            self.w = np.zeros_like(v)
        g = self._lv_c + self._lv_ds * np.exp((v * v) * self._neg_inv_vs2) if self._stribeck else self._lv_c
        if self._has_load:
            g = g + self._lv_mu * np.abs(sea)
        if self._may_vanish:
            g = np.maximum(g, 1e-9)
        w = self.w                                              # bristle force sigma0 z, N m
        out = w + self._sigma1 * (v - np.abs(v) * w / g) if self._damped else w
        if advance:
            w_ss = np.copysign(g, v)
            self.w = w_ss + (w - w_ss) * np.exp(self._neg_s0dt * np.abs(v) / g)
        return out

    def friction(self, w: np.ndarray) -> np.ndarray:
        """Motor-side friction torque (B, n), N m, at motor velocities w (B, n), rad/s."""
        vs, ve = self.params.stribeck_velocity, self.params.smoothing_velocity
        level = self.Fc + self._dFs * np.exp(-((w / vs) ** 2))
        return level * np.tanh(w / ve) + self.Fv * w

    def s1_torque(self, q_s1: np.ndarray) -> np.ndarray:
        """As-built s1 spring torque, N m, at q_s1 (rad), from a fine table (exact to ~1e-5 N m)."""
        return np.interp(q_s1, self._s1_grid, self._s1_table)

    def static_state(self, q: np.ndarray, dq: np.ndarray | None = None) -> np.ndarray:
        """A state (4, B, n) = (q, dq, theta, dtheta) at link pose q (B, n) whose springs hold the arm
        against gravity: theta = q + (g(q) - tau_s1) / K, dtheta = dq."""
        q = np.array(q, dtype=float, ndmin=2)
        dq = np.zeros_like(q) if dq is None else np.array(dq, dtype=float, ndmin=2)
        tau = self.arm.gravity(q) - self.cable_torque(q)
        tau[:, self.s1] -= self.spring.torque(q[:, self.s1])
        return np.stack([q, dq, q + self.deflection(tau), dq])

    @property
    def drifting(self) -> bool:
        """Whether the friction drifts with session time (the warm-up effect is on)."""
        return bool(self.params.effects.drift.gain)

    def holding_torque(self, S: np.ndarray) -> np.ndarray:
        """Motor torque (..., n), N m, that holds the state S (4, ..., n) at rest: the springs' tau_sea at
        the state's deflection (none inside a backlash dead zone), no deflection rate."""
        return self.transmission(S[2] - S[0], 0.0)

    def tracking_state(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """A state (4, B, n) moving along a motion (q, dq, ddq of shape (B, n)): the springs carry the
        as-built inverse-dynamics torque, theta = q + (RNEA(q, dq, ddq) - tau_s1) / K, dtheta = dq."""
        q, dq, ddq = (np.array(a, dtype=float, ndmin=2) for a in (q, dq, ddq))
        tau = self.arm.rnea(q, dq, ddq) + self.bl * dq - self.cable_torque(q)
        tau[:, self.s1] -= self.spring.torque(q[:, self.s1])
        return np.stack([q, dq, q + self.deflection(tau), dq])

    def step(self, S: np.ndarray, tau_motor: np.ndarray) -> None:
        """Advance the state S (4, B, n), in place, by one step under motor torques tau_motor (B, n), N m.

        The forces of ``transmission``, ``s1_torque``, ``cable_torque``, ``link_friction`` (advancing the
        bristles) and ``friction``, fused: the same operations in the same order (the same numbers to
        the last bit), on preallocated buffers, the two Stribeck exponentials in one call."""
        shape = S.shape[1:]
        if self._buf_shape != shape:
            self._buffers(shape)
        elif self._levels_due:
            self._fill_levels()
        defl, sea, tl, t1, t2 = self._defl, self._sea, self._tl, self._t1, self._t2
        np.subtract(S[2:], S[:2], out=defl)                     # theta - q, dtheta - dq
        if self._has_backlash:                                  # K dz + D ddefl ((dz != 0) | no gap)
            np.maximum(defl[0], self._fnb, out=t1)
            np.minimum(t1, self._fb, out=t1)
            np.subtract(defl[0], t1, out=t1)
            np.multiply(self._fK, t1, out=sea)
            np.equal(t1, 0.0, out=self._mask)                   # in the gap: no damper either
            np.logical_and(self._mask, self._fgap, out=self._mask)
            np.multiply(self._fD, defl[1], out=t2)
            np.putmask(t2, self._mask, 0.0)                     # (K 0 = +0, so +0 here gives the same sum)
        else:                                                   # K defl + D ddefl
            np.multiply(self._fK, defl[0], out=sea)
            np.multiply(self._fD, defl[1], out=t2)
        np.add(sea, t2, out=sea)
        np.multiply(self._fbl, S[1], out=tl)                      # tau_link = sea - b_l dq + tau_s1 (+ cables)
        np.subtract(sea, tl, out=tl)
        tl[:, self.s1] += _interp(S[0, :, self.s1], self._s1_grid, self._s1_table, None, None)
        if self._has_cables:                                    # a sum_k sin(k q + phi_k)
            arg = self._cab
            np.multiply(self._fcab_k, S[0], out=arg)
            np.add(arg, self._fcab_phi, out=arg)
            np.sin(arg, out=arg)
            np.add.reduce(arg, axis=0, out=t1)
            np.multiply(self._fcab_a, t1, out=t1)
            np.add(tl, t1, out=tl)
        e = self._e                                             # e = exp([(dq dq) / -v_s,l^2, -(dtheta / v_s)^2])
        np.divide(S[1::2], self._fvel_div, out=e)
        np.multiply(e, e, out=e)
        np.multiply(e, self._fexp_gain, out=e)
        np.exp(e, out=e)
        np.multiply(self._lev1, e, out=e)                       # levels: LuGre g (row 0), motor (row 1)
        np.add(self._lev0, e, out=e)
        if self._lugre:
            self._lugre_step(S[1], sea, e[0], tl)
        elif self._has_load:
            tl -= self.link_friction(S[1], sea, advance=True)
        acc, fric = self._acc, self._fric
        pin.abaInParallel(1, self._pool, S[0].T, S[1].T, tl.T, acc[0].T)
        w = S[3]                                                # motor friction: level tanh(w / v_eps) + F_v w
        np.divide(w, self._fve, out=t1)
        np.tanh(t1, out=t1)
        np.multiply(e[1], t1, out=t1)
        np.multiply(self._fFv, w, out=fric)
        np.add(t1, fric, out=fric)
        if self._drifting:
            np.multiply(fric, self._fdrift, out=fric)
        np.subtract(tau_motor, sea, out=t1)                     # (tau_motor - sea - friction) / B
        np.subtract(t1, fric, out=t1)
        np.multiply(t1, self._finv_B, out=acc[1])
        np.multiply(self._fdt, acc, out=acc)                      # velocities first (semi-implicit Euler)
        np.add(S[1::2], acc, out=S[1::2])
        np.multiply(self._fdt, S[1::2], out=acc)
        np.add(S[0::2], acc, out=S[0::2])

    def _lugre_step(self, v: np.ndarray, sea: np.ndarray, g: np.ndarray, tl: np.ndarray) -> None:
        # link_friction(v, sea, advance=True) subtracted from tl, with g the level's Stribeck part already
        # in (``step``), the bristles advanced in place
        if self.w is None or self.w.shape != v.shape:
            self.w = np.zeros_like(v)
        t1, t2 = self._t1, self._t2
        if self._has_load:                                      # g + c mu |sea|
            np.abs(sea, out=t1)
            np.multiply(self._lv_mu, t1, out=t1)
            np.add(g, t1, out=g)
        if self._may_vanish:
            np.maximum(g, 1e-9, out=g)
        w = self.w                                              # bristle force sigma0 z, N m
        np.abs(v, out=t2)
        if self._damped:                                        # w + sigma1 (v - |v| w / g)
            np.multiply(t2, w, out=t1)
            np.divide(t1, g, out=t1)
            np.subtract(v, t1, out=t1)
            np.multiply(self._fsigma1, t1, out=t1)
            np.add(w, t1, out=t1)
            np.subtract(tl, t1, out=tl)
        else:
            np.subtract(tl, w, out=tl)
        np.multiply(self._fneg_s0dt, t2, out=t2)                 # w_ss + (w - w_ss) exp(-sigma0 dt |v| / g)
        np.divide(t2, g, out=t2)
        np.exp(t2, out=t2)
        np.copysign(g, v, out=t1)
        np.subtract(w, t1, out=w)
        np.multiply(w, t2, out=w)
        np.add(t1, w, out=w)

    def energy(self, S: np.ndarray) -> np.ndarray:
        """Kinetic + gravity + SEA-spring + motor kinetic energy per lane (B,), J (s1 spring left out)."""
        model, data = self.arm.model, self.arm.model.createData()
        out = np.empty(S.shape[1])
        for b in range(S.shape[1]):
            q, dq, th, dth = S[:, b]
            kin = pin.computeKineticEnergy(model, data, q, dq)
            pot = pin.computePotentialEnergy(model, data, q)
            out[b] = kin + pot + 0.5 * np.sum(self.K * (th - q) ** 2) + 0.5 * np.sum(self.Bm * dth**2)
        return out
