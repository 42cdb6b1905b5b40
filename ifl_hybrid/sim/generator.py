"""The simulated Baxter dataset: paper protocol, as-built plant, files in the paper's layout.

``generate_dataset(out, side, profile, seed)`` plans every trajectory of a profile (six workspaces
x four motions), turns the Cartesian paths into joint paths by IK (all paths at once), simulates all
of them in one batch (trajectories packed into lanes of similar length), and writes per trajectory
``<motion>_p<first>_t<second>.csv`` (paper layout: q, dq, tau as the plant variant's measurement
chain logs them, at ``record_hz``, 100 Hz by default) with its ``.cube`` sidecar, then
``manifest.json`` (config, plant variant, seed, per-file figures, provenance) last.
"""

from __future__ import annotations

import importlib.metadata
import itertools
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.cubes import BoundingCube
from ifl_hybrid.data import Trajectory, write_cube_sidecar, write_named_csv, write_paper_file
from ifl_hybrid.data.paper_format import PAPER_JOINTS
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.rnea import RigidBodyPrior
from ifl_hybrid.prior.spring import S1Spring
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import Arm, RobotSpec, load_arm
from ifl_hybrid.sim.any_arm import arm_workspaces, asbuilt_arm_urdf
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path, sha256
from ifl_hybrid.sim.controller import Feedforward, Gains, LaneItem, Noise, simulate_lanes
from ifl_hybrid.sim.ik import (
    IKConfig,
    JointPath,
    free_last_joint,
    joint_path,
    rest_posture,
    retime,
    solve_point,
    track_paths,
    wrist_roll,
)
from ifl_hybrid.sim.motions import MOTIONS, CartesianPath, make_path
from ifl_hybrid.sim.plant import PlantParams, SEAPlant
from ifl_hybrid.sim.rigid_plant import RigidFeedforward, RigidParams, RigidPlant, asbuilt_rigid_params, rigid_gains
from ifl_hybrid.sim.sensing import LogChain, jitter_ticks
from ifl_hybrid.sim.variants import PLANTS, plant_variant
from ifl_hybrid.sim.workspaces import Workspace, check_side, paper_workspaces

RECORD_HZ = 100.0
"""Default record rate, Hz: a real Baxter's joint_states rate and the rate the paper's models (and the
toolkit's, data.rate-hz) use; the paper recorded at 500 Hz and downsampled to 100 Hz (docs/simulator.md)."""
RIGID_RECORD_HZ = 500.0
"""Default record rate of a rigid-joint URDF arm, Hz (arms such as the Panda log at up to 1 kHz; the Panda
example, docs/examples/panda.md, was measured at 500 Hz)."""
PROFILES: dict[str, dict[str, dict[str, float]]] = {
    # per workspace: random 15 s, spiral 3 x (3 + 1) s + 2 x 2 s joins, square 5.9 s, circle 6 s
    "quick": {"random": {"duration_s": 15.0}, "spiral": {"segment_s": 3.0},
              "square": {"duration_s": 6.0}, "circle": {"duration_s": 6.0}},
    # per workspace: random 380 s, spiral 3 x (30 + 1) s + joins (longer where slowed), square and
    # circle 60 s: about 3,600 s = 1.8 M samples per arm, ~80 % training (random + spiral)
    "paper": {"random": {"duration_s": 380.0}, "spiral": {"segment_s": 30.0},
              "square": {"duration_s": 60.0}, "circle": {"duration_s": 60.0}},
}
SESSION_SLOT_S = {"quick": 20.0, "paper": 400.0}
"""Recording session per profile: trajectory (workspace i, motion j) of the profile's 6 x 4 is recorded in
slot 4 i + j of this many seconds (at least its longest trajectory), so its session time (the friction
warm-up's clock, ``effects.FrictionDrift``) does not depend on which other trajectories are simulated."""


