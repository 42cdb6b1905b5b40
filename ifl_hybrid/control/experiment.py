"""A tracking experiment: the desired motion planned (or read from a file), the models loaded, and each
run as feedforward on the simulated as-built arm; the core of ``ifl-hybrid track`` and the tracking studies.

- ``plan_motion``: a square or circle in a workspace, planned as the dataset generator plans it;
- ``file_motion``: a trajectory file's q, dq as the desired motion;
- ``load_model``: a checkpoint folder's CasADi form (its BRNN the compiled kernel), checked against the arm;
- ``run_names``: the models' table names;
- ``track``: every model (pd, prior, plant or a checkpoint) on one motion: metrics and rollouts.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.checkpoint import load_checkpoint
from ifl_hybrid.control.casadi_model import CasadiModel, model_function, prior_function
from ifl_hybrid.control.gru_kernel import compiled_kernel
from ifl_hybrid.control.plant_casadi import CasadiPlant
from ifl_hybrid.control.rigid_casadi import RigidCasadiPlant, rigid_oracle_feedforward, rigid_pd_gains
from ifl_hybrid.control.tracking import (
    Motion,
    PDGains,
    SampledMotion,
    TrackingLoop,
    oracle_feedforward,
    tick_times,
    tracking_metrics,
    window_feedforward,
    zero_feedforward,
)
from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.robot import Arm, RobotSpec, load_arm
from ifl_hybrid.sim.any_arm import asbuilt_arm
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.ik import IKConfig, free_last_joint, joint_path, rest_posture, solve_point, track_paths, wrist_roll
from ifl_hybrid.sim.motions import MOTIONS, make_path
from ifl_hybrid.sim.plant import SEAPlant, asbuilt_params
from ifl_hybrid.sim.rigid_plant import RigidPlant, asbuilt_rigid_params
from ifl_hybrid.sim.workspaces import PAPER_CENTRES, Workspace, check_side

log = logging.getLogger(__name__)
BUILTIN = ("pd", "prior", "plant")


def plan_motion(arm: Arm, ws: Workspace, motion: str, duration_s: float = 6.0, seed: int = 0,
                ik: IKConfig | None = None, ik_rate_hz: float = 50.0) -> Motion:
    """A square or circle in workspace ``ws`` as a joint motion, planned as the dataset generator plans it
    (rest posture, differential IK, seeded wrist roll, spline); ConfigError when IK cannot follow it."""
    if motion not in ("square", "circle"):
        raise ConfigError(f"built-in tracking motions are square and circle, got {motion!r} (or give a FILE)")
    ik = ik or IKConfig()
    label = f"{motion} in workspace {ws.label} ({arm.name}, r_c {ws.r_c:g} m)"
    pair = (int(ws.first), int(ws.second))
    wi, mi = (PAPER_CENTRES.index(pair) if pair in PAPER_CENTRES else len(PAPER_CENTRES)), MOTIONS.index(motion)
    rest = rest_posture(arm, ws.centre, ws.r_w, cfg=ik)
    path = make_path(motion, ws.r_w, {"duration_s": duration_s}, ik_rate_hz, np.random.default_rng([seed, wi, mi, 0]))
    target = ws.to_base(path.p)
    q0, _ = solve_point(arm, target[:1], rest[None], ik, rest=rest[None])
    Q, E = track_paths(arm, [target], q0, rest[None], ik, fade=int(ik_rate_hz))
    q, err = Q[0], E[0]
    if err.max() > ik.tolerance:
        k = int(np.argmax(err))
        raise ConfigError(f"IK cannot follow the {label}: position error {err[k] * 1e3:.1f} mm at path time "
                          f"{path.t[k]:.2f} s (tolerance {ik.tolerance * 1e3:.1f} mm); the motion leaves the "
                          f"reachable workspace")
    if free_last_joint(arm):
        q = q.copy()
        q[:, -1] += wrist_roll(path.t, np.random.default_rng([seed, wi, mi, 1]))
    return joint_path(arm, path.t, q, ik, label=label)


def file_motion(path: str | Path, arm: Arm) -> Motion:
    """The q, dq of a trajectory file (either layout) as the desired motion, in the arm's joint order."""
    from ifl_hybrid.data import load_trajectory

    traj = load_trajectory(path).with_accelerations()
    cols = trajectory_columns(arm, traj)
    assert traj.ddq is not None
    return SampledMotion(np.arange(len(traj)) / traj.rate_hz, traj.q[:, cols], traj.dq[:, cols], traj.ddq[:, cols])


