"""Tracking-loop speed: real-time factor of the CasADi rollout at 1 kHz, and a plain reference.

Goal: the closed loop (control law + RK4 step of the as-built SEA plant,
four ABA callback calls per tick) runs at >= 5 simulated s per wall s on this machine.

- casadi: ``TrackingLoop.run`` (one tick Function, ``mapaccum`` over 1000-tick chunks) on the
  square at p15_t70 of the left arm, 6 s + 1 s settle, prior feedforward; median of ``--repeats``.
- reference: the same control law and plant equations, tick by tick in numpy with ``pin.aba`` per
  RK4 stage (the plant's own ``friction`` and s1 spring), on the first ``--ref-seconds`` s; the
  states of both are compared (they must agree to rounding).
- parts: ``pin.aba`` alone (4 calls per tick) and the feedforward precomputation of the prior and of
  a 64-unit BRNN (random weights: the cost does not depend on them) over the whole run.
- symbolic vs Callback vs kernel: the feedforward of a 64-unit hybrid (nominal prior +
  spring) with its RNEA symbolic and its GRUs as MX operations (before), through ``RneaCallback``, and with
  the GRUs as the compiled float32 kernel (``load_model``'s default now), median of the repeats, and the
  whole run's real-time factor, simulated s / (feedforward + rollout wall s), of each.

    python benchmarks/bench_tracking.py [--repeats 5] [--ref-seconds 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from ifl_hybrid.control.casadi_model import model_function, prior_function
from ifl_hybrid.control.experiment import plan_motion
from ifl_hybrid.control.gru_kernel import compiled_kernel
from ifl_hybrid.control.pinocchio_callbacks import RneaCallback
from ifl_hybrid.control.plant_casadi import CasadiPlant
from ifl_hybrid.control.tracking import PDGains, TrackingLoop, tick_times, window_feedforward
from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import load_arm
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.plant import SEAPlant, asbuilt_params
from ifl_hybrid.sim.workspaces import Workspace

GOAL = 5.0


def reference(plant: SEAPlant, x0: np.ndarray, qd, dqd, wd, uff, gains: PDGains, tmax: np.ndarray,
              dt: float) -> np.ndarray:
    """The loop tick by tick in numpy: states (N + 1, 28)."""
    model, data, n = plant.arm.model, plant.arm.model.createData(), plant.arm.n
    kp, kd, dm = (np.asarray(g) for g in (gains.kp, gains.kd, gains.dm))
    K, D, bl, Binv, s1 = plant.K, plant.D, plant.bl, 1.0 / plant.Bm, plant.s1

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, dq, th, dth = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        sea = K * (th - q) + D * (dth - dq)
        tl = sea - bl * dq
        tl[s1] += plant.spring.torque(q[s1])
        return np.concatenate([dq, pin.aba(model, data, q, dq, tl), dth,
                               (u - sea - plant.friction(dth[None])[0]) * Binv])

    X = np.empty((len(qd) + 1, 4 * n))
    X[0] = x = x0
    for k in range(len(qd)):
        tau = uff[k] + kp * (qd[k] - x[:n]) + kd * (dqd[k] - x[n:2 * n]) - dm * (x[3 * n:] - wd[k])
        u = np.clip(tau, -tmax, tmax)
        k1 = f(x, u)
        k2 = f(x + dt / 2 * k1, u)
        k3 = f(x + dt / 2 * k2, u)
        k4 = f(x + dt * k3, u)
        X[k + 1] = x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ref-seconds", type=float, default=2.0)
    args = ap.parse_args()
    dt, side = 1e-3, "left"
    arm = load_arm("baxter", side=side)
    motion = plan_motion(arm, Workspace(15, 70, side), "square")
    cplant = CasadiPlant(SEAPlant(arm.with_urdf(asbuilt_urdf_path(side)), asbuilt_params(side)))
    loop = TrackingLoop(cplant, arm.effort_max, dt)
    ticks = tick_times(motion.duration, dt, 1.0)
    gains = PDGains.default()
    prior = prior_function(RigidBodyPrior(arm, S1Spring()))
    ff = window_feedforward(prior, motion, ticks, dt)
    runs = [loop.run(motion, ff, gains, ticks) for _ in range(args.repeats)]
    rtf = [r.rtf for r in runs]
    sim_s = len(ticks) * dt

    k = round(args.ref_seconds / dt)
    qd, dqd, _ = motion.sample(ticks[:k])
    t0 = time.perf_counter()
    X = reference(cplant.plant, runs[0].x[0], qd, dqd, ff.motor_velocity[:k], ff.tau[:k], gains, arm.effort_max, dt)
    ref_rtf = k * dt / (time.perf_counter() - t0)
    diff = float(np.abs(X - runs[0].x[: k + 1]).max())

    data, q = arm.model.createData(), np.zeros(7)
    t0 = time.perf_counter()
    for _ in range(4 * k):
        pin.aba(arm.model, data, q, q, q)
    aba_s = (time.perf_counter() - t0) / (k * dt)
    brnn = model_function(build_model(ModelConfig("brnn"), paper_scaling(arm), seed=0))
    ff_brnn = window_feedforward(brnn, motion, ticks, dt)
    hybrid = build_model(ModelConfig("hybrid"), paper_scaling(arm), seed=0)
    hp = hybrid.make_prior(arm)
    kernel = compiled_kernel(hybrid.net)
    forms = {"symbolic": model_function(hybrid, hp), "callback": model_function(hybrid, hp, rnea=RneaCallback),
             "kernel": model_function(hybrid, hp, network=kernel)}
    ff_s: dict[str, list[float]] = {k: [] for k in forms}
    tau_ff = {}
    for _ in range(args.repeats):
        for name, cm in forms.items():
            ff_k = window_feedforward(cm, motion, ticks, dt)
            ff_s[name].append(ff_k.seconds)
            tau_ff[name] = ff_k.tau
    ff_med = {k: statistics.median(v) for k, v in ff_s.items()}
    roll_s = sim_s / statistics.median(rtf)

    print(f"tracking loop, square p15_t70 left arm, {sim_s:.2f} simulated s at {1 / dt:g} Hz (RK4, 4 ABA calls/tick)")
    print(f"{'measurement':<58} {'value':>12}")
    print(f"{'casadi mapaccum rollout, median RTF (sim s / wall s)':<58} {statistics.median(rtf):>12.1f}")
    print(f"{'  repeats':<58} {' '.join(f'{r:.1f}' for r in rtf):>12}")
    print(f"{'goal':<58} {GOAL:>12.1f}")
    print(f"{f'reference numpy/pinocchio tick loop ({args.ref_seconds:g} s), RTF':<58} {ref_rtf:>12.1f}")
    print(f"{'speed-up of the casadi rollout over the reference':<58} {statistics.median(rtf) / ref_rtf:>12.2f}")
    print(f"{'max |state difference| casadi vs reference':<58} {diff:>12.2e}")
    print(f"{'pin.aba alone, wall s per simulated s (4 calls/tick)':<58} {aba_s:>12.4f}")
    print(f"{'casadi rollout, wall s per simulated s':<58} {1 / statistics.median(rtf):>12.4f}")
    print(f"{'feedforward precompute, prior (s)':<58} {ff.seconds:>12.3f}")
    print(f"{'feedforward precompute, BRNN 64 units (s)':<58} {ff_brnn.seconds:>12.3f}")
    labels = {"symbolic": "symbolic RNEA, MX GRUs", "callback": "RneaCallback, MX GRUs",
              "kernel": "symbolic RNEA, GRU kernel"}
    for name, label in labels.items():
        print(f"{f'feedforward precompute, hybrid 64 units, {label} (s)':<70} {ff_med[name]:>12.3f}")
    for name, label in labels.items():
        print(f"{f'whole run RTF, hybrid ({label}) + rollout':<70} {sim_s / (ff_med[name] + roll_s):>12.1f}")
    du = np.abs(tau_ff["kernel"] - tau_ff["symbolic"]).max()
    print(f"{'max |u_ff kernel - u_ff symbolic| (N m)':<58} {du:>12.1e}")


if __name__ == "__main__":
    main()
