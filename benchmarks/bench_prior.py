"""Batched rigid-body prior vs a per-sample Python loop of pin.rnea, measured in the same run.

Goal: the batched prior (Pinocchio's rneaInParallel over all
samples, plus the vectorised s1 spring) is >= 3x the plain loop and >= 0.5 M samples/s.
Prints the median of repeated measurements.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pinocchio as pin

from ifl_hybrid.prior import RigidBodyPrior, S1Spring
from ifl_hybrid.robot import load_arm

REPEATS = 5
T_BATCH = 400_000
T_LOOP = 50_000


def plain_loop(arm, q, dq, ddq):
    """The reference: the prior computed sample by sample, as the paper's code does it
    (one inverse-dynamics call, then the s1 spring, per sample), gathered into an array."""
    out = np.empty_like(q)
    model, data, spring = arm.model, arm.data, S1Spring()
    for i in range(q.shape[0]):
        tau = pin.rnea(model, data, q[i], dq[i], ddq[i])
        tau[1] -= spring.torque(q[i, 1])
        out[i] = tau
    return out


def rnea_only_loop(arm, q, dq, ddq):
    """The barest loop: pin.rnea per sample, no spring (a lower bound on any per-sample loop)."""
    out = np.empty_like(q)
    model, data = arm.model, arm.data
    for i in range(q.shape[0]):
        out[i] = pin.rnea(model, data, q[i], dq[i], ddq[i])
    return out


def main() -> None:
    arm = load_arm("baxter", side="left")
    prior = RigidBodyPrior(arm, S1Spring())
    rng = np.random.default_rng(0)
    q = rng.uniform(arm.q_lower, arm.q_upper, size=(T_BATCH, 7))
    dq = rng.normal(size=(T_BATCH, 7))
    ddq = rng.normal(scale=3, size=(T_BATCH, 7))
    ref = plain_loop(arm, q[:1000], dq[:1000], ddq[:1000])
    np.testing.assert_allclose(prior.torque(q[:1000], dq[:1000], ddq[:1000]), ref, atol=1e-9)
    batched, loop, bare = [], [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        prior.torque(q, dq, ddq)
        batched.append(T_BATCH / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        plain_loop(arm, q[:T_LOOP], dq[:T_LOOP], ddq[:T_LOOP])
        loop.append(T_LOOP / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        rnea_only_loop(arm, q[:T_LOOP], dq[:T_LOOP], ddq[:T_LOOP])
        bare.append(T_LOOP / (time.perf_counter() - t0))
    b, lp = statistics.median(batched), statistics.median(loop)
    ratios = sorted(x / y for x, y in zip(batched, loop, strict=True))
    print(f"threads: {arm.num_threads}; repeats: {REPEATS}")
    print(f"batched prior (rneaInParallel + spring): {b / 1e6:.3f} M samples/s (median)")
    print(f"plain per-sample prior loop (rnea+spring): {lp / 1e6:.3f} M samples/s (median)")
    bare_ratio = statistics.median(x / y for x, y in zip(batched, bare, strict=True))
    print(f"bare pin.rnea loop (no spring):            {statistics.median(bare) / 1e6:.3f} M samples/s (median); "
          f"batched / bare {bare_ratio:.2f}x")
    print(f"ratio batched / loop: median {statistics.median(ratios):.2f}x (range {ratios[0]:.2f}-{ratios[-1]:.2f}); "
          f"goal >= 3x and >= 0.5 M samples/s: {'met' if statistics.median(ratios) >= 3 and b >= 5e5 else 'NOT met'}")


if __name__ == "__main__":
    main()