def load_model(run: str | Path, nominal: Arm, robot: RobotSpec | None = None, compiled: bool = True) -> CasadiModel:
    """A checkpoint's CasADi form; ConfigError for a model of another arm or joint count (``robot``:
    the URDF arm tracked, None for Baxter's). ``compiled``: its BRNN as the generated float32 kernel
    (control/gru_kernel.py, ~30x faster than CasADi's virtual machine on the GRUs; MX operations, with a
    warning, when there is no C compiler); False: as MX operations in float64."""
    ckpt = load_checkpoint(run)
    n = ckpt.model.scaling.n
    if n != nominal.n:
        raise ConfigError(f"{run}: the model is for {n} joints, the {nominal.name} arm has {nominal.n}")
    if robot is not None:
        if not ckpt.robot.urdf or Path(ckpt.robot.urdf).resolve() != Path(str(robot.urdf)).resolve():
            raise ConfigError(f"{run}: the model is for {ckpt.robot.urdf or ckpt.robot.robot}, not {robot.urdf}")
    elif ckpt.robot.urdf or (ckpt.robot.robot or "baxter") != "baxter":
        raise ConfigError(f"{run}: the model is for {ckpt.robot.urdf or ckpt.robot.robot}, not Baxter's arm")
    if robot is None and ckpt.robot.side != nominal.side:
        raise ConfigError(f"{run}: the model was trained for the {ckpt.robot.side} arm; tracking runs the "
                          f"{nominal.side} arm (--arm {ckpt.robot.side} or a {nominal.side}-arm model)")
    ckpt.check_arm(nominal)
    m = ckpt.model.double()
    prior = m.reference_prior(nominal) if m.kind == "hybrid" else None
    kernel = None
    if compiled:
        try:
            kernel = compiled_kernel(m.net)
        except ConfigError as e:
            log.warning("%s: the BRNN runs as MX operations (%s)", run, e)
    if kernel is None:
        return model_function(m, prior, rate_hz=ckpt.data.rate_hz)
    return model_function(m, prior, rate_hz=ckpt.data.rate_hz, network=kernel, keep=(kernel,))


def run_names(specs: list[str]) -> list[str]:
    """Table names of the models: the built-ins as they are, a checkpoint folder by the shortest tail of
    its path (a trailing ``model`` folder left out) that tells it apart from the others given."""
    parts = {s: [p for p in Path(s).parts if p not in ("", "/")] for s in specs if s not in BUILTIN}
    for s, p in parts.items():
        if len(p) > 1 and p[-1] == "model":
            parts[s] = p[:-1]
    out = []
    for s in specs:
        if s in BUILTIN:
            out.append(s)
            continue
        p = parts[s]
        for k in range(1, len(p) + 1):
            tail = "/".join(p[-k:])
            if all(o == s or "/".join(q[-k:]) != tail for o, q in parts.items()):
                break
        out.append(tail)
    return out


def tracking_plant(side: str, robot: RobotSpec | None = None) -> tuple[Arm, CasadiPlant]:
    """The nominal arm and the CasADi form of the dataset generator's as-built plant: Baxter's ``side``
    arm on series-elastic joints, or (``robot``) a URDF arm on rigid joints with the Gaz friction."""
    if robot is not None:
        nominal = robot.load()
        return nominal, RigidCasadiPlant(RigidPlant(asbuilt_arm(nominal), asbuilt_rigid_params(nominal.n)))
    check_side(side)
    nominal = load_arm("baxter", side=side)
    return nominal, CasadiPlant(SEAPlant(nominal.with_urdf(asbuilt_urdf_path(side)), asbuilt_params(side)))


def track(side: str, motion: Motion, models: list[str], gains: PDGains | None = None, dt: float = 1e-3,
          settle_s: float = 1.0, names: list[str] | None = None,
          robot: RobotSpec | None = None) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Run every model (``pd``, ``prior``, ``plant`` or a checkpoint folder) on ``motion``; returns the
    per-model metrics and the rollouts (for plots), keyed by ``names`` (default ``run_names(models)``:
    the run folders' names), in the order given. ``robot``: a URDF arm instead of Baxter's ``side`` arm
    (rigid plant; default gains :func:`rigid_pd_gains` along the motion)."""
    nominal, cplant = tracking_plant(side, robot)
    gains = gains or (rigid_pd_gains(nominal, motion) if robot is not None else PDGains.default())
    gains.check(nominal.n)
    loop = TrackingLoop(cplant, nominal.effort_max, dt)
    ticks = tick_times(motion.duration, dt, settle_s)
    labels = list(names) if names is not None else run_names(models)
    if len(labels) != len(models) or len(set(labels)) != len(labels):
        raise ConfigError(f"tracking needs one distinct name per model, got {labels} for {models}")
    resolved: dict[str, Any] = {}
    for spec, name in zip(models, labels, strict=True):
        resolved[name] = spec if spec in BUILTIN else load_model(spec, nominal, robot)
    results, runs = {}, {}
    for name, m in resolved.items():
        if m == "pd":
            ff = zero_feedforward(motion, ticks, nominal.n)
        elif m == "plant":
            ff = (rigid_oracle_feedforward(cplant, motion, ticks, dt) if isinstance(cplant, RigidCasadiPlant)
                  else oracle_feedforward(cplant, motion, ticks, dt))
        else:
            spring = S1Spring() if nominal.has_s1_spring else None
            cm = prior_function(RigidBodyPrior(nominal, spring)) if m == "prior" else m
            ff = window_feedforward(cm, motion, ticks, dt, None if robot is None else np.full(nominal.n, np.inf))
        runs[name] = loop.run(motion, ff, gains, ticks)
        results[name] = tracking_metrics(cplant.plant.arm, motion, runs[name], ff)
    return results, runs


__all__ = ["BUILTIN", "file_motion", "load_model", "plan_motion", "run_names", "track", "tracking_plant"]
