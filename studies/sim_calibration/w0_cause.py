"""Why w0 misses the realism goal: the identified prior's w0 residual, and the as-built arm's part of it.

For a simulated dataset (SIM_DIR) and Valencia's training files, every file read as the calibration
reads it (100 Hz, default ddq), fitted in sample:

- the ``identified`` prior's w0 residual (MAE), and what explains it: the share of its variance a
  linear function of the joint angles' sin/cos (posture), or of ddq, accounts for;
- as-built minus nominal RNEA at w0 along the file's motions (MAE about its mean, and its gravity
  part): the ``identified`` prior keeps the nominal RNEA fixed, so this is outside its basis;
- the ``identified-rbd`` prior's w0 residual (base inertial parameters fitted).

    PYTHONPATH=$PWD python studies/sim_calibration/w0_cause.py SIM_DIR

(seed-0 quick dataset: ``ifl-hybrid dataset generate --profile quick --seed 0 --out SIM_DIR``.)
About a minute on the shared 2-core machine. Prints the figures; writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ifl_hybrid.data import expand_paths
from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.prior.identified import fit_identified_prior
from ifl_hybrid.robot import load_arm
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.calibration import load_for_calibration

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from real_sets import RATE_HZ, training_files  # noqa: E402 - the studies folder's shared set definitions

W0 = 4


def r2(y: np.ndarray, X: np.ndarray) -> float:
    """Share of the variance of y a least-squares fit on X (plus a constant) explains."""
    A = np.column_stack([X, np.ones(len(y))])
    res = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
    return float(1 - res.var() / y.var())


def report(label: str, files: list[Path], rate_hz: float | None, side: str) -> None:
    nominal = load_arm("baxter", side=side)
    asbuilt = nominal.with_urdf(asbuilt_urdf_path(side))
    trajs = [load_for_calibration(p, RATE_HZ, file_rate_hz=rate_hz) for p in files]
    prior = fit_identified_prior(nominal, trajs, "identified")
    rbd = fit_identified_prior(nominal, trajs, "identified-rbd")
    r, r_rbd, diff, grav, post, acc = [], [], [], [], [], []
    for t in trajs:
        c = trajectory_columns(nominal, t)
        assert t.ddq is not None
        q, dq, ddq, tau = t.q[:, c], t.dq[:, c], t.ddq[:, c], t.tau[:, c]
        r.append(tau[:, W0] - prior.torque_trajectory(t)[:, W0])
        r_rbd.append(tau[:, W0] - rbd.torque_trajectory(t)[:, W0])
        diff.append((asbuilt.rnea(q, dq, ddq) - nominal.rnea(q, dq, ddq))[:, W0])
        grav.append((asbuilt.gravity(q) - nominal.gravity(q))[:, W0])
        post.append(np.column_stack([np.sin(q), np.cos(q)]))
        acc.append(ddq)
    res, d, g = np.concatenate(r), np.concatenate(diff), np.concatenate(grav)
    print(f"{label} ({len(res)} samples at {RATE_HZ:g} Hz), w0, in sample:")
    print(f"  identified residual MAE {np.abs(res).mean():.3f} N m; variance explained by posture (sin/cos q) "
          f"{r2(res, np.concatenate(post)):.2f}, by ddq {r2(res, np.concatenate(acc)):.2f}")
    print(f"  as-built - nominal RNEA: MAE about its mean {np.abs(d - d.mean()).mean():.3f} N m "
          f"(gravity alone {np.abs(g - g.mean()).mean():.3f})")
    print(f"  identified-rbd residual MAE {np.abs(np.concatenate(r_rbd)).mean():.3f} N m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sim_dir", type=Path)
    args = ap.parse_args()
    report(f"sim {args.sim_dir}", sorted(expand_paths([args.sim_dir]), key=lambda p: p.name), None, "left")
    report("real valencia training files", training_files("valencia"), RATE_HZ, "left")


if __name__ == "__main__":
    main()
