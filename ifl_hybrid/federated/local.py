"""What a federated client does in a round, in plain Python (``client_app.py`` only translates).

A client is one member of a pool (simulation: the pool and data folder come from the
server's task, the member from the node's ``partition-id``) or one robot (deployment:
the node's ``data-dir`` holds its trajectory files, all of which it trains on). Its
raw data never leave it: it replies with weights, its number of training windows and
its bounding cube.

Per round (``train_round``):

1. Prepare its trajectories once (model rate, arm joint order, prior torque for the
   hybrid; cached in the process between rounds, and on disk for every process of the machine by
   the files' contents: ``prepared_cache.py``) and split off each trajectory's
   validation block (``split_windows`` with the run seed: the same block every round).
2. Online learning (``segments_used`` k of K): the client's rows, concatenated in piece
   order, are cut into K contiguous segments; it trains on the windows that lie wholly
   inside the first k segments (at least one window: the first).
3. Its cube: forward kinematics of every sample it holds this round (model rate),
   min and max corner, m, in the arm's base frame.
4. ``train_local`` from the global weights with the round's seed (and FedProx mu).
5. Tests and measurements only: the fault the server injected (``faults.apply_fault``), obeyed
   only by a simulated node or one whose node config opts in (``faults_allowed``); a deployed
   robot ignores and logs it.
"""

from __future__ import annotations

import functools
import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ifl_hybrid.config.federation import FederationConfig
from ifl_hybrid.cubes import BoundingCube
from ifl_hybrid.data import expand_paths
from ifl_hybrid.data.windows import DataConfig, PreparedTrajectory, Split, prepare_files, split_windows
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.faults import apply_fault
from ifl_hybrid.federated.pools import ClientSpec, Piece, build_pool
from ifl_hybrid.federated.prepared_cache import prepared_files
from ifl_hybrid.federated.privacy import dp_update
from ifl_hybrid.models.hybrid import BRNNModel, HybridModel, ModelConfig, build_model
from ifl_hybrid.models.linear_stage import StageWeighting
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.prior.choice import PriorConfig, build_prior, uses_spring
from ifl_hybrid.robot import Arm, RobotSpec
from ifl_hybrid.training import TrainConfig, TrainResult, evaluate, train_local