@dataclass(frozen=True)
class SimConfig:
    """Everything that decides a generated dataset (all of it goes into the manifest)."""

    side: str = "left"
    profile: str = "quick"
    seed: int = 0
    workspaces: tuple[str, ...] | None = None      # labels (``p15_t70``); None = all six
    motions: tuple[str, ...] = MOTIONS
    motion_params: dict[str, dict[str, float]] | None = None   # None = PROFILES[profile]
    ik: IKConfig = field(default_factory=IKConfig)
    ik_rate_hz: float = 50.0
    gains: Gains = field(default_factory=Gains)
    noise: Noise = field(default_factory=Noise)
    plant: PlantParams | RigidParams | None = None  # None = the plant variant's (rigid arms: asbuilt_rigid_params)
    record_hz: float = 0.0                          # 0 = the arm's default: RECORD_HZ (Baxter), RIGID_RECORD_HZ
    piece_s: float = 100.0                          # longer trajectories are simulated in pieces
    warmup_s: float = 4.0                           # warm-up simulated (and dropped) before a piece
    robot: RobotSpec | None = None                  # None = Baxter's ``side`` arm; a URDF arm: rigid joints
    plant_variant: str = "default"                  # sim.variants.PLANTS: effects and measurement chain (Baxter)
    log: LogChain | None = None                     # None = the plant variant's chain (rigid arms: LogChain())

    def __post_init__(self) -> None:
        check_side(self.side)
        if self.plant_variant not in PLANTS:
            raise ConfigError(f"unknown plant variant {self.plant_variant!r}; plants: {', '.join(PLANTS)}")
        if self.robot is not None and self.plant_variant != "default":
            raise ConfigError(f"plant variant {self.plant_variant!r} is Baxter's; a URDF arm has one plant (rigid "
                              "joints, Gaz et al. friction): leave --plant at default")
        if not self.record_hz:
            object.__setattr__(self, "record_hz", RECORD_HZ if self.robot is None else RIGID_RECORD_HZ)
        per_rec = self.gains.rate_hz / self.record_hz if self.record_hz > 0 else 0.0
        if not (per_rec >= 1 and abs(per_rec - round(per_rec)) < 1e-9):
            raise ConfigError(f"record_hz must divide the controller rate {self.gains.rate_hz:g} Hz, got "
                              f"{self.record_hz!r}")
        if self.profile not in PROFILES:
            raise ConfigError(f"unknown profile {self.profile!r}; profiles: {', '.join(PROFILES)}")
        bad = [m for m in self.motions if m not in MOTIONS]
        if bad or not self.motions:
            raise ConfigError(f"unknown motion {bad[0] if bad else '(none)'}; motions: {', '.join(MOTIONS)}")
        if not float(self.seed).is_integer() or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not (self.piece_s > 0 and self.warmup_s >= 0):
            raise ConfigError(f"piece_s must be > 0 and warmup_s >= 0, got {self.piece_s}, {self.warmup_s}")
        if self.plant is not None and (self.robot is None) == isinstance(self.plant, RigidParams):
            raise ConfigError("plant: Baxter's arm takes PlantParams (series-elastic), a URDF arm (robot) RigidParams")

    def params(self, motion: str) -> dict[str, float]:
        """Parameters of ``motion`` (the profile's unless ``motion_params`` is given)."""
        return (self.motion_params or PROFILES[self.profile])[motion]

    def plant_params(self) -> PlantParams | RigidParams:
        """The plant's parameters (the plant variant's as-built arm unless ``plant`` is given)."""
        if self.robot is not None:
            return self.plant or asbuilt_rigid_params(len(self.robot.joints or ()))
        return self.plant or plant_variant(self.plant_variant, self.side)[0]

    def log_chain(self) -> LogChain:
        """The measurement chain (the plant variant's unless ``log`` is given; a URDF arm logs what its
        controller measured and commanded, ``LogChain()``)."""
        if self.robot is not None:
            return self.log or LogChain()
        return self.log or plant_variant(self.plant_variant, self.side)[1]

    def nominal_arm(self) -> Arm:
        """The nominal arm: Baxter's ``side`` arm, or the URDF arm of ``robot``."""
        return self.robot.load() if self.robot is not None else load_arm("baxter", side=self.side)

    def selected(self) -> list[tuple[int, Workspace]]:
        """The (index, workspace) pairs to simulate (all of the paper's unless ``workspaces`` is given)."""
        all_ws = list(enumerate(arm_workspaces(self.robot) if self.robot else paper_workspaces(self.side)))
        if self.workspaces is None:
            return all_ws
        known = {ws.label: (i, ws) for i, ws in all_ws}
        bad = [w for w in self.workspaces if w not in known]
        if bad:
            raise ConfigError(f"unknown workspace {bad[0]!r}; workspaces: {', '.join(known)}")
        return [known[w] for w in self.workspaces]


