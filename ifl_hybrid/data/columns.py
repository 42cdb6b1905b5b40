"""Which column of a trajectory holds which joint of an arm."""

from __future__ import annotations

import numpy as np

from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import UnknownJointError
from ifl_hybrid.robot import Arm


def trajectory_columns(arm: Arm, traj: Trajectory) -> np.ndarray:
    """Column index of each arm joint in the trajectory, shape (n,).

    Trajectory joints may be named as in the URDF (``left_s0``) or, for a sided arm,
    without the side prefix (``s0``, the paper's layout).
    """
    recorded = traj.meta.get("arm")
    if recorded and arm.side and recorded != arm.side:
        raise UnknownJointError(
            f"{traj.source}: recorded on the {recorded} arm (its manifest.json), but the arm is {arm.name}: "
            f"use --side {recorded}"
        )
    names = list(traj.joint_names)
    known = set(arm.joint_names) | set(arm.short_joint_names)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UnknownJointError(
            f"{traj.source}: joint {unknown[0]!r} is not a joint of arm {arm.name} "
            f"(joints: {', '.join(arm.joint_names)})"
        )
    idx = []
    for full, short in zip(arm.joint_names, arm.short_joint_names, strict=True):
        if full in names:
            idx.append(names.index(full))
        elif short in names:
            idx.append(names.index(short))
        else:
            raise UnknownJointError(f"{traj.source}: arm {arm.name} joint {full!r} is not in the data")
    return np.array(idx)
