"""Federated runs: validation (before Ray starts), run and resume on Flower's simulation.

A run's settings are one nested ``config.RunConfig`` with a ``[federation]`` table; each can
come from a TOML file (``--config FILE.toml``: ``[train] epochs = 5``, ``[federation] rounds =
30``), from ``[tool.flwr.app.config]`` / ``--run-config`` under ``flwr run`` (dotted keys,
``train.epochs=5``), or from flags; flags win over the file, the file over the defaults.
``run_federated(cfg)``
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
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from ifl_hybrid.config import RunConfig, nest
from ifl_hybrid.config.federation import RUN_SETTINGS
from ifl_hybrid.errors import ConfigError, DataFormatError, IflHybridError
from ifl_hybrid.experiment_log import Tracking
from ifl_hybrid.federated.preflight import prepare_run_dir, validate
from ifl_hybrid.federated.state import load_state


def federated_config(**flat: Any) -> RunConfig:
    """A federated RunConfig from flat keyword arguments (the flags' names: ``pool="all", rounds=3,
    local_epochs=1``) or tables (``train={"epochs": 1}``); for scripts and tests."""
    return RunConfig.from_mapping(flat, "arguments", federated=True, legacy="accept")


def resume_config(run: str | os.PathLike[str], overrides: dict[str, Any]) -> RunConfig:
    """RUN's own config with the run settings of ``overrides`` (any accepted form; others must be unchanged)."""
    path = Path(run) / "config.json"
    if not path.is_file():
        raise ConfigError(f"{path}: not a federated run folder (no config.json)")
    saved = json.loads(path.read_text())["config"]
    cfg = RunConfig.from_mapping(saved, str(path), federated=True)
    over = nest(overrides, "flags", legacy="accept")
    current = cfg.to_dict()
    changed = [f"{t}.{k}".replace("_", "-") for t, sub in over.items() for k, v in sub.items()
               if not (t == "federation" and k in RUN_SETTINGS) and _norm(current.get(t, {}).get(k)) != _norm(v)]
    if changed:
        raise ConfigError(f"--resume continues the run's own config; these would change its weights: "
                          f"{', '.join(changed)}")
    run_over = {k: v for k, v in over.get("federation", {}).items() if k in RUN_SETTINGS} | {"out": str(run)}
    return cfg.with_tables(federation=run_over)