@dataclass
class Planned:
    """One trajectory to simulate: its file name, task, Cartesian path, joint path and rest posture."""

    name: str
    workspace: Workspace
    motion: str
    index: tuple[int, int]          # (workspace index in the paper's list, motion index)
    path: CartesianPath
    joint: JointPath
    ik_error_max_m: float
    t_real: np.ndarray              # (N,) s: real time of each path sample (path.t / scale, or retimed)


@dataclass
class Simulated:
    """One simulated trajectory at the record rate: measured q, dq, commanded tau, true q, (T, 7)."""

    planned: Planned
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    q_true: np.ndarray
    saturations: np.ndarray         # (7,) clipped controller ticks per joint


def _rng(cfg: SimConfig, index: tuple[int, int], *stream: int) -> np.random.Generator:
    return np.random.default_rng([int(cfg.seed), index[0], index[1], *stream])


def plan(cfg: SimConfig, arm: Arm) -> list[Planned]:
    """Cartesian paths of the profile and their joint paths (IK of all paths at once, nominal arm)."""
    items = []
    for wi, ws in cfg.selected():
        rest = rest_posture(arm, ws.centre, ws.r_w, cfg=cfg.ik)
        for motion in cfg.motions:
            mi = MOTIONS.index(motion)
            path = make_path(motion, ws.r_w, cfg.params(motion), cfg.ik_rate_hz, _rng(cfg, (wi, mi), 0))
            items.append((ws, motion, (wi, mi), path, rest))
    rests = np.array([it[4] for it in items])
    targets = [ws.to_base(path.p) for ws, _, _, path, _ in items]
    q0, _ = solve_point(arm, np.array([t[0] for t in targets]), rests, cfg.ik, rest=rests)
    Q, E = track_paths(arm, targets, q0, rests, cfg.ik, fade=int(cfg.ik_rate_hz))
    roll = free_last_joint(arm)
    out = []
    for (ws, motion, idx, path, _), q, err in zip(items, Q, E, strict=True):
        label = f"{motion} in workspace {ws.label} ({arm.name})"
        if err.max() > cfg.ik.tolerance:
            k = int(np.argmax(err))
            raise ConfigError(f"IK cannot follow {label}: position error {err[k] * 1e3:.1f} mm at path time "
                              f"{path.t[k]:.2f} s (tolerance {cfg.ik.tolerance * 1e3:.1f} mm)")
        if roll:
            q = q.copy()
            q[:, -1] += wrist_roll(path.t, _rng(cfg, idx, 1))
        t = path.t
        if motion == "random":  # slowed locally where it is fast (spirals: uniformly, below)
            t = retime(arm, path.t, q, cfg.ik)
            path.meta["retimed_duration_s"] = float(t[-1])
        jp = joint_path(arm, t, q, cfg.ik, label=label)
        out.append(Planned(f"{motion}_{ws.label}", ws, motion, idx, path, jp, float(err.max()), t / jp.scale))
    return out


def pack_lanes(durations: list[float]) -> list[list[int]]:
    """First-fit decreasing: trajectory indices grouped in lanes no longer than the longest one."""
    cap = max(durations) * 1.0001
    lanes: list[list[int]] = []
    load: list[float] = []
    for i in sorted(range(len(durations)), key=lambda i: -durations[i]):
        for b in range(len(lanes)):
            if load[b] + durations[i] <= cap:
                lanes[b].append(i)
                load[b] += durations[i]
                break
        else:
            lanes.append([i])
            load.append(durations[i])
    return lanes


def records(jp: JointPath, record_hz: float) -> int:
    return round(jp.duration * record_hz) + 1


