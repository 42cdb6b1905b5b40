"""The arm: one kinematic chain of a URDF as a reduced Pinocchio model.

``load_arm("baxter", side="left")`` finds the nominal Baxter URDF inside the
installed ``example-robot-data`` distribution; ``load_arm(path, joints=[...],
tip_frame=...)`` loads any other arm. Every joint of the URDF that is not in the
chain is locked at zero, so the model has exactly the chain's joints, in the
order given.

Frames: positions returned by :meth:`Arm.fk` are expressed in the arm's *base
frame*, the parent link of the chain's first joint (``left_arm_mount`` for
Baxter's left arm). Dynamics use the URDF's world frame and gravity
(9.81 m/s^2 along -z of the world).

Batched functions take arrays of shape (T, n) (n = number of chain joints) and
return arrays of shape (T, n) (torques in N m, accelerations in rad/s^2) or
(T, 3) (positions in m).
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ifl_hybrid.errors import (
    ConfigError,
    DataFormatError,
    MissingDependencyError,
    UnknownJointError,
    UnknownRobotError,
)
from ifl_hybrid.settings import setting

BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
"""Baxter's arm joints in the paper's order (the URDF names are ``<side>_<joint>``)."""


@dataclass(frozen=True)
class ArmDescription:
    """A named arm in the registry: where its URDF lies and which chain to keep."""

    name: str
    distribution: str
    urdf_suffix: str
    joints: tuple[str, ...]
    tip_frame: str
    base_frame: str

    def urdf_path(self) -> Path:
        """Locate the URDF inside the installed distribution (no hard-coded path)."""
        try:
            dist = importlib.metadata.distribution(self.distribution)
        except importlib.metadata.PackageNotFoundError as exc:
            raise MissingDependencyError(
                f"robot {self.name!r} needs the Python distribution {self.distribution!r}, "
                f"which is not installed (pip install {self.distribution})"
            ) from exc
        for file in dist.files or ():
            if str(file).endswith(self.urdf_suffix):
                return Path(str(dist.locate_file(file)))
        raise MissingDependencyError(
            f"distribution {self.distribution!r} is installed but holds no file "
            f"ending in {self.urdf_suffix!r}"
        )


def _baxter(side: str) -> ArmDescription:
    return ArmDescription(
        name=f"baxter-{side}",
        distribution="example-robot-data",
        urdf_suffix="baxter_description/urdf/baxter.urdf",
        joints=tuple(f"{side}_{j}" for j in BAXTER_JOINTS),
        tip_frame=f"{side}_gripper",
        base_frame=f"{side}_arm_mount",
    )


KNOWN_ROBOTS: dict[str, tuple[str, ...]] = {"baxter": ("left", "right")}


def describe_robot(name: str, side: str | None = None) -> ArmDescription:
    """The registry entry of a named robot (``"baxter"`` with side left/right)."""
    if name not in KNOWN_ROBOTS:
        raise UnknownRobotError(
            f"unknown robot {name!r}; known robots: {', '.join(sorted(KNOWN_ROBOTS))} "
            f"(or give a URDF path with joints and tip frame)"
        )
    sides = KNOWN_ROBOTS[name]
    side = side or sides[0]
    if side not in sides:
        raise UnknownRobotError(f"robot {name!r} has no side {side!r}; sides: {', '.join(sides)}")
    return _baxter(side)


@dataclass
class Arm:
    """One serial chain of a robot, with batched kinematics and dynamics.

    Attributes:
        model: reduced Pinocchio model holding only the chain's joints.
        joint_names: URDF joint names of the chain, in model order, shape (n,).
        q_lower, q_upper: position limits, shape (n,), rad.
        v_max: velocity limits from the URDF, shape (n,), rad/s.
        effort_max: effort limits from the URDF, shape (n,), N m.
        tip_frame: end-effector frame name; base_frame: frame the positions are in.
        urdf_path: the URDF the model was built from.
        name: a short label (``baxter-left`` or the URDF file stem).
    """

    model: pin.Model
    joint_names: tuple[str, ...]
    tip_frame: str
    base_frame: str
    urdf_path: Path
    name: str
    side: str | None = None
    num_threads: int = field(default_factory=lambda: max(1, min(os.cpu_count() or 1, 8)))

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self.tip_id = self.model.getFrameId(self.tip_frame)
        self.base_id = self.model.getFrameId(self.base_frame)
        self.q_lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.q_upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.v_max = np.array(self.model.velocityLimit, dtype=float)
        self.effort_max = np.array(self.model.effortLimit, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        # The base frame is upstream of every chain joint, so its placement is fixed.
        self._world_T_base = self.data.oMf[self.base_id].copy()
        self._pool: pin.ModelPool | None = None

    @property
    def n(self) -> int:
        """Number of joints in the chain."""
        return int(self.model.nv)

    @property
    def has_s1_spring(self) -> bool:
        """A registry Baxter arm, whose s1 joint carries the gravity-assist spring."""
        return self.name in ("baxter-left", "baxter-right") and "s1" in self.short_joint_names

    @property
    def short_joint_names(self) -> tuple[str, ...]:
        """Joint names without a side prefix (``s0`` for ``left_s0``)."""
        if self.side is None:
            return self.joint_names
        prefix = f"{self.side}_"
        return tuple(j[len(prefix) :] if j.startswith(prefix) else j for j in self.joint_names)

    # ------------------------------------------------------------------ input checks
    def _batch(self, x: np.ndarray, what: str) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != self.n:
            raise DataFormatError(
                f"{what} must have shape (T, {self.n}) for arm {self.name}, got {np.shape(x)}"
            )
        return a

    def _parallel_pool(self) -> pin.ModelPool:
        if self._pool is None:
            self._pool = pin.ModelPool(self.model, self.num_threads)
        return self._pool

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tip positions in the base frame, shape (T, 3), m, for q of shape (T, n) rad."""
        qs = self._batch(q, "q")
        out = np.empty((qs.shape[0], 3))
        R = self._world_T_base.rotation
        t = self._world_T_base.translation
        model, data, fid = self.model, self.data, self.tip_id
        for i, qi in enumerate(qs):
            pin.forwardKinematics(model, data, qi)
            out[i] = pin.updateFramePlacement(model, data, fid).translation
        return (out - t) @ R

    def fk_pose(self, q: np.ndarray) -> np.ndarray:
        """Tip poses in the base frame as homogeneous matrices, shape (T, 4, 4)."""
        qs = self._batch(q, "q")
        base_inv = self._world_T_base.inverse()
        out = np.empty((qs.shape[0], 4, 4))
        for i, qi in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, qi)
            out[i] = (base_inv * pin.updateFramePlacement(self.model, self.data, self.tip_id)).homogeneous
        return out

    def position_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the tip position in the base frame at one configuration, shape (3, n)."""
        qi = np.asarray(q, dtype=float).reshape(self.n)
        J = pin.computeFrameJacobian(self.model, self.data, qi, self.tip_id, pin.LOCAL_WORLD_ALIGNED)
        return self._world_T_base.rotation.T @ J[:3]

    # ------------------------------------------------------------------ dynamics
    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Rigid-body inverse dynamics, shape (T, n), N m (Pinocchio's parallel RNEA)."""
        qs, vs, As = self._batch(q, "q"), self._batch(dq, "dq"), self._batch(ddq, "ddq")
        if not (qs.shape == vs.shape == As.shape):
            raise DataFormatError(f"q, dq and ddq differ in length: {qs.shape}, {vs.shape}, {As.shape}")
        tau = np.empty((self.n, qs.shape[0]), order="F")
        pin.rneaInParallel(
            self.num_threads,
            self._parallel_pool(),
            np.asfortranarray(qs.T),
            np.asfortranarray(vs.T),
            np.asfortranarray(As.T),
            tau,
        )
        return np.ascontiguousarray(tau.T)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques g(q), shape (T, n), N m."""
        qs = self._batch(q, "q")
        zeros = np.zeros_like(qs)
        return self.rnea(qs, zeros, zeros)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q), shape (T, n, n), kg m^2 (symmetric, CRBA)."""
        qs = self._batch(q, "q")
        out = np.empty((qs.shape[0], self.n, self.n))
        for i, qi in enumerate(qs):
            M = pin.crba(self.model, self.data, qi)
            out[i] = np.triu(M) + np.triu(M, 1).T
        return out

    def nonlinear_effects(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques h(q, dq), shape (T, n), N m."""
        qs = self._batch(q, "q")
        return self.rnea(qs, self._batch(dq, "dq"), np.zeros_like(qs))

    def aba(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics ddq = ABA(q, dq, tau), shape (T, n), rad/s^2 (parallel)."""
        qs, vs, ts = self._batch(q, "q"), self._batch(dq, "dq"), self._batch(tau, "tau")
        ddq = np.empty((self.n, qs.shape[0]), order="F")
        pin.abaInParallel(
            self.num_threads,
            self._parallel_pool(),
            np.asfortranarray(qs.T),
            np.asfortranarray(vs.T),
            np.asfortranarray(ts.T),
            ddq,
        )
        return np.ascontiguousarray(ddq.T)

    def with_urdf(self, urdf_path: str | Path) -> Arm:
        """The same chain (joints, tip, base) loaded from another URDF (an as-built variant)."""
        return _build_arm(Path(urdf_path), self.joint_names, self.tip_frame, self.base_frame,
                          name=self.name, side=self.side)


def _build_arm(
    urdf: Path,
    joints: Sequence[str],
    tip_frame: str,
    base_frame: str | None,
    name: str,
    side: str | None,
) -> Arm:
    if not urdf.is_file():
        raise DataFormatError(f"URDF file not found: {urdf}")
    try:
        full = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise DataFormatError(f"{urdf}: Pinocchio cannot parse this URDF: {exc}") from exc
    names = list(full.names)
    missing = [j for j in joints if j not in names]
    if missing:
        movable = ", ".join(n for n in names[1:])
        raise UnknownJointError(f"{urdf}: joint(s) {', '.join(missing)} not in the URDF; joints: {movable}")
    if not full.existFrame(tip_frame):
        raise UnknownJointError(f"{urdf}: tip frame {tip_frame!r} not in the URDF")
    keep = set(joints)
    lock = [full.getJointId(n) for n in names[1:] if n not in keep]
    reduced = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    order = [reduced.names[i] for i in range(1, reduced.njoints)]
    if any(reduced.joints[i].nq != 1 for i in range(1, reduced.njoints)):
        raise UnknownJointError(f"{urdf}: only one-degree-of-freedom joints are supported in the chain")
    if order != list(joints):
        raise UnknownJointError(
            f"{urdf}: joints must be given in chain order; the URDF orders them {', '.join(order)}"
        )
    if base_frame is None:
        first = reduced.getJointId(joints[0])
        base_frame = reduced.frames[reduced.frames[reduced.getFrameId(joints[0])].parentFrame].name
        if reduced.parents[first] != 0:
            raise UnknownJointError(f"{urdf}: joint {joints[0]!r} is not the first joint of the chain")
    elif not reduced.existFrame(base_frame):
        raise UnknownJointError(f"{urdf}: base frame {base_frame!r} not in the URDF")
    return Arm(reduced, tuple(joints), tip_frame, base_frame, urdf, name, side)


def load_arm(
    robot: str | Path,
    side: str | None = None,
    joints: Sequence[str] | None = None,
    tip_frame: str | None = None,
    base_frame: str | None = None,
) -> Arm:
    """Load an arm by registry name (``"baxter"``, side ``"left"``/``"right"``) or URDF path.

    Args:
        robot: a registry name or a path to a URDF file.
        side: for two-armed robots, which arm (Baxter: ``"left"`` (default) or ``"right"``).
        joints: for a URDF path, the chain's joint names in order from base to tip.
        tip_frame: for a URDF path, the end-effector frame name.
        base_frame: optional frame the FK positions are expressed in (default: the parent
            frame of the first joint).
    """
    path = Path(robot)
    if isinstance(robot, Path) or path.suffix.lower() == ".urdf" or os.sep in str(robot):
        if not joints or not tip_frame:
            raise UnknownJointError(f"loading {robot}: a URDF path needs joints=[...] and tip_frame=...")
        return _build_arm(path, list(joints), tip_frame, base_frame, name=path.stem, side=side)
    desc = describe_robot(str(robot), side)
    side_name = desc.name.split("-", 1)[1]
    return _build_arm(
        desc.urdf_path(),
        list(joints or desc.joints),
        tip_frame or desc.tip_frame,
        base_frame or desc.base_frame,
        name=desc.name,
        side=side_name,
    )


@dataclass(frozen=True)
class RobotSpec:
    """How to load the arm (the ``[robot]`` table of a run config): a registry name and side,
    or any URDF with its chain (joint names base to tip, tip frame)."""

    robot: str | None = setting("baxter", flag="--robot", help="registry robot name")
    side: str | None = setting("left", flag="--side", help="arm side for two-armed robots")
    urdf: str | None = setting(None, flag="--urdf", help="any arm: URDF path (then --joints and --tip)")
    joints: tuple[str, ...] | None = setting(None, flag="--joints", help="comma-separated chain joint names, base to "
                                             "tip (with --urdf)")
    tip: str | None = setting(None, flag="--tip", help="end-effector frame (with --urdf)")

    def __post_init__(self) -> None:
        if isinstance(self.joints, str):
            object.__setattr__(self, "joints", tuple(j.strip() for j in self.joints.split(",") if j.strip()))
        elif self.joints is not None:
            object.__setattr__(self, "joints", tuple(str(j) for j in self.joints) or None)
        if self.urdf and not (self.joints and self.tip):
            raise ConfigError(f"robot: urdf {self.urdf!r} needs joints (j1,...,jn, base to tip) and tip (a frame)")
        if not self.urdf and not self.robot:
            raise ConfigError("robot: give a registry robot name (robot = \"baxter\") or a urdf path")

    def load(self) -> Arm:
        """Load the arm (from ``urdf`` when given, else the named robot's, default baxter)."""
        if self.urdf:
            return load_arm(self.urdf, side=None, joints=self.joints, tip_frame=self.tip)
        return load_arm(self.robot or "baxter", side=self.side)

    def as_dict(self) -> dict[str, Any]:
        """The spec as a JSON-ready dict."""
        return {"robot": self.robot, "side": self.side, "urdf": self.urdf,
                "joints": list(self.joints) if self.joints else None, "tip": self.tip}

    to_dict = as_dict

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RobotSpec:
        """From ``as_dict()`` (or a ``[robot]`` table); unknown keys are a ConfigError."""
        unknown = sorted(set(d) - {"robot", "side", "urdf", "joints", "tip"})
        if unknown:
            raise ConfigError(f"robot: unknown key(s) {', '.join(unknown)}; keys: robot, side, urdf, joints, tip")
        urdf = d.get("urdf") or None
        return cls(None if urdf and "robot" not in d else d.get("robot", "baxter"),
                   None if urdf and "side" not in d else d.get("side", "left"), urdf, d.get("joints") or None,
                   d.get("tip") or None)
