"""The simulator's as-built plant (sim/plant.py) in CasADi, and its own inverse dynamics.

The SAME plant as the dataset generator's :class:`~ifl_hybrid.sim.plant.SEAPlant`
(its parameters are read from a ``SEAPlant`` instance, never copied). State
x = [q; dq; theta; dtheta], shape (4n, 1): link angle (rad), link velocity (rad/s),
motor angle reflected to the joint side (rad), motor velocity (rad/s):

    tau_sea = K (theta - q) + D (dtheta - dq)
    ddq     = ABA_asbuilt(q, dq, tau_sea + tau_s1(q_s1) - b_l dq)          (AbaCallback over Pinocchio)
    ddtheta = (tau_motor - tau_sea - tau_fric(dtheta)) / B
    tau_fric(w) = (F_c + (F_s - F_c) exp(-(w / v_s)^2)) tanh(w / v_eps) + F_v w

``CasadiPlant.ode`` is that right-hand side as a Function ``(x, tau_motor) -> xdot``;
``CasadiPlant.rk4(dt)`` one classical Runge-Kutta step with the motor torque held,
``(x, tau_motor) -> x_next``: four ABA callback calls, no Jacobian needed (the ABA
callback has one, from ``pin.computeABADerivatives``, for implicit schemes or
linearisation). The s1 spring is the analytic S1Spring expression (the simulator
interpolates a fine table of the same function: equal to ~1e-5 N m).

:func:`plant_inverse_dynamics` is the flexible-joint inverse dynamics of this plant:
the motor torque that makes a desired link motion an exact solution (the "oracle"
feedforward of the tracking tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ifl_hybrid.control.casadi_model import s1_spring_expr
from ifl_hybrid.control.pinocchio_callbacks import AbaCallback
from ifl_hybrid.sim.plant import SEAPlant


def _dm(a: np.ndarray) -> ca.DM:
    return ca.DM(np.asarray(a, dtype=float))


@dataclass
class CasadiPlant:
    """CasADi form of one :class:`SEAPlant` (the as-built arm, its actuators and friction)."""

    plant: SEAPlant

    def __post_init__(self) -> None:
        p, n = self.plant, self.plant.arm.n
        self.n = n
        self.aba = AbaCallback(p.arm.model, name="aba_asbuilt")
        x, u = ca.MX.sym("x", 4 * n), ca.MX.sym("tau_motor", n)
        q, dq, th, dth = (x[i * n:(i + 1) * n] for i in range(4))
        sea = _dm(p.K) * (th - q) + _dm(p.D) * (dth - dq)
        e = ca.DM.zeros(n, 1)
        e[p.s1] = 1.0
        tau_link = sea - _dm(p.bl) * dq + e * s1_spring_expr(p.spring, q[p.s1])
        ddq = self.aba(q, dq, tau_link)
        ddth = (u - sea - self.friction_expr(dth)) / _dm(p.Bm)
        self.ode = ca.Function("ode", [x, u], [ca.vertcat(dq, ddq, dth, ddth)], ["x", "tau_motor"], ["xdot"])
        self._rk4: dict[float, ca.Function] = {}

    def friction_expr(self, w: ca.MX) -> ca.MX:
        """Motor-side friction (n, 1), N m, at motor velocities w (n, 1), rad/s (SEAPlant.friction)."""
        p = self.plant
        vs, ve = p.params.stribeck_velocity, p.params.smoothing_velocity
        level = _dm(p.Fc) + _dm(p.Fs - p.Fc) * ca.exp(-((w / vs) ** 2))
        return level * ca.tanh(w / ve) + _dm(p.Fv) * w

    def rk4(self, dt: float) -> ca.Function:
        """One RK4 step of ``dt`` s under a held motor torque: Function ``(x, tau_motor) -> x_next``."""
        if dt not in self._rk4:
            x, u = ca.MX.sym("x", 4 * self.n), ca.MX.sym("tau_motor", self.n)
            k1 = self.ode(x, u)
            k2 = self.ode(x + dt / 2 * k1, u)
            k3 = self.ode(x + dt / 2 * k2, u)
            k4 = self.ode(x + dt * k3, u)
            self._rk4[dt] = ca.Function("rk4", [x, u], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                                        ["x", "tau_motor"], ["x_next"])
        return self._rk4[dt]

    def state(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """The state (4n,) that moves along (q, dq, ddq) (each (n,)) with the springs carrying the
        as-built inverse-dynamics torque (``SEAPlant.tracking_state``; at rest the static state)."""
        return self.plant.tracking_state(q[None], dq[None], ddq[None])[:, 0].reshape(-1)


def _derivative(y: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(y, dt, axis=0, edge_order=2)


def plant_inverse_dynamics(plant: SEAPlant, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                           dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Motor torque u (T, n), N m, and motor velocity w (T, n), rad/s, for a desired motion sampled
    every ``dt`` s (q, dq, ddq each (T, n)), from the plant's own (as-built) equations.

    The equations:

        tau_l = RNEA_asbuilt(q, dq, ddq) + b_l dq - tau_s1_asbuilt(q_s1)     (the springs must carry it)
        x     = tau_l / K - D tau_l' / K^2        (deflection: K x + D x' = tau_l - (D/K)^2 tau_l'')
        u     = K x + D x' + B (ddq + x'') + tau_fric(dq + x'),   w = dq + x'

    tau_l's time derivatives by finite differences on the grid (the motion must start and end at
    rest or be sampled beyond its ends); the residual (D/K)^2 tau_l'' is ~1e-3 N m.
    """
    tau_l = plant.arm.rnea(q, dq, ddq) + plant.bl * dq
    tau_l[:, plant.s1] -= plant.spring.torque(q[:, plant.s1])
    d1 = _derivative(tau_l, dt)
    d2 = _derivative(d1, dt)
    d3 = _derivative(d2, dt)
    K, D = plant.K, plant.D
    x, x1, x2 = (a / K - D * b / K**2 for a, b in ((tau_l, d1), (d1, d2), (d2, d3)))
    w = dq + x1
    return K * x + D * x1 + plant.Bm * (ddq + x2) + plant.friction(w), w


__all__ = ["CasadiPlant", "plant_inverse_dynamics"]