def pieces(cfg: SimConfig, planned: list[Planned]) -> list[tuple[int, LaneItem]]:
    """Cut trajectories longer than ``piece_s`` into equal pieces (items of the lanes).

    A piece after the first starts ``warmup_s`` earlier, from the state tracking the desired motion,
    and its warm-up rows are dropped: the closed loop forgets its start within the warm-up, so the
    joined records equal a continuous run's to far below the sensor noise (tests/test_sim.py). Short
    profiles (quick) are not cut. Each piece draws its noise from its own seeded generator, so a
    trajectory's records do not depend on which other trajectories are simulated with it; nor does its
    session time (``SESSION_SLOT_S``).
    """
    piece_rows = round(cfg.piece_s * cfg.record_hz)
    warm = round(cfg.warmup_s * cfg.record_hz)
    per_rec = round(cfg.gains.rate_hz / cfg.record_hz)
    chain = cfg.log_chain()
    out = []
    for i, p in enumerate(planned):
        n = records(p.joint, cfg.record_hz)
        session = (p.index[0] * len(MOTIONS) + p.index[1]) * SESSION_SLOT_S[cfg.profile]
        edges = np.linspace(0, n, -(-n // piece_rows) + 1).round().astype(int)
        for j, (a, b) in enumerate(itertools.pairwise(edges)):
            w = min(int(a), warm)
            jit = jitter_ticks(chain, w + int(b - a), per_rec, cfg.gains.rate_hz, _rng(cfg, p.index, 3, j))
            out.append((i, LaneItem(p.joint, int(b - a), _rng(cfg, p.index, 2, j), int(a), w, jit,
                                    session + (int(a) - w) / cfg.record_hz)))
    return out


def gain_postures(arm: Arm, samples: int = 512, seed: int = 4242) -> np.ndarray:
    """Postures (samples, n) the rigid arm's gains are designed over: seeded uniform samples of the joint
    range 0.05 rad inside the limits (fixed seed: the gains are part of the task, not of a run)."""
    lo, hi = arm.q_lower + 0.05, arm.q_upper - 0.05
    return np.random.default_rng(seed).uniform(lo, hi, size=(samples, arm.n))


def controller_gains(cfg: SimConfig, nominal: Arm, planned: list[Planned]) -> Gains:
    """The controller's gains: ``cfg.gains`` for Baxter; for a rigid URDF arm :func:`rigid_gains` from its
    nominal inertia over :func:`gain_postures` (the same whatever the workspaces, motions or seed)."""
    if cfg.robot is None:
        return cfg.gains
    return rigid_gains(nominal, gain_postures(nominal))


def closed_loop(cfg: SimConfig, planned: list[Planned]) -> tuple[SEAPlant | RigidPlant, Feedforward | RigidFeedforward,
                                                                  Gains]:
    """The as-built plant, the controller's nominal feedforward and its gains: Baxter's series-elastic
    arm, or a URDF arm's rigid joints (sim/rigid_plant.py: gains from its inertia at the rest postures)."""
    nominal = cfg.nominal_arm()
    params = cfg.plant_params()
    if isinstance(params, RigidParams):
        ff = RigidFeedforward(nominal, params.friction.for_joints(nominal.n))
        rigid = RigidPlant(nominal.with_urdf(asbuilt_arm_urdf(nominal)), params)
        return rigid, ff, controller_gains(cfg, nominal, planned)
    plant = SEAPlant(nominal.with_urdf(asbuilt_urdf_path(cfg.side)), params)
    catalogue = SEAPlant(nominal, PlantParams(rate_hz=plant.params.rate_hz))
    return plant, Feedforward(nominal, S1Spring(), catalogue), cfg.gains


def simulate(cfg: SimConfig, planned: list[Planned], progress: bool = False) -> list[Simulated]:
    """The simulation core: all planned trajectories (or their pieces) in one batch on the as-built plant."""
    plant, ff, gains = closed_loop(cfg, planned)
    items = pieces(cfg, planned)
    lanes_idx = pack_lanes([it.rows / cfg.record_hz for _, it in items])
    lanes = [[items[k][1] for k in lane] for lane in lanes_idx]
    lane_s = max(sum(it.rows for it in lane) for lane in lanes) / cfg.record_hz
    work_s = sum(it.rows for _, it in items) / cfg.record_hz
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(work_s), unit="sim-s", desc=f"simulating {len(planned)} trajectories in "
                   f"{len(lanes)} lanes", leave=False,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total_fmt} sim-s [{elapsed}<{remaining}]")

    def advance(lane_seconds: float) -> None:
        # the lanes' last ticks may pass lane_s by a record or so: never past the bar's total
        assert bar is not None
        bar.update(min(lane_seconds * work_s / lane_s, bar.total - bar.n))

    res = simulate_lanes(plant, ff, lanes, gains, cfg.noise, cfg.record_hz, progress=advance if bar else None,
                         log=cfg.log_chain())
    if bar:
        bar.update(bar.total - bar.n)  # done: whatever the lanes' rounding left
        bar.close()
    parts: dict[int, list[tuple[int, tuple[np.ndarray, ...]]]] = {}
    for b, lane in enumerate(lanes_idx):
        k0 = 0
        for k in lane:
            i, it = items[k]
            rows = slice(k0 + it.warmup, k0 + it.rows)
            parts.setdefault(i, []).append((it.row0, tuple(a[rows, b] for a in (res.q, res.dq, res.tau, res.q_true,
                                                                                   res.saturated))))
            k0 += it.rows
    out = []
    for i, p in enumerate(planned):
        q, dq, tau, q_true, sat = (np.concatenate([pa[j] for _, pa in sorted(parts[i], key=lambda x: x[0])])
                                   for j in range(5))
        out.append(Simulated(p, q, dq, tau, q_true, sat.sum(axis=0).astype(int)))
    return out


def figures(arm: Arm, sim: Simulated, record_hz: float, stride: int = 5) -> dict[str, object]:
    """Cartesian tracking error (true tip vs desired tip, every ``stride``-th row), torque maxima,
    saturations and the nominal prior+spring residual MAE of one simulated trajectory."""
    t = np.arange(len(sim.q)) / record_hz
    q_des = sim.planned.joint.sample(t[::stride])[0]
    err = np.linalg.norm(arm.fk(q_des) - arm.fk(sim.q_true[::stride]), axis=1)
    traj = Trajectory(sim.q, sim.dq, sim.tau, record_hz, arm.joint_names, source=sim.planned.name)
    prior = RigidBodyPrior(arm, S1Spring() if arm.has_s1_spring else None).torque_trajectory(traj)
    return {"rms_tracking_error_mm": float(np.sqrt(np.mean(err**2)) * 1e3),
            "max_tracking_error_mm": float(err.max() * 1e3),
            "max_abs_tau_nm": np.abs(sim.tau).max(axis=0).tolist(), "saturated_ticks": sim.saturations.tolist(),
            "prior_spring_mae_nm": np.abs(sim.tau - prior).mean(axis=0).tolist()}


def check_out(out: Path, force: bool) -> None:
    """Refuse an output path that is a file, or a folder that is not empty (unless ``force``)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(f"--out {out} exists and is not empty; choose another folder or pass --force")


def _prepare_out(out: Path, force: bool) -> None:
    check_out(out, force)
    if out.is_dir():
        for f in out.iterdir():
            if f.name == "manifest.json" or (f.is_file() and f.name.split("_")[0] in MOTIONS
                                             and f.name.endswith((".csv", ".csv.cube"))):
                f.unlink()
    out.mkdir(parents=True, exist_ok=True)


def generate_dataset(out: str | os.PathLike[str], side: str = "left", profile: str = "quick", seed: int = 0,
                     progress: bool = True, force: bool = False, config: SimConfig | None = None,
                     plant: str = "default", record_hz: float = 0.0) -> Path:
    """Generate one arm's simulated dataset into ``out``; returns the manifest path.

    ``plant``: the plant variant (``sim.variants.PLANTS``); ``record_hz``: the record rate, Hz (0: the arm's default).
    ``config`` (a SimConfig) replaces side/profile/seed/plant/record_hz when given (reduced configs for tests).
    """
    cfg = config or SimConfig(side=side, profile=profile, seed=seed, plant_variant=plant, record_hz=record_hz)
    folder = Path(out)
    _prepare_out(folder, force)
    nominal = cfg.nominal_arm()
    planned = plan(cfg, nominal)
    sims = simulate(cfg, planned, progress=progress)
    files = []
    for sim in sims:
        p = sim.planned
        path = folder / f"{p.name}.csv"
        if cfg.robot is None:
            write_paper_file(path, Trajectory(sim.q, sim.dq, sim.tau, cfg.record_hz, PAPER_JOINTS, source=str(path)))
        else:  # any other arm: named columns (the URDF's joint names), same file names
            write_named_csv(path, Trajectory(sim.q, sim.dq, sim.tau, cfg.record_hz, nominal.joint_names))
        cube = BoundingCube.from_positions(nominal.fk(sim.q), label=p.name).validate()
        write_cube_sidecar(path, cube.lo, cube.hi, nominal.base_frame)
        files.append({"file": path.name, "motion": p.motion, "workspace": p.workspace.label, "rows": len(sim.q),
                      "duration_s": len(sim.q) / cfg.record_hz, "time_scale": p.joint.scale,
                      "ik_error_max_mm": p.ik_error_max_m * 1e3, "path": p.path.meta,
                      "cube_m": cube.as_array().tolist(), **figures(nominal, sim, cfg.record_hz)})
    urdf = asbuilt_urdf_path(cfg.side) if cfg.robot is None else asbuilt_arm_urdf(nominal)
    gains = controller_gains(cfg, nominal, planned)
    baxter = cfg.robot is None
    n = nominal.n
    manifest = {
        "dataset": f"simulated {'Baxter' if baxter else nominal.name} (ifl_hybrid.sim), paper protocol",
        "profile": cfg.profile, "arm": cfg.side if baxter else nominal.name,
        "plant": cfg.plant_variant if baxter else "rigid",
        "seed": int(cfg.seed), "rate_hz": cfg.record_hz,
        "columns": (f"q ({n}, rad), dq ({n}, rad/s), tau ({n}, N m)" if baxter else
                    "named CSV: time (s), q_<joint> (rad), dq_<joint> (rad/s), tau_<joint> (N m)"),
        "joints": list(PAPER_JOINTS if baxter else nominal.joint_names), "cube_frame": nominal.base_frame,
        "config": {"workspaces": [ws.as_dict() for _, ws in cfg.selected()], "motions": list(cfg.motions),
                   "motion_params": {m: cfg.params(m) for m in cfg.motions}, "ik": vars(cfg.ik),
                   "ik_rate_hz": cfg.ik_rate_hz, "plant_variant": cfg.plant_variant if baxter else "rigid",
                   "plant": cfg.plant_params().as_dict(), "log": cfg.log_chain().as_dict(),
                   "controller": gains.as_dict(), "noise": cfg.noise.as_dict(),
                   "simulation": {"scheme": "semi-implicit Euler", "plant_rate_hz": cfg.plant_params().rate_hz,
                                  "controller_rate_hz": gains.rate_hz, "record_rate_hz": cfg.record_hz,
                                  "piece_s": cfg.piece_s,
                                  "warmup_s": cfg.warmup_s, "pieces": len(pieces(cfg, planned))},
                   "asbuilt_urdf": {"path": str(urdf), "sha256": sha256(urdf)},
                   "nominal_urdf": {"path": str(nominal.urdf_path),
                                    "example_robot_data": importlib.metadata.version("example-robot-data")}},
        "samples": int(sum(f["rows"] for f in files)), "files": files, "provenance": run_metadata(),
    }
    if not baxter:
        manifest["robot"] = cfg.robot.as_dict() if cfg.robot else None
    return write_json_atomic(folder / "manifest.json", manifest)


__all__ = ["PLANTS", "PROFILES", "RECORD_HZ", "SimConfig", "generate_dataset", "pack_lanes", "pieces", "plan",
           "simulate"]
