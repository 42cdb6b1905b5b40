"""Experiment tracking with MLflow (the optional extra ``[tracking]``): what every command logs through.

Off unless asked: ``--tracking-uri URI`` on ``train``, ``federate`` and ``study run`` (the flag
alone means ``DEFAULT_URI``, a SQLite store ``mlflow.db`` in the working directory), or the
``MLFLOW_TRACKING_URI`` environment variable; under ``flwr run`` the run config's top-level key
``tracking-uri`` (docs/experiment-log.md). A relative SQLite path is made absolute where
it is resolved, and a new experiment keeps its artifacts beside the database
(``mlartifacts/``), so threads and processes that start elsewhere write to the same store.

A ``Tracking`` (store, experiment, parent run) says where runs go; ``start_run`` opens one
``TrackedRun``, which every command logs through: ``log_config`` (the resolved RunConfig as
params, flattened dotted keys as ``config.flatten`` writes them), ``log_metrics`` (per epoch or
round, ``step`` = epoch or round), ``log_round`` (a federated round's row: every number, per
client weights/windows/update norms, rejections), ``log_artifacts`` and ``end``. With tracking
off, ``start_run`` returns a run that does nothing, so callers never branch.

Logging goes through ``MlflowClient`` with explicit run ids (no fluent "active run"): the
federated server logs from Flower's ServerApp thread, a study's children name their parent
with the ``mlflow.parentRunId`` tag. MLflow is imported when tracking is asked for; without
it, ConfigError names the extra to install (before any run starts).
"""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from types import TracebackType
from typing import Any

from ifl_hybrid.config import flatten
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.provenance import run_metadata

DEFAULT_URI = "sqlite:///mlflow.db"
"""The store when tracking is on without a URI: SQLite in the working directory (``mlflow ui
--backend-store-uri sqlite:///mlflow.db`` to look)."""
ENV_URI = "MLFLOW_TRACKING_URI"
EXPERIMENT = "ifl-hybrid"
"""Experiment of every run unless ``MLFLOW_EXPERIMENT_NAME`` names another."""
RUN_ID_FILE = "mlflow_run_id"
"""RUN/mlflow_run_id: a federated run's MLflow run, continued by ``--resume``."""
_BATCH = 100  # MLflow's log_batch takes at most 100 params / 1000 metrics per call


@dataclass(frozen=True)
class Tracking:
    """Where runs go: the store ``uri``, the ``experiment`` name, (a study's children) the ``parent`` run
    id and the run's ``name`` (None: the command's own, the run folder's name)."""

    uri: str
    experiment: str = EXPERIMENT
    parent: str | None = None
    name: str | None = None


def add_tracking_flag(p: argparse.ArgumentParser) -> None:
    """``--tracking-uri [URI]`` on a command (alone: ``DEFAULT_URI``; absent: ``MLFLOW_TRACKING_URI`` or off)."""
    p.add_argument("--tracking-uri", nargs="?", const=DEFAULT_URI, default=None, metavar="URI",
                   help=f"log params, metrics and artifacts to MLflow (pip install 'ifl-hybrid[tracking]'); "
                   f"alone: {DEFAULT_URI}; default: ${ENV_URI}, else off")


def resolve(uri: str | None) -> Tracking | None:
    """The tracking of ``uri``, else of ``$MLFLOW_TRACKING_URI``, else None (off); a relative
    ``sqlite:///PATH`` is made absolute against the working directory."""
    uri = uri or os.environ.get(ENV_URI) or None
    if not uri:
        return None
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        path = uri[len("sqlite:///"):]
        if path and path != ":memory:":
            uri = "sqlite:///" + str(Path(path).resolve())
    _client_class(uri)  # no MLflow: say so now, before a run starts
    return Tracking(uri, os.environ.get("MLFLOW_EXPERIMENT_NAME") or EXPERIMENT)


def _client_class(uri: str) -> Any:
    try:
        from mlflow.tracking import MlflowClient
    except ImportError as exc:
        raise ConfigError(f"experiment tracking ({uri}) needs MLflow: pip install 'ifl-hybrid[tracking]' "
                          f"({exc})") from None
    return MlflowClient


def _client(uri: str) -> Any:
    return _client_class(uri)(tracking_uri=uri)