def _norm(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


ACTOR_RESTARTS, TASK_RETRIES = -1, 1
"""Ray restarts a client actor whose process died (without limit) and retries a message once. Flower's
actor pool keeps a dead actor and hands it later messages, which then all fail (measured: after one
crash, every later message to that actor, half of each round on 2 actors); messages sent while it
restarts fail too unless retried. Flower passes ``client_resources`` on to Ray's ``actor.options``,
so ``max_restarts`` and ``max_task_retries`` there make a died client fail only its own reply."""


def backend_config(cfg: RunConfig) -> dict[str, Any]:
    """Ray settings: CPUs per client actor (restarted when it dies) and for Ray, quiet unless verbose.

    With ``ray-address`` the simulation joins that running cluster (``ray start --head`` on one
    machine, ``ray start --address HEAD:PORT`` on the others) instead of starting Ray here: the
    cluster's machines run the client actors, ``ray-cpus`` is not used (the cluster says what it
    has) and each actor still takes ``client-cpus``. The dataset folder must be at the same path on
    every machine (the clients read it there)."""
    fed = cfg.fed
    ray_cpus = int(fed.ray_cpus or os.cpu_count() or 1)
    quiet = {"include_dashboard": False, "logging_level": "INFO" if fed.verbose else "ERROR",
             "log_to_driver": bool(fed.verbose)}
    init = {"address": fed.ray_address} | quiet if fed.ray_address else {"num_cpus": ray_cpus} | quiet
    cpus = float(fed.client_cpus) if fed.ray_address else min(float(fed.client_cpus), ray_cpus)
    return {"client_resources": {"num_cpus": cpus, "num_gpus": 0.0,
                                 "max_restarts": ACTOR_RESTARTS, "max_task_retries": TASK_RETRIES},
            "init_args": init}


def run_federated(cfg: RunConfig, resume: bool = False, force: bool = False,
                  tracking: Tracking | None = None) -> dict[str, Any]:
    """Validate, run on the simulation engine, check the run completed; returns RUN/summary.json.
    ``tracking``: log the run to MLflow (``ifl_hybrid.experiment_log``)."""
    result = run_federated_batch([(cfg, resume)], force=force, tracking=[tracking])[0]
    if isinstance(result, Exception):
        raise result
    return result


def run_federated_batch(runs: list[tuple[RunConfig, bool]], force: bool = False,
                        tracking: list[Tracking | None] | None = None) -> list[dict[str, Any] | IflHybridError]:
    """Several runs over the same pool, one after the other in one simulation (one Ray start).

    ``runs``: (config, resume) pairs; every config must name the same data folder, pool and
    Ray settings. Each run is validated and its folder prepared before Ray starts; a run that
    fails does not stop the ones after it (a single run's failure is re-raised by the
    simulation). ``tracking``: per run, where its MLflow run goes (None: not tracked). Returns, per
    run, its summary or the error that stopped it.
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
        same = ((cfg.fed.data_dir, cfg.fed.pool, backend_config(cfg))
                == (first.fed.data_dir, first.fed.pool, backend_config(first)))
        if not same:
            raise ConfigError(f"{cfg.fed.out}: a batch of runs shares one data folder, pool and Ray settings")
        if resume:
            done = load_state(cfg.fed.out).round
            if done >= cfg.fed.rounds:
                raise ConfigError(f"{cfg.fed.out} already ran {done} rounds; give --rounds > {done} to continue")
    for cfg, resume in runs:
        prepare_run_dir(cfg, resume, force)
    assert pool is not None
    started = time.time()
    from flwr.simulation import run_simulation

    from ifl_hybrid import native

    native.bigru()  # build the GRU kernels once here, not in every client process at the same time

    from ifl_hybrid.federated.client_app import app as client_app
    from ifl_hybrid.federated.server_app import make_server_app

    logging.getLogger("flwr").setLevel(logging.INFO if first.fed.verbose else logging.ERROR)
    from flwr.common.logger import update_console_handler

    from ifl_hybrid.federated.quiet import filtered_stderr

    update_console_handler(colored=sys.stderr.isatty())  # no raw colour codes in a log file
    warnings.filterwarnings("ignore", message="Tip: In future versions of Ray", category=FutureWarning)
    failures: dict[int, IflHybridError] = {}
    with filtered_stderr(enabled=not first.fed.verbose):
        run_simulation(server_app=make_server_app(runs, started=started, failures=failures,
                                                       tracking=tracking), client_app=client_app,
                       num_supernodes=len(pool), backend_config=backend_config(first),
                       verbose_logging=first.fed.verbose)
        _wait_for_ray_shutdown()  # Flower's backend stops Ray in its own thread: its last lines still filtered
    out: list[dict[str, Any] | IflHybridError] = []
    for i, (cfg, _) in enumerate(runs):
        try:
            summary = check_completed(cfg)
        except IflHybridError as exc:
            summary = None
            failures.setdefault(i, exc)
        out.append(failures.get(i, summary))  # type: ignore[arg-type]
    return out


def _wait_for_ray_shutdown(timeout_s: float = 10.0) -> None:
    """Wait (at most ``timeout_s``) until Ray is shut down in this process, so that the actors' terminate
    lines it prints on the way out still pass the stderr filter."""
    import ray

    deadline = time.monotonic() + timeout_s
    while ray.is_initialized() and time.monotonic() < deadline:
        time.sleep(0.05)


def check_completed(cfg: RunConfig) -> dict[str, Any]:
    """Raise FederatedRunError unless RUN holds the last round's state, the model and the summary."""
    from ifl_hybrid.federated.coordinator import FederatedRunError

    out = Path(cfg.fed.out)
    try:
        done = load_state(out).round
    except DataFormatError as exc:
        raise FederatedRunError(f"the Flower run did not complete a round ({exc})") from exc
    summary = out / "summary.json"
    if done != cfg.fed.rounds or not (out / "model" / "model.pt").is_file() or not summary.is_file():
        raise FederatedRunError(f"the Flower run stopped after round {done} of {cfg.fed.rounds} "
                                f"(see the log above; --resume {out} continues it)")
    return json.loads(summary.read_text())
