"""Simulator speed: simulated seconds per wall second on the paper profile, and a plain reference.

Goal: the generator's simulation core runs the paper profile at
>= 60 simulated s per wall s (one arm's ~3,600 s paper dataset in about a minute).

- batched: ``ifl_hybrid.sim.generator.simulate`` (all trajectories of the profile in one batch:
  long ones cut into pieces with a warm-up, packed into lanes, one ``abaInParallel`` per
  integration step) on the whole paper profile (about 3,600 simulated s), or on the paper profile
  with every duration scaled by ``--fraction`` (a quicker look; short trajectories are not cut, so
  the lane structure differs). Median of ``--repeats`` runs, wall time and process CPU time (the
  machine is shared: CPU time is the steadier figure). IK (planning) is timed once, apart.
- plants: the batched core on the ``--plant`` variant (default: the calibrated one, with the
  unmodelled effects and the measurement chain) and, in the same run, on ``legacy`` (the plant
  without them): the cost of the effects as a ratio measured under the same load.
- reference: the same controller and legacy plant, one trajectory at a time, sample by sample with
  ``pin.aba`` on 7-vectors, on a short slice; measured in the same run. Both are run without
  sensor noise once to check they give the same torques.

    python benchmarks/bench_simulator.py [--repeats 3] [--fraction 1.0] [--plant default]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import load_arm
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.controller import Feedforward, Gains, LaneItem, Noise, simulate_lanes
from ifl_hybrid.sim.generator import PROFILES, SimConfig, pack_lanes, pieces, plan, simulate
from ifl_hybrid.sim.ik import JointPath
from ifl_hybrid.sim.plant import PlantParams, SEAPlant, asbuilt_params
from ifl_hybrid.sim.variants import PLANTS

GOAL = 60.0


def reference(plant: SEAPlant, ff: Feedforward, path: JointPath, records: int, gains: Gains) -> np.ndarray:
    """One trajectory, one sample at a time (pin.aba per step), no sensor noise; tau at 500 Hz."""
    model, data = plant.arm.model, plant.arm.model.createData()
    per_rec, sub = int(gains.rate_hz // 500), int(plant.params.rate_hz // gains.rate_hz)
    dt_c, dt = 1.0 / gains.rate_hz, plant.dt
    n_tick = records * per_rec
    t = np.arange(-1, n_tick + 1) * dt_c
    Q, V, A = path.sample(t)
    inside = (t >= 0) & (t <= path.duration)
    u_ff, w_d = ff(Q[:, None], V[:, None], A[:, None], (inside[2:] & inside[:-2])[:, None], dt_c)
    S = plant.static_state(Q[1][None])[:, 0].copy()
    q, dq, th, dth = S
    kp, ki, kd, dm = (np.asarray(g, float) for g in (gains.kp, gains.ki, gains.kd, gains.dm))
    # the arm has been holding its start pose: the integrator holds what the feedforward misses
    z = np.clip((plant.K * (th - q) - u_ff[0, 0]) / ki, -gains.integral_limit, gains.integral_limit)
    out = np.empty((records, 7))
    for k in range(n_tick):
        e = Q[k + 1] - q
        z = np.clip(z + e * dt_c, -gains.integral_limit, gains.integral_limit)
        tau = u_ff[k, 0] + kp * e + ki * z + kd * (V[k + 1] - dq) - dm * (dth - w_d[k, 0])
        tau = np.clip(tau, -ff.nominal.effort_max, ff.nominal.effort_max)
        if k % per_rec == 0:
            out[k // per_rec] = tau
        for _ in range(sub):
            sea = plant.K * (th - q) + plant.D * (dth - dq)
            tl = sea - plant.bl * dq
            tl[1] += plant.s1_torque(q[1])
            ddq = pin.aba(model, data, q, dq, tl)
            ddth = (tau - sea - plant.friction(dth[None])[0]) / plant.Bm
            dq, dth = dq + dt * ddq, dth + dt * ddth
            q, th = q + dt * dq, th + dt * dth
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fraction", type=float, default=1.0, help="scale of the paper durations (default 1: all)")
    ap.add_argument("--reference-s", type=float, default=4.0, help="simulated s of the reference slice")
    ap.add_argument("--plant", default="default", choices=PLANTS, help="plant variant timed against legacy")
    args = ap.parse_args()

    scale = args.fraction
    params = {m: {k: v * scale for k, v in p.items()} for m, p in PROFILES["paper"].items()}
    cfg = SimConfig(side="left", profile="paper", motion_params=None if scale == 1.0 else params,
                    plant_variant=args.plant)
    legacy = SimConfig(side="left", profile="paper", motion_params=cfg.motion_params, plant_variant="legacy")
    arm = load_arm("baxter", side="left")
    t0 = time.perf_counter()
    planned = plan(cfg, arm)
    t_plan = time.perf_counter() - t0
    sim_s = sum(p.joint.duration for p in planned)
    items = pieces(cfg, planned)
    lanes = pack_lanes([it.rows / cfg.record_hz for _, it in items])
    print(f"paper profile x {scale:g}: {len(planned)} trajectories, {sim_s:.0f} simulated s, {len(items)} pieces "
          f"in {len(lanes)} lanes; IK/planning {t_plan:.1f} s ({sim_s / t_plan:.0f} sim-s per wall s)")
    speeds: dict[str, list[float]] = {args.plant: [], "legacy": []}
    cpu_speeds: dict[str, list[float]] = {args.plant: [], "legacy": []}
    for r in range(args.repeats):
        for name, c in ((args.plant, cfg), ("legacy", legacy)):   # interleaved: the same load on both
            t0, c0 = time.perf_counter(), time.process_time()
            simulate(c, planned)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            speeds[name].append(sim_s / wall)
            cpu_speeds[name].append(sim_s / cpu)
            print(f"  repeat {r + 1}, {name} plant: {wall:.1f} s wall ({speeds[name][-1]:.1f} sim-s per wall s), "
                  f"{cpu:.1f} s CPU")
    batched = statistics.median(speeds[args.plant])
    for name in speeds:
        med = statistics.median(speeds[name])
        print(f"batched core, {name} plant: median {med:.1f} simulated s per wall s = {med / GOAL:.2f} x the "
              f"{GOAL:.0f}x goal (per CPU s: {statistics.median(cpu_speeds[name]):.1f})")
    ratios = [a / b for a, b in zip(cpu_speeds[args.plant], cpu_speeds["legacy"], strict=True)]
    print(f"{args.plant} / legacy speed per CPU s: median {statistics.median(ratios):.2f} "
          f"(repeats {', '.join(f'{x:.2f}' for x in ratios)})")

    # reference: one trajectory, sample by sample, on a short slice; checked against the core
    nominal = arm
    plant = SEAPlant(nominal.with_urdf(asbuilt_urdf_path("left")), asbuilt_params("left"))
    ff = Feedforward(nominal, S1Spring(), SEAPlant(nominal, PlantParams(rate_hz=plant.params.rate_hz)))
    path = planned[0].joint
    records = int(args.reference_s * 500)
    quiet = Noise(0.0, 0.0, 0.0)
    ref_speed = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        tau_ref = reference(plant, ff, path, records, cfg.gains)
        ref_speed.append(args.reference_s / (time.perf_counter() - t0))
    core = simulate_lanes(plant, ff, [[LaneItem(path, records, np.random.default_rng(0))]], cfg.gains, quiet)
    diff = float(np.abs(core.tau[:, 0] - tau_ref).max())
    ref = statistics.median(ref_speed)
    print(f"reference (one trajectory, per-sample pin.aba loop, {args.reference_s:g} s slice): median "
          f"{ref:.1f} simulated s per wall s; max |tau| difference to the batched core {diff:.2e} N m")
    print(f"speed-up of the batched core ({args.plant} plant) over the reference (legacy): {batched / ref:.1f} x")


if __name__ == "__main__":
    main()