def _experiment_id(client: Any, tracking: Tracking) -> str:
    found = client.get_experiment_by_name(tracking.experiment)
    if found is not None:
        return str(found.experiment_id)
    where = None
    if tracking.uri.startswith("sqlite:////"):  # artifacts beside the database, not in whatever cwd
        where = (Path(tracking.uri[len("sqlite:///"):]).parent / "mlartifacts").as_uri()
    return str(client.create_experiment(tracking.experiment, artifact_location=where))


def metric_key(name: str) -> str:
    """``name`` in MLflow's metric-key alphabet (letters, digits, ``_ - . / space``); others -> ``_``."""
    return re.sub(r"[^A-Za-z0-9_\-./ ]", "_", name)


def _number(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, int | float) and math.isfinite(float(v)):
        return float(v)
    return None


def round_metrics(row: Mapping[str, Any]) -> dict[str, float]:
    """A federated round's row (``Coordinator.after_round``, metrics.csv's columns) as metrics.

    Every finite number is one metric under its column name (``round`` is the step, not a
    metric), so a column added to the rows is logged too; a list with one number per client
    (``weights``, ``windows``, ``update_norms``, ``segments``) one metric per client,
    ``COLUMN.CLIENT``; rejections: ``rejected`` (count), ``rejected.KIND`` (count per kind) and
    ``rejected.CLIENT`` (1 for each rejected client).
    """
    out: dict[str, float] = {}
    clients = [str(c) for c in row.get("clients") or []]
    for key, v in row.items():
        if key == "round":
            continue
        x = _number(v)
        if x is not None:
            out[metric_key(key)] = x
        elif isinstance(v, list | tuple) and key not in ("rejected", "rejected_kinds", "rejections", "clients"):
            nums = [_number(u) for u in v]
            if v and len(v) == len(clients) and all(n is not None for n in nums):
                out |= {metric_key(f"{key}.{c}"): float(n) for c, n in zip(clients, nums, strict=True)}  # type: ignore[arg-type]
    rejected = list(row.get("rejected") or [])
    if "rejected" in row:
        out["rejected"] = float(len(rejected))
    for item in row.get("rejected_kinds") or []:
        kind, _, n = str(item).partition("=")
        out[metric_key(f"rejected.{kind}")] = float(n)
    for item in rejected:
        out[metric_key(f"rejected.{str(item).rpartition(':')[0]}")] = 1.0
    return out


def report_metrics(report: Mapping[str, Any], prefix: str) -> dict[str, float]:
    """An error report's (``metrics.error_report``) numbers as ``PREFIX.KEY`` (per joint: ``PREFIX.KEY.JOINT``)."""
    out: dict[str, float] = {}
    for key, v in report.items():
        x = _number(v)
        if x is not None:
            out[metric_key(f"{prefix}.{key}")] = x
        elif isinstance(v, Mapping):
            out |= {metric_key(f"{prefix}.{key}.{j}"): float(n) for j, u in v.items() if (n := _number(u)) is not None}
    return out


def _param(v: Any) -> str:
    text = ",".join(str(x) for x in v) if isinstance(v, list | tuple) else str(v)
    return text if len(text) <= 6000 else text[:5997] + "..."  # MLflow's limit on a param's value