@dataclass(frozen=True)
class LocalTask:
    """Everything the server tells a client for one round (sent as JSON in a ConfigRecord).

    The run's config travels whole, as dicts: ``robot``, ``data``, ``prior`` (``config``: the
    ``[prior]`` table, ``fit``: an identified prior's fitted parameters or None), ``model``,
    ``train`` (its ``seed`` is the run seed; ``seed`` below is this client's training seed this
    round) and ``federation``; each is rebuilt and validated on arrival (``configs()``, ``fed``), and
    what a client reads of the federation (FedProx's mu, online segments, whether to validate, the
    pool, the Adam's keeping) is derived from it (``prox_mu``, ``segments``, ...). Per round and client:
    ``seed``, ``segments_used`` (online learning: segments of its data used, 0 = all), ``fault`` (an
    injected fault, ``faults.py``; "" for none); per run: ``run``, the run's identity (its folder),
    under which a persistent client keeps its Adam; per query: ``stage_pass``, a robust pass of the
    linear stage (round 0: the coefficients and Huber thresholds to weigh the stage's statistics around,
    ``linear_stage.StageWeighting.to_dict``; None otherwise), ``secure_query``: under secure aggregation,
    the round-0 statistics a ``train``-typed message of SecAgg+'s collect stage asks for (``identify`` or
    ``stage``; "" for a training round); ``secure_weights``: a secure training round's aggregation weight of
    every client in the sum, by name (the client sends its own weight times its update, secure_training.py;
    None in a plain round).
    """

    robot: dict[str, Any] = field(default_factory=lambda: RobotSpec().as_dict())
    data: dict[str, Any] = field(default_factory=lambda: DataConfig().to_dict())
    prior: dict[str, Any] = field(default_factory=lambda: {"config": PriorConfig().to_dict(), "fit": None})
    model: dict[str, Any] = field(default_factory=lambda: ModelConfig().to_dict())
    train: dict[str, Any] = field(default_factory=lambda: TrainConfig().to_dict())
    federation: dict[str, Any] = field(default_factory=lambda: FederationConfig().to_dict())
    seed: int = 0
    segments_used: int = 0
    fault: str = ""
    run: str = ""
    stage_pass: dict[str, Any] | None = None
    secure_query: str = ""
    secure_weights: dict[str, float] | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LocalTask:
        """The task from its JSON form; unknown keys are a ConfigError (a server of another version)."""
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise ConfigError(f"the server's task has unknown key(s) {', '.join(unknown)}: client and server "
                              f"run different versions of ifl_hybrid")
        return cls(**d)

    def configs(self) -> tuple[RobotSpec, DataConfig, PriorConfig, ModelConfig, TrainConfig]:
        """The sub-configs, validated (ConfigError naming the table on a bad value)."""
        prior = self.prior if isinstance(self.prior, dict) else {}
        out = []
        for table, cls, value in (("robot", RobotSpec, self.robot), ("data", DataConfig, self.data),
                                  ("prior", PriorConfig, prior.get("config", {})),
                                  ("model", ModelConfig, self.model), ("train", TrainConfig, self.train)):
            try:
                out.append(cls.from_dict(dict(value)))
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"the server's task: bad [{table}] table ({exc})") from None
        return tuple(out)  # type: ignore[return-value]

    @property
    def fed(self) -> FederationConfig:
        """The run's ``[federation]`` table, validated (ConfigError naming the table on a bad value)."""
        try:
            return FederationConfig.from_dict(dict(self.federation))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"the server's task: bad [federation] table ({exc})") from None

    @property
    def prox_mu(self) -> float:
        """FedProx's proximal weight for this client's training (0 unless the strategy is fedprox)."""
        fed = self.fed
        return float(fed.mu) if fed.strategy == "fedprox" else 0.0

    @property
    def segments(self) -> int:
        """Online learning: the number of contiguous segments a client's data is cut into."""
        return int(self.fed.online_segments)

    @property
    def validate(self) -> bool:
        """Whether the client reports its validation-block MAE after training."""
        return bool(self.fed.validate)

    @property
    def pool(self) -> str | None:
        """A simulated client's pool (None in a deployment, where the node's config names its data)."""
        fed = self.fed
        return fed.pool if fed.data_dir else None

    @property
    def data_dir(self) -> str | None:
        """A simulated client's dataset folder (None in a deployment)."""
        return self.fed.data_dir or None

    @property
    def optimizer_state(self) -> str:
        """``fresh`` (a new Adam each round) or ``persistent`` (kept between the rounds it is sampled)."""
        return str(self.fed.optimizer_state)

    @property
    def prior_fit(self) -> dict[str, Any] | None:
        """The identified prior's fitted parameters sent with the task, if any."""
        return self.prior.get("fit") if isinstance(self.prior, dict) else None

    def local_train_config(self) -> TrainConfig:
        """This round's training settings: the run's [train] with this client's seed and FedProx mu."""
        t = self.configs()[4]
        return replace(t, seed=int(self.seed), prox_mu=float(self.prox_mu))


@dataclass
class LocalResult:
    """A client's reply: arrays (state dict as numpy), training windows, cube (2, 3) in m, metrics; with
    drift correction its control variate c_i (``control``: the loss's mean gradient over the round, by
    parameter name); and what it keeps: Adam's state after the round (``training.adam_arrays``; None
    without training)."""

    arrays: dict[str, np.ndarray]
    windows: int
    cube: np.ndarray
    metrics: dict[str, float]
    optimizer_state: dict[str, np.ndarray] | None = None
    fixed: tuple[str, ...] = ()
    """The arrays the server fixed and training never changes (a hybrid's linear stage: the model's buffers)."""
    control: dict[str, np.ndarray] | None = None


@functools.lru_cache(maxsize=4)
def load_arm_cached(spec: RobotSpec) -> Arm:
    """The arm of ``spec``, loaded once per process (a few specs kept)."""
    return spec.load()


def resolve_client(node_config: dict[str, Any], pool: str | None, data_dir: str | None) -> tuple[ClientSpec, int]:
    """The client this node is, and its index in the pool order (-1: a robot without one).

    A node whose config has ``data-dir`` is a robot holding every trajectory file of that
    folder (name: ``client-name`` or the folder name; index: ``client-index`` or -1).
    Otherwise (simulation) it is member ``partition-id`` of ``pool`` over ``data_dir``.
    """
    if node_config.get("data-dir"):
        folder = Path(str(node_config["data-dir"]))
        files = expand_paths([folder])
        name = str(node_config.get("client-name") or folder.name)
        return ClientSpec(name, tuple(Piece(f) for f in files)), int(node_config.get("client-index", -1))
    if "partition-id" not in node_config or not pool or not data_dir:
        raise ConfigError("this node has no data-dir in its node config, and the server sent no pool and data "
                          "folder for a simulated client")
    members = build_pool(pool, data_dir).clients
    pid = int(node_config["partition-id"])
    n = int(node_config.get("num-partitions", len(members)))
    if n != len(members) or not 0 <= pid < len(members):
        raise ConfigError(f"simulation has {n} nodes but pool {pool!r} has {len(members)} clients")
    return members[pid], pid


