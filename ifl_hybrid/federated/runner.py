"""Federated runs: the config, its validation (before Ray starts), run and resume on Flower's simulation.

``FederatedConfig`` is every setting of a run; each can come from a TOML file
(``--config FILE.toml``, keys as the flags: ``local-epochs = 5`` or ``local_epochs``),
from ``[tool.flwr.app.config]`` / ``--run-config`` under ``flwr run`` (same keys), or from
flags; flags win over the file, the file over the defaults. ``run_federated(cfg)``
validates it, writes RUN/config.json (resolved config + provenance), and runs the
ServerApp and ClientApp of ``server_app.py`` / ``client_app.py`` on Flower's simulation
engine (``flwr.simulation.run_simulation``, one SuperNode per pool client, Ray
actors of ``client-cpus`` CPUs each). A failed run raises (the ServerApp's exception is
re-raised by the simulation), and the command also checks that the run reached its last
round and saved RUN/model. ``--resume RUN`` continues from RUN/state.npz.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
import tomllib
import warnings
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from ifl_hybrid.errors import ConfigError, DataFormatError, IflHybridError
from ifl_hybrid.federated.pools import FLEET_TEST, POOL_NAMES, build_pool
from ifl_hybrid.federated.state import STATE_FILE, load_state
from ifl_hybrid.federated.strategies import check_robust, check_strategy
from ifl_hybrid.federated.validation import DEFAULT_MIN_VOLUME
from ifl_hybrid.provenance import run_metadata, write_json_atomic

RUN_SETTINGS = ("rounds", "eval_every", "out", "client_cpus", "ray_cpus", "round_timeout", "poll_interval",
                "save_replies", "verbose")
"""Keys that do not change the weights a round produces: they may differ on ``--resume``."""


@dataclass(frozen=True)
class FederatedConfig:
    """A federated run. Units: rate and file_rate in Hz, round_timeout and poll_interval in s."""

    data_dir: str = ""                 # dataset folder of the pool ("" in deployment: use test_files)
    pool: str = "all"
    strategy: str = "fedavg"           # fedavg | fedprox | fedcube | fedcubenq
    model: str = "hybrid"              # brnn | hybrid
    rounds: int = 10
    local_epochs: int = 10
    clients_per_round: int = 4
    mu: float = 0.25                   # FedProx proximal weight (used by fedprox only; paper's best 0.25)
    seed: int = 0
    out: str = ""                      # run folder RUN
    eval_every: int = 10               # test-set evaluation every N rounds (and after the last)
    lr: float = 1e-3
    batch_size: int = 1024
    window: int = 25
    stride: int = 1
    rate: float = 100.0
    val_fraction: float = 0.2
    file_rate: float = 0.0             # rate of the files when not recorded in them (0: from the files)
    hidden: int = 64
    prior_feature: bool = False
    spring: bool = True
    residual_fraction: float = 0.2
    cube_low: float = 0.1
    cube_high: float = 1.0             # 0.1 + 1/9 reproduces the published code's range
    online: bool = False               # online learning: data grow by one of online_segments per selection
    online_segments: int = 475
    robot: str = "baxter"
    side: str = "left"
    threads: int = 2                   # torch CPU threads per client
    device: str = "cpu"
    validate: bool = True              # each client reports its validation-block MAE after training
    client_cpus: float = 2.0           # Ray CPUs per client (capped at ray-cpus): 2 on 2 cores = one at a time
    ray_cpus: int = 0                  # CPUs Ray may use (0: all)
    round_timeout: float = 3600.0
    poll_interval: float = 0.01        # simulation: how often the server polls for replies (Flower: 0.1)
    test_files: tuple[str, ...] = ()   # default: the pool's test set
    expected_clients: int = 0          # deployment: SuperNodes to wait for (default: the pool's size)
    save_replies: bool = False         # keep every round's client arrays in RUN/replies (tests)
    verbose: bool = False              # Flower's and Ray's own logs
    # faults and adversaries (docs/robustness.md)
    min_replies: int = 0               # valid replies a round needs, else it is skipped (0: ceil(clients/round / 2))
    max_update_norm: float = 0.0       # reject a reply whose ||w - w_global||_2 exceeds it (0: no bound)
    cube_checks: bool = True           # cube strategies: reject cubes below cube-min-volume or outside reach
    cube_min_volume: float = DEFAULT_MIN_VOLUME  # m^3
    max_weight: float = -1.0           # cap on a client's weight, x the equal share (0: none; -1: 2 for cubes)
    robust: str = "none"               # none | trimmed-mean | median (coordinate-wise, weighted)
    trim: float = 0.25                 # trimmed-mean: fraction cut at each end
    dp_clip: float = 0.0               # DP: clip each update to this L2 norm (0: off)
    dp_noise: float = 0.0              # DP: noise multiplier z (std z * dp-clip * max weight)
    faults: str = ""                   # fault injection "CLIENT:ROUND:KIND[=VALUE],..." (faults.py)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["test_files"] = list(self.test_files)
        return d

    def weights_config(self) -> dict[str, Any]:
        """The settings that decide the weights (the state's fingerprint)."""
        return {k: v for k, v in self.to_dict().items() if k not in RUN_SETTINGS}

    @classmethod
    def from_mapping(cls, d: dict[str, Any], where: str = "config") -> FederatedConfig:
        """From TOML / run-config keys (dashes or underscores); unknown keys are an error."""
        known = {f.name: f for f in fields(cls)}
        kw: dict[str, Any] = {}
        for key, value in d.items():
            name = str(key).replace("-", "_")
            if name not in known:
                keys = ", ".join(k.replace("_", "-") for k in known)
                raise ConfigError(f"{where}: unknown key {name.replace('_', '-')!r}; keys: {keys}")
            if name == "test_files":
                value = tuple(v for v in (value.split(",") if isinstance(value, str) else value) if v)
            kw[name] = value
        return cls(**kw)


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A TOML file's tables; ConfigError naming the file when it is not valid TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from exc


def load_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The keys of a TOML config file (a top-level table, or its [federate] table)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such config file")
    data = read_toml(p)
    return dict(data.get("federate", data))


def _int(name: str, v: Any, low: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or int(v) != v or v < low:
        raise ConfigError(f"{name.replace('_', '-')} must be an integer >= {low}, got {v!r}")


def _check_robustness(cfg: FederatedConfig) -> None:
    from ifl_hybrid.federated.faults import parse_faults

    _int("min_replies", cfg.min_replies, 0)
    if cfg.min_replies > cfg.clients_per_round:
        raise ConfigError(f"min-replies ({cfg.min_replies}) is larger than clients-per-round "
                          f"({cfg.clients_per_round})")
    for name in ("max_update_norm", "cube_min_volume", "dp_clip", "dp_noise"):
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{name.replace('_', '-')} must be a number >= 0, got {v!r}")
    m = cfg.max_weight
    if isinstance(m, bool) or not isinstance(m, int | float) or not (m in (-1, 0) or 1 <= m < math.inf):
        raise ConfigError(f"max-weight must be -1 (default), 0 (no cap) or >= 1 (times the equal share), got {m!r}")
    check_robust(cfg.robust)
    if not (isinstance(cfg.trim, int | float) and 0 <= cfg.trim < 0.5):
        raise ConfigError(f"trim must be in [0, 0.5), got {cfg.trim!r}")
    if cfg.dp_noise > 0 and cfg.dp_clip <= 0:
        raise ConfigError("dp-noise needs dp-clip > 0 (the noise is calibrated to the clipping norm)")
    if cfg.dp_noise > 0 and cfg.robust != "none":
        raise ConfigError(f"dp-noise is calibrated for the weighted average; it cannot be used with robust "
                          f"{cfg.robust!r}")
    parse_faults(cfg.faults)


def validate(cfg: FederatedConfig):  # type: ignore[no-untyped-def]
    """Check every setting before anything starts; returns the pool (None in deployment)."""
    from ifl_hybrid.data.windows import WindowConfig
    from ifl_hybrid.federated.local import load_arm_cached
    from ifl_hybrid.federated.local import robot_spec as _robot
    from ifl_hybrid.models.hybrid import ModelConfig
    from ifl_hybrid.training import TrainConfig

    check_strategy(cfg.strategy)
    if cfg.strategy != cfg.strategy.lower():
        raise ConfigError(f"strategy must be lower case, got {cfg.strategy!r}")
    if cfg.pool not in POOL_NAMES:
        raise ConfigError(f"unknown pool {cfg.pool!r}; pools: {', '.join(POOL_NAMES)}")
    for name, low in (("rounds", 1), ("local_epochs", 1), ("clients_per_round", 1), ("eval_every", 1),
                      ("online_segments", 1), ("threads", 1), ("seed", 0), ("ray_cpus", 0),
                      ("expected_clients", 0)):
        _int(name, getattr(cfg, name), low)
    if not (isinstance(cfg.mu, int | float) and math.isfinite(cfg.mu) and cfg.mu >= 0):
        raise ConfigError(f"mu must be >= 0, got {cfg.mu!r}")
    if not 0 < cfg.cube_low <= cfg.cube_high:
        raise ConfigError(f"cube range must satisfy 0 < cube-low <= cube-high, got {cfg.cube_low}, {cfg.cube_high}")
    if not (cfg.client_cpus > 0 and cfg.round_timeout > 0 and cfg.poll_interval > 0):
        raise ConfigError("client-cpus, round-timeout and poll-interval must be > 0")
    if not cfg.out:
        raise ConfigError("no run folder: give --out RUN")
    _check_robustness(cfg)
    ModelConfig(cfg.model, hidden=cfg.hidden, window=cfg.window, prior_feature=cfg.prior_feature, spring=cfg.spring)
    WindowConfig(cfg.window, cfg.stride, cfg.rate, cfg.val_fraction)
    TrainConfig(cfg.local_epochs, cfg.lr, cfg.batch_size, 0, cfg.mu, cfg.device, cfg.threads)
    load_arm_cached(_robot({"robot": cfg.robot, "side": cfg.side}))
    for f in cfg.test_files:
        if not Path(f).is_file():
            raise DataFormatError(f"{f}: test file not found")
    if not cfg.data_dir:
        if not cfg.expected_clients or not cfg.test_files:
            raise ConfigError("without data-dir (deployment) give expected-clients and test-files")
        n = cfg.expected_clients
        pool = None
    else:
        pool = build_pool(cfg.pool, cfg.data_dir)
        n = len(pool)
        if not pool.test_files and not cfg.test_files:
            raise ConfigError(f"{cfg.data_dir}: pool {cfg.pool!r} has no test files: add a {FLEET_TEST}/ subfolder "
                              f"with them or give --test-files FILES")
        if cfg.expected_clients and cfg.expected_clients != n:
            raise ConfigError(f"expected-clients is {cfg.expected_clients} but pool {cfg.pool!r} has {n} clients")
    if cfg.clients_per_round > n:
        raise ConfigError(f"clients-per-round ({cfg.clients_per_round}) is larger than pool {cfg.pool!r} "
                          f"({n} clients)")
    return pool


def prepare_run_dir(cfg: FederatedConfig, resume: bool, force: bool = False) -> None:
    """Refuse to start a new run over an old one (unless ``force``), and write RUN/config.json."""
    out = Path(cfg.out)
    if not resume and (out / STATE_FILE).exists() and not force:
        raise ConfigError(f"{out} already holds a federated run: --resume {out} continues it, --force replaces it")
    if not resume and force and out.exists():
        for name in (STATE_FILE, "metrics.csv", "summary.json"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "config.json", {"config": cfg.to_dict(), "resumed": resume,
                                            "provenance": run_metadata()})


def resume_config(run: str | os.PathLike[str], overrides: dict[str, Any]) -> FederatedConfig:
    """RUN's own config with the run settings of ``overrides`` (others must be unchanged)."""
    path = Path(run) / "config.json"
    if not path.is_file():
        raise ConfigError(f"{path}: not a federated run folder (no config.json)")
    saved = json.loads(path.read_text())["config"]
    cfg = FederatedConfig.from_mapping(saved, str(path))
    changed = {k: v for k, v in overrides.items() if k not in RUN_SETTINGS and getattr(cfg, k) != (
        tuple(v) if k == "test_files" else v)}
    if changed:
        raise ConfigError(f"--resume continues the run's own config; these would change its weights: "
                          f"{', '.join(k.replace('_', '-') for k in changed)}")
    return replace(cfg, **{k: v for k, v in overrides.items() if k in RUN_SETTINGS}, out=str(run))


ACTOR_RESTARTS, TASK_RETRIES = -1, 1
"""Ray restarts a client actor whose process died (without limit) and retries a message once. Flower's
actor pool keeps a dead actor and hands it later messages, which then all fail (measured: after one
crash, every later message to that actor, half of each round on 2 actors); messages sent while it
restarts fail too unless retried. Flower passes ``client_resources`` on to Ray's ``actor.options``,
so ``max_restarts`` and ``max_task_retries`` there make a died client fail only its own reply."""


def backend_config(cfg: FederatedConfig) -> dict[str, Any]:
    """Ray settings: CPUs per client actor (restarted when it dies) and for Ray, quiet unless verbose."""
    ray_cpus = int(cfg.ray_cpus or os.cpu_count() or 1)
    return {"client_resources": {"num_cpus": min(float(cfg.client_cpus), ray_cpus), "num_gpus": 0.0,
                                 "max_restarts": ACTOR_RESTARTS, "max_task_retries": TASK_RETRIES},
            "init_args": {"num_cpus": ray_cpus, "include_dashboard": False,
                          "logging_level": "INFO" if cfg.verbose else "ERROR", "log_to_driver": bool(cfg.verbose)}}


def run_federated(cfg: FederatedConfig, resume: bool = False, force: bool = False) -> dict[str, Any]:
    """Validate, run on the simulation engine, check the run completed; returns RUN/summary.json."""
    result = run_federated_batch([(cfg, resume)], force=force)[0]
    if isinstance(result, Exception):
        raise result
    return result


def run_federated_batch(runs: list[tuple[FederatedConfig, bool]], force: bool = False
                        ) -> list[dict[str, Any] | IflHybridError]:
    """Several runs over the same pool, one after the other in one simulation (one Ray start).

    ``runs``: (config, resume) pairs; every config must name the same data folder, pool and
    Ray settings. Each run is validated and its folder prepared before Ray starts; a run that
    fails does not stop the ones after it (a single run's failure is re-raised by the
    simulation). Returns, per run, its summary or the error that stopped it.
    """
    os.environ.setdefault("FLWR_TELEMETRY_ENABLED", "0")
    os.environ.setdefault("FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION", "1")
    if not runs:
        return []
    first = runs[0][0]
    pool = None
    for cfg, resume in runs:
        pool = validate(cfg)
        if pool is None:
            raise ConfigError("simulation needs data-dir (the pool's dataset folder)")
        same = (cfg.data_dir, cfg.pool, backend_config(cfg)) == (first.data_dir, first.pool, backend_config(first))
        if not same:
            raise ConfigError(f"{cfg.out}: a batch of runs shares one data folder, pool and Ray settings")
        if resume:
            done = load_state(cfg.out).round
            if done >= cfg.rounds:
                raise ConfigError(f"{cfg.out} already ran {done} rounds; give --rounds > {done} to continue")
    for cfg, resume in runs:
        prepare_run_dir(cfg, resume, force)
    assert pool is not None
    started = time.time()
    from flwr.simulation import run_simulation

    from ifl_hybrid import native

    native.bigru()  # build the GRU kernels once here, not in every client process at the same time

    from ifl_hybrid.federated.client_app import app as client_app
    from ifl_hybrid.federated.server_app import make_server_app

    logging.getLogger("flwr").setLevel(logging.INFO if first.verbose else logging.ERROR)
    warnings.filterwarnings("ignore", message="Tip: In future versions of Ray", category=FutureWarning)
    failures: dict[int, IflHybridError] = {}
    run_simulation(server_app=make_server_app(runs, started=started, failures=failures), client_app=client_app,
                   num_supernodes=len(pool), backend_config=backend_config(first),  # type: ignore[arg-type]
                   verbose_logging=first.verbose)
    out: list[dict[str, Any] | IflHybridError] = []
    for i, (cfg, _) in enumerate(runs):
        try:
            summary = check_completed(cfg)
        except IflHybridError as exc:
            summary = None
            failures.setdefault(i, exc)
        out.append(failures[i] if i in failures else summary)  # type: ignore[arg-type]
    return out


def check_completed(cfg: FederatedConfig) -> dict[str, Any]:
    """Raise FederatedRunError unless RUN holds the last round's state, the model and the summary."""
    from ifl_hybrid.federated.coordinator import FederatedRunError

    out = Path(cfg.out)
    try:
        done = load_state(out).round
    except DataFormatError as exc:
        raise FederatedRunError(f"the Flower run did not complete a round ({exc})") from exc
    summary = out / "summary.json"
    if done != cfg.rounds or not (out / "model" / "model.pt").is_file() or not summary.is_file():
        raise FederatedRunError(f"the Flower run stopped after round {done} of {cfg.rounds} "
                                f"(see the log above; --resume {out} continues it)")
    return json.loads(summary.read_text())