class TrackedRun:
    """One MLflow run (or, ``client`` None, tracking off: every method does nothing).

    Use as a context manager (``with start_run(...) as run:``): it ends FINISHED, or FAILED when
    an exception leaves the block.
    """

    def __init__(self, client: Any = None, run_id: str | None = None, tracking: Tracking | None = None) -> None:
        self.client, self.run_id, self.tracking = client, run_id, tracking

    @property
    def active(self) -> bool:
        """Whether anything is logged."""
        return self.client is not None

    def child(self, name: str) -> Tracking | None:
        """Where this run's child run ``name`` goes (a study's variant x seed runs); None when tracking is off."""
        return replace(self.tracking, parent=self.run_id, name=name) if self.tracking is not None else None

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Params (values as strings; lists comma-joined)."""
        if not self.active or not params:
            return
        from mlflow.entities import Param

        items = [Param(k, _param(v)) for k, v in params.items()]
        for i in range(0, len(items), _BATCH):
            self.client.log_batch(self.run_id, params=items[i:i + _BATCH])

    def log_config(self, config: Any) -> None:
        """A RunConfig (or its ``to_dict()``) as params with dotted keys (``train.batch-size``)."""
        nested: dict[str, Any] = dict(config) if isinstance(config, Mapping) else config.to_dict()
        self.log_params(flatten(nested))

    def log_metrics(self, metrics: Mapping[str, float | None], step: int | None = None) -> None:
        """Metrics at ``step`` (epoch or round); None and non-finite values are left out."""
        if not self.active:
            return
        import time

        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        items = [Metric(metric_key(k), float(v), now, int(step or 0)) for k, v in metrics.items()
                 if v is not None and math.isfinite(float(v))]
        for i in range(0, len(items), 1000):
            self.client.log_batch(self.run_id, metrics=items[i:i + 1000])

    def log_round(self, row: Mapping[str, Any]) -> None:
        """A federated round's row (``round_metrics``) at step = its round."""
        self.log_metrics(round_metrics(row), step=int(row["round"]))

    def log_epoch(self, record: Mapping[str, float]) -> None:
        """One ``train_local`` epoch record (``train_loss``, ``val_mean_mae``) at step = its epoch."""
        self.log_metrics({k: v for k, v in record.items() if k != "epoch"}, step=int(record["epoch"]))

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        """Tags (values as strings; None left out)."""
        if self.active:
            from mlflow.entities import RunTag

            items = [RunTag(k, str(v)) for k, v in tags.items() if v is not None]
            for i in range(0, len(items), _BATCH):
                self.client.log_batch(self.run_id, tags=items[i:i + _BATCH])

    def log_artifacts(self, paths: Iterable[str | os.PathLike[str]], under: str | None = None) -> None:
        """Files as artifacts in the folder ``under`` (None: the top), a folder's whole content in
        ``under`` (None: a folder of its name); missing paths are skipped."""
        if not self.active:
            return
        for p in map(Path, paths):
            if p.is_dir():
                self.client.log_artifacts(self.run_id, str(p), under or p.name)
            elif p.is_file():
                self.client.log_artifact(self.run_id, str(p), under)

    def end(self, status: str = "FINISHED") -> None:
        """Mark the run ``FINISHED`` (or ``FAILED``, ``KILLED``)."""
        if self.active:
            self.client.set_terminated(self.run_id, status)

    def __enter__(self) -> TrackedRun:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.end("FINISHED" if kind is None else "KILLED" if issubclass(kind, KeyboardInterrupt) else "FAILED")


def provenance_tags() -> dict[str, Any]:
    """``run_metadata()`` as tags (``ifl_hybrid.version``, ``ifl_hybrid.git_commit``, ...), the commit
    also as MLflow's own ``mlflow.source.git.commit``."""
    meta = run_metadata()
    tags = {f"ifl_hybrid.{k}": v for k, v in meta.items() if k not in ("package", "created")}
    commit = meta.get("git_commit")
    if commit:
        tags["mlflow.source.git.commit"] = str(commit).removesuffix("+dirty")
    return tags


def start_run(tracking: Tracking | None, name: str, *, kind: str, config: Any = None,
              tags: Mapping[str, Any] | None = None, run_id: str | None = None) -> TrackedRun:
    """Open a run named ``tracking.name`` or ``name`` (tag ``ifl_hybrid.kind``: train | federate | study |
    ...) with ``config``'s params and the provenance tags, as a child of ``tracking.parent`` when set;
    ``run_id``: continue that run instead (its params are kept). ``tracking`` None: a run that logs nothing."""
    if tracking is None:
        return TrackedRun()
    client = _client(tracking.uri)
    try:
        if run_id:
            client.update_run(run_id, status="RUNNING")
            run = TrackedRun(client, run_id, tracking)
        else:
            name = tracking.name or name
            all_tags = {"mlflow.runName": name, "ifl_hybrid.kind": kind}
            if tracking.parent:
                all_tags["mlflow.parentRunId"] = tracking.parent
            info = client.create_run(_experiment_id(client, tracking), run_name=name, tags=all_tags).info
            run = TrackedRun(client, info.run_id, tracking)
            if config is not None:
                run.log_config(config)
        run.set_tags(provenance_tags() | dict(tags or {}))
    except Exception as exc:  # MlflowException, a store that cannot be opened: name the flag
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"--tracking-uri {tracking.uri}: {type(exc).__name__}: {exc}") from exc
    return run