@functools.lru_cache(maxsize=64)
def _prepared(pieces: tuple[Piece, ...], robot: RobotSpec, data: DataConfig, prior: PriorConfig | None,
              prior_fit_json: str) -> tuple[PreparedTrajectory, ...]:
    """The pieces prepared at the model rate, with the prior torque unless ``prior`` is None (cached per
    process, keyed by the pieces, the arm, the data config and the prior with its fitted parameters; and
    on disk for every process, keyed by the files' contents: ``prepared_cache``)."""
    fit = json.loads(prior_fit_json) if prior_fit_json else None
    files = list(dict.fromkeys(p.path for p in pieces))

    def prepare(paths: list[str]) -> list[PreparedTrajectory]:
        arm = load_arm_cached(robot)
        return prepare_files(paths, arm, data, build_prior(arm, prior, fit) if prior is not None else None)

    settings = {"robot": robot.as_dict(), "data": data.to_dict(),
                "prior": None if prior is None else {"config": prior.to_dict(), "fit": fit}}
    whole = dict(zip(files, prepared_files(files, settings, prepare), strict=True))
    out = []
    for p in pieces:
        t = whole[p.path]
        out.append(t.cut(p.parts)[p.index] if p.parts > 1 else PreparedTrajectory(p.name, t.q, t.dq, t.tau, t.rate_hz,
                                                                                     t.prior))
    return tuple(out)


def client_split(task: LocalTask, spec: ClientSpec) -> Split:
    """The client's training and validation windows over all its data (cached trajectories). The pure
    BRNN's windows carry no prior torque."""
    robot, data, prior, mcfg, train = task.configs()
    fit = task.prior_fit if mcfg.kind == "hybrid" else None
    trajs = _prepared(spec.pieces, robot, data, prior if mcfg.kind == "hybrid" else None,
                      json.dumps(fit, sort_keys=True) if fit else "")
    return split_windows(list(trajs), data, seed=train.seed)


def client_statistics(task: LocalTask, spec: ClientSpec) -> list:
    """The identification statistics of this client's pieces (its whole data, ddq by the run's estimator at
    the files' own rate): what it sends in round 0 of an identified prior. One set of statistics in all,
    or, when the fit chooses on leave-one-file-out folds (``prior.needs_folds``), one per piece. A task
    carrying a fit (a robust pass, ``prior.huber-passes``): the statistics reweighted around that fit."""
    from ifl_hybrid.data import load_trajectory
    from ifl_hybrid.data.windows import with_ddq
    from ifl_hybrid.prior import IdentifiedPrior, identification_statistics
    from ifl_hybrid.prior.identified import huber_weights

    robot, data, prior, _, _ = task.configs()
    arm = load_arm_cached(robot)
    trajs = []
    for path in dict.fromkeys(p.path for p in spec.pieces):
        whole = with_ddq(load_trajectory(path, rate_hz=data.file_rate_hz), data.ddq)
        for p in spec.pieces:
            if p.path == path:
                trajs.append(whole.cut(p.parts)[p.index] if p.parts > 1 else whole)
    spring = uses_spring(arm, prior)
    groups = [[t] for t in trajs] if prior.needs_folds else [trajs]
    weights = None
    if task.prior_fit is not None:
        if not prior.huber_passes:
            raise ConfigError(f"{spec.name}: asked for identification statistics around a fitted prior, but the "
                              "run's prior has no robust passes (prior.huber-passes = 0)")
        weights = huber_weights(IdentifiedPrior.from_dict(arm, task.prior_fit))
    return [identification_statistics(arm, g, prior.kind, spring=spring, weights=weights) for g in groups]


def client_stage_statistics(task: LocalTask, spec: ClientSpec):
    """The linear stage's statistics of this client's training windows (one group), on the task's prior;
    a robust pass's (``task.stage_pass``): weighted around the pass's coefficients."""
    robot, data, prior, mcfg, _ = task.configs()
    model = build_model(mcfg, paper_scaling(load_arm_cached(robot), mcfg.residual_fraction),
                        window=data.window, prior=prior, prior_fit=task.prior_fit)
    if not isinstance(model, HybridModel):
        raise ConfigError(f"{spec.name}: the linear stage needs the hybrid model, the task's is {mcfg.kind!r}")
    around = None
    if task.stage_pass is not None:
        if not mcfg.stage_huber_passes:
            raise ConfigError(f"{spec.name}: asked for linear-stage statistics around a fit, but the run's stage "
                              "has no robust passes (model.stage-huber-passes = 0)")
        around = StageWeighting.from_dict(task.stage_pass)
    return model.stage_statistics(client_split(task, spec).train, by_segment=False, around=around)


