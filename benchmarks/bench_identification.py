"""Identification of the 12 real Valencia files, both kinds, against one nominal RNEA pass.

    python benchmarks/bench_identification.py [--data DIR] [--repeats 3]

Per kind: ``identification_statistics`` over every file (A^T A, A^T b, b^T b) plus
``solve_identification``, in seconds (median of the repeats), and the ratio to a plain
reference measured in the same run: one batched nominal RNEA pass (``Arm.rnea``) over the
same samples. Accelerations are computed before the clock starts. ``identified`` costs
about one RNEA pass plus its design rows; ``identified-rbd`` builds Pinocchio's joint
torque regressor sample by sample (``computeJointTorqueRegressor``, 10-20 us a sample),
which dominates.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

from ifl_hybrid.data import expand_paths, load_trajectory
from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.prior import identification_statistics, solve_identification
from ifl_hybrid.robot import load_arm

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "baxter-real-valencia2023"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of trajectory files")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    arm = load_arm("baxter", side="left")
    trajs = [load_trajectory(p, rate_hz=100.0).with_accelerations() for p in expand_paths([args.data])]
    samples = sum(len(t) for t in trajs)
    states = []
    for t in trajs:
        cols = trajectory_columns(arm, t)
        assert t.ddq is not None
        states.append((t.q[:, cols], t.dq[:, cols], t.ddq[:, cols]))
    q, dq, ddq = (np.concatenate([s[i] for s in states]) for i in range(3))
    arm.rnea(q[:10], dq[:10], ddq[:10])  # warm the thread pool
    print(f"{len(trajs)} files, {samples} samples; threads: {arm.num_threads}; repeats: {args.repeats}")
    for kind in ("identified", "identified-rbd"):
        stat_s, solve_s, ref_s = [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            arm.rnea(q, dq, ddq)
            ref_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            stats = identification_statistics(arm, trajs, kind)
            t1 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                solve_identification([stats], arm, kind)
            t2 = time.perf_counter()
            stat_s.append(t1 - t0)
            solve_s.append(t2 - t1)
        total = [a + b for a, b in zip(stat_s, solve_s, strict=True)]
        ratio = statistics.median(t / r for t, r in zip(total, ref_s, strict=True))
        print(f"{kind:15s} statistics + solve {statistics.median(total):.3f} s (median; statistics "
              f"{statistics.median(stat_s):.3f} s, solve {statistics.median(solve_s):.3f} s); "
              f"nominal RNEA pass {statistics.median(ref_s) * 1e3:.1f} ms; ratio {ratio:.0f}x; "
              f"{samples / statistics.median(total) / 1e3:.0f} k samples/s")


if __name__ == "__main__":
    main()
