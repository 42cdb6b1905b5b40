"""A federated run's preflight, shared by ``ifl-hybrid federate`` (runner.py) and ``flwr run`` (server_app.py):
every setting checked before anything starts, and the run folder prepared (RUN/config.json).

Its own module so that the runner (which starts the ServerApp) and the ServerApp (which, under
``flwr run``, sets its run up itself) both use it without importing each other.
"""

from __future__ import annotations

from pathlib import Path

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.config import RunConfig
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.federated.local import load_arm_cached
from ifl_hybrid.federated.pools import FLEET_TEST, build_pool
from ifl_hybrid.federated.state import STATE_FILE
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.training import resolve_device


def validate(cfg: RunConfig):
    """Check every setting before anything starts; returns the pool (None in deployment)."""
    fed = cfg.fed  # its own keys were checked when it was made (FederationConfig)
    if not fed.out:
        raise ConfigError("no run folder: give --out RUN (federation.out)")
    if cfg.train.epochs < 1:
        raise ConfigError(f"train.epochs (local epochs) must be an integer >= 1, got {cfg.train.epochs}")
    if cfg.train.threads is None:
        raise ConfigError("train.threads must be set for a federated run (torch CPU threads per client)")
    if cfg.train.device.startswith("cuda") and fed.client_trainer != "batched":
        raise ConfigError(f"train.device {cfg.train.device!r}: a simulation's client nodes (Ray actors) get no GPU; "
                          f"train on it with federation.client-trainer = batched (the server process trains "
                          f"each round's clients as one batched model)")
    resolve_device(cfg.train.device)  # a CUDA device that torch does not see is refused here
    load_arm_cached(cfg.robot)
    for f in fed.test_files:
        if not Path(f).is_file():
            raise DataFormatError(f"{f}: test file not found")
    if not fed.data_dir:
        if not fed.expected_clients or not fed.test_files:
            raise ConfigError("without data-dir (deployment) give expected-clients and test-files")
        n = fed.expected_clients
        pool = None
    else:
        pool = build_pool(fed.pool, fed.data_dir)
        n = len(pool)
        if not pool.test_files and not fed.test_files:
            raise ConfigError(f"{fed.data_dir}: pool {fed.pool!r} has no test files: add a {FLEET_TEST}/ subfolder "
                              f"with them or give --test-files FILES")
        if fed.expected_clients and fed.expected_clients != n:
            raise ConfigError(f"expected-clients is {fed.expected_clients} but pool {fed.pool!r} has {n} clients")
    if fed.clients_per_round > n:
        raise ConfigError(f"clients-per-round ({fed.clients_per_round}) is larger than pool {fed.pool!r} "
                          f"({n} clients)")
    return pool


def prepare_run_dir(cfg: RunConfig, resume: bool, force: bool = False) -> None:
    """Refuse to start a new run over an old one (unless ``force``), and write RUN/config.json."""
    out = Path(cfg.fed.out)
    if not resume and (out / STATE_FILE).exists() and not force:
        raise ConfigError(f"{out} already holds a federated run: --resume {out} continues it, --force replaces it")
    if not resume and force and out.exists():
        for name in (STATE_FILE, "metrics.csv", "summary.json", "server.log"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "config.json", {"config": cfg.to_dict(), "resumed": resume,
                                            "provenance": run_metadata()})