def online_stop(n_rows: int, used: int, segments: int) -> int:
    """First row after the first ``used`` of ``segments`` contiguous segments of ``n_rows`` rows."""
    if segments < 1:
        raise ConfigError(f"online learning needs >= 1 segment, got {segments}")
    edges = np.linspace(0, n_rows, int(segments) + 1).round().astype(int)
    return int(edges[min(max(int(used), 0), int(segments))])


def grown_windows(split: Split, used: int, segments: int) -> tuple[Split, int]:
    """Online learning: the windows wholly inside the first ``used`` segments; returns them
    and the number of rows held (at least the first training window's)."""
    tr = split.train
    n_rows = int(tr.q.shape[0])
    if used <= 0 or used >= segments:
        return split, n_rows
    stop = online_stop(n_rows, used, segments)
    h = tr.half
    keep = tr.centres[tr.centres + h < stop]
    if keep.size == 0:
        keep = np.sort(tr.centres)[:1]
    stop = max(stop, int(keep.max()) + h + 1)
    val = split.val.centres[split.val.centres + h < stop]
    return Split(tr.with_centres(keep), split.val.with_centres(val), split.blocks), stop


def client_cube(arm: Arm, q: np.ndarray, label: str) -> np.ndarray:
    """Bounding cube of the tip over joint positions q (T, n) rad: (2, 3) min/max corners, m."""
    return BoundingCube.from_positions(arm.fk(np.asarray(q, float)), label).validate().as_array()


_log = logging.getLogger("ifl_hybrid.client")

_CUBES: dict[tuple[Any, ...], np.ndarray] = {}
"""Cubes already computed in this process: (pieces, robot, rows held) -> (2, 3)."""


def faults_allowed(node_config: dict[str, Any]) -> bool:
    """Whether this node obeys the server's fault instructions: a simulated node (a pool member by
    ``partition-id``, no data folder of its own) or a node whose operator opted in with
    ``allow-fault-injection = true``. A deployed robot (``data-dir``) never does by default: a server
    must not be able to make a robot's client exit, sleep or send poisoned weights."""
    simulated = "partition-id" in node_config and not node_config.get("data-dir")
    return simulated or str(node_config.get("allow-fault-injection", "")).lower() in ("true", "1", "yes")


def global_model(task: LocalTask, spec: ClientSpec, global_arrays: dict[str, np.ndarray]) -> BRNNModel:
    """The task's model holding the server's weights (ConfigError naming the client when they do not fit)."""
    robot, data, prior, mcfg, _ = task.configs()
    model: BRNNModel = build_model(mcfg, paper_scaling(load_arm_cached(robot), mcfg.residual_fraction),
                                   window=data.window, prior=prior, prior_fit=task.prior_fit)
    try:
        model.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in global_arrays.items()}, strict=True)
    except RuntimeError as exc:
        raise ConfigError(f"{spec.name}: the server's weights do not fit model {mcfg} "
                          f"({str(exc).splitlines()[0]})") from exc
    return model


def validate_global(task: LocalTask, spec: ClientSpec, global_arrays: dict[str, np.ndarray]) -> tuple[float, int]:
    """The global model's mean MAE (N m) on this client's validation block (all its data's, never the test
    files) and the block's number of windows; (nan, 0) for a client without validation windows."""
    val = client_split(task, spec).val
    if not len(val):
        return float("nan"), 0
    cfg = task.configs()[4]
    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    model = global_model(task, spec, global_arrays)
    return float(evaluate(model, val)["mean_mae"]), len(val)


@dataclass
class _Round:
    """One client's round up to its training: its model holding the global weights, windows, cube, settings."""

    task: LocalTask
    spec: ClientSpec
    model: BRNNModel
    split: Split
    rows: int
    cube: np.ndarray
    cfg: TrainConfig
    t_start: float


def round_data(task: LocalTask, spec: ClientSpec) -> tuple[Split, int, np.ndarray]:
    """This round's windows (online growth), the rows of data they come from, and the cube (2, 3) m of those
    rows (cached per process)."""
    robot = task.configs()[0]
    split, rows = grown_windows(client_split(task, spec), task.segments_used, task.segments)
    key = (spec.pieces, robot, rows)
    if key not in _CUBES:
        _CUBES[key] = client_cube(load_arm_cached(robot), split.train.q[:rows], spec.name)
    return split, rows, _CUBES[key]


def describe_round(task: LocalTask, spec: ClientSpec) -> tuple[int, np.ndarray]:
    """What a round's training will report before it trains: its training windows and cube (2, 3) m (the
    weights of a secure round are computed from them first)."""
    split, _, cube = round_data(task, spec)
    return len(split.train), cube


def _round_inputs(task: LocalTask, spec: ClientSpec, global_arrays: dict[str, np.ndarray]) -> _Round:
    """Steps 1-3 of a round: the global model, this round's windows (online growth) and the cube."""
    t_start = time.time()
    model = global_model(task, spec, global_arrays)
    split, rows, cube = round_data(task, spec)
    return _Round(task, spec, model, split, rows, cube, task.local_train_config(), t_start)


def _round_result(r: _Round, res: TrainResult, t_train: float, t_end: float, global_arrays: dict[str, np.ndarray],
                  allow_faults: bool) -> LocalResult:
    """Step 5 of a round: the reply (weights, windows, cube, metrics) after training, with the task's fault."""
    task, spec, model = r.task, r.spec, r.model
    metrics = {"train-loss": float(res.history[-1]["train_loss"]) if res.history else float("nan"),
               "train-seconds": res.seconds, "t-start": r.t_start, "t-train": t_train, "t-end": t_end,
               "rows": float(r.rows), "segments-used": float(task.segments_used)}
    if task.validate and len(r.split.val):
        metrics["val-mean-mae"] = float(evaluate(model, r.split.val)["mean_mae"])
    metrics["seconds"] = time.time() - r.t_start
    arrays = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    fed = task.fed
    if fed.dp_clip > 0:  # DP: clipped (and noised) here, before the reply leaves the robot (privacy.py)
        arrays = dp_update(arrays, global_arrays, fed.dp_clip, fed.dp_noise, task.seed,
                           fixed=[k for k, _ in model.named_buffers()])
    fault = task.fault
    if fault and not allow_faults:
        _log.warning("%s: ignored the server's fault instruction %r (fault injection runs only in simulation or "
                     "with node config allow-fault-injection=true)", spec.name, fault)
        fault = ""
    arrays, windows, cube = apply_fault(fault, arrays, len(r.split.train), r.cube, global_arrays, task.seed)
    return LocalResult(arrays, windows, cube, metrics, res.optimizer_state, tuple(k for k, _ in model.named_buffers()),
                       res.mean_gradient)


def train_round(task: LocalTask, spec: ClientSpec, global_arrays: dict[str, np.ndarray],
                allow_faults: bool = False, optimizer_state: dict[str, np.ndarray] | None = None,
                correction: dict[str, np.ndarray] | None = None) -> LocalResult:
    """One round on this client: from the global arrays to its trained arrays, windows and cube.

    ``allow_faults``: apply the task's injected fault (``faults_allowed``); otherwise a fault
    instruction is ignored and logged. ``optimizer_state``: the Adam state this client kept from
    the last round it trained (``LocalResult.optimizer_state``; None: a fresh Adam). ``correction``:
    SCAFFOLD's c - c_i the server sent (``training.DriftCorrection``; None: no drift correction, and no
    ``LocalResult.control``)."""
    r = _round_inputs(task, spec, global_arrays)
    t_train = time.time()
    res = train_local(r.model, r.split.train, r.cfg, optimizer_state=optimizer_state, correction=correction)
    return _round_result(r, res, t_train, time.time(), global_arrays, allow_faults)


def train_round_batched(jobs: list[tuple[LocalTask, ClientSpec, dict[str, np.ndarray] | None]],
                        global_arrays: dict[str, np.ndarray],
                        corrections: list[dict[str, np.ndarray] | None] | None = None) -> list[LocalResult]:
    """The rounds of several clients from the same global arrays in one process, trained as one batched
    model (``training_batched.train_batched``): ``jobs`` are (task, client, Adam state kept or None),
    ``corrections`` each one's drift correction (None: none); the replies equal ``train_round``'s to
    float32 rounding. For the simulation's server-side round executor (``[federation] client-trainer =
    "batched"``), which injects no faults (``FederationConfig`` refuses both)."""
    from ifl_hybrid.training_batched import train_batched

    rounds = [_round_inputs(task, spec, global_arrays) for task, spec, _ in jobs]
    t_train = time.time()
    results = train_batched([r.model for r in rounds], [r.split.train for r in rounds], [r.cfg for r in rounds],
                            optimizer_states=[st for _, _, st in jobs], corrections=corrections)
    t_end = time.time()
    return [_round_result(r, res, t_train, t_end, global_arrays, allow_faults=False)
            for r, res in zip(rounds, results, strict=True)]
