"""Flower ClientApp: translates messages to and from ``local.train_round``.

- ``query``: replies which client this node is (``{"client": {"name", "index", "pieces"}}``);
- ``query.identify`` (round 0 of an identified prior): the least-squares statistics of the
  client's data (ArrayRecords ``stats.0``, ``stats.1``, ...: A^T A, A^T b, b^T b, one in all or,
  when the fit chooses on leave-one-file-out folds, one per file; ConfigRecord ``identify``: the
  JSON list of their meta), never the data themselves; when the task carries a fit (a robust pass of
  ``prior.huber-passes``), the same statistics with every sample reweighted around that fit;
- ``query.stage`` (round 0 of a hybrid's linear stage, after the prior's): the stage's statistics of
  the client's training windows (ArrayRecord ``stage``: Phi^T Phi, Phi^T r, r^T r, count; see
  models/linear_stage.py);
- ``train``: the global weights (ArrayRecord ``arrays``) and the round's task (JSON in the
  ConfigRecord ``config``) in; the trained weights (ArrayRecord ``arrays``), a MetricRecord
  ``metrics`` (``num-examples`` = training windows, train loss, seconds, wall-clock start and
  end) and the cube (ConfigRecord ``cube``: ``lo``, ``hi`` (m), ``name``, ``index``) out. With
  ``optimizer-state = "persistent"`` the client keeps its Adam state (moments, step count) in the
  node's ``context.state`` (ArrayRecord ``adam:<run>``, which Flower keeps between the node's
  messages) and starts its next round from it; entries of other runs are dropped. With
  ``drift-correction = "scaffold"`` the message also carries ``control`` (ArrayRecord: c - c_i, the
  correction of its gradients; absent in its first round) and the reply its control variate c_i
  (``control``: its loss's mean gradient over the round); the server keeps each client's c_i, so the
  client keeps nothing between rounds.

- ``query.describe`` (a secure round's first step): the round's training windows and cube, no training;
- ``train`` under secure aggregation (SecAgg+'s collect stage, the task carrying every client's weight):
  the client checks its weight, trains, checks its update and sends its weight times its update as the
  limbs the mod masks, its metrics in clear (secure_training.py);

- ``evaluate`` (every ``val-every`` rounds, every client): the global arrays and the run's task in;
  the global model's mean MAE on the client's validation block (MetricRecord ``metrics``: ``val-mae``
  N m, ``val-windows``) out.

Which client a node is: in simulation, member ``partition-id`` of the pool the server
names; in a deployment, the robot whose data folder is the node config's ``data-dir``
(``flower-supernode --node-config 'data-dir="/data/robot1"'``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from typing import Any

import numpy as np
from flwr.app import ConfigRecord, Context, Message, MessageType, MetricRecord, RecordDict
from flwr.client.mod import secaggplus_mod
from flwr.clientapp import ClientApp
from flwr.clientapp.typing import ClientAppCallable
from flwr.common.secure_aggregation.secaggplus_constants import RECORD_KEY_CONFIGS, RECORD_KEY_STATE, Key, Stage

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.local import (
    LocalResult,
    LocalTask,
    client_stage_statistics,
    client_statistics,
    describe_round,
    faults_allowed,
    resolve_client,
    train_round,
    validate_global,
)
from ifl_hybrid.federated.records import CONTROL_KEY, from_arrayrecord, to_arrayrecord
from ifl_hybrid.federated.secure_aggregation import secure_reply
from ifl_hybrid.federated.secure_training import check_secure_weights, weighted_update
from ifl_hybrid.federated.strategies import weight_cap
from ifl_hybrid.federated.validation import check_arrays

SECURE_GUARD = "ifl.secure-guard"
"""The ConfigRecord of ``context.state`` where a client keeps, per run, the group it answered statistics in
and the requests it answered (``guard_statistics_request``)."""


def secure_stages(msg: Message, context: Context, call_next: ClientAppCallable) -> Message:
    """SecAgg+'s messages (``train``-typed, carrying its stage record) to Flower's mod, unchanged (which calls
    the app in its collect stage); every other message straight to the app. At the share-keys stage it notes
    the group the server put this client in (its neighbours' ids), for ``guard_statistics_request``."""
    if msg.metadata.message_type == MessageType.TRAIN and RECORD_KEY_CONFIGS in msg.content.config_records:
        configs = msg.content.config_records[RECORD_KEY_CONFIGS]
        if configs.get(Key.STAGE) == Stage.SHARE_KEYS:
            guard = context.state.config_records.setdefault(SECURE_GUARD, ConfigRecord())
            guard["group"] = json.dumps(sorted(int(k) for k in configs if k != Key.STAGE))
        return secaggplus_mod(msg, context, call_next)
    return call_next(msg, context)


def guard_statistics_request(task: LocalTask, context: Context) -> None:
    """Refuse (ConfigError) a secure statistics request that could single this client out: one in another
    group than its first of the run (the difference of two sums over groups that differ by one client is that
    client's statistics), or the same request twice (each robust pass asks for other weights, so a repeat has
    no reason). Kept in the node's ``context.state``, which Flower keeps between its messages."""
    guard = context.state.config_records.setdefault(SECURE_GUARD, ConfigRecord())
    group = str(guard.get("group", "[]"))
    first = f"group:{task.run}"
    before = str(guard[first]) if first in guard else group
    guard[first] = before
    if before != group:
        raise ConfigError(f"refused: the server asked for {task.secure_query} statistics in group {group}, "
                          f"after group {before} in this run; sums over groups that differ single a robot out")
    digest = hashlib.sha256(json.dumps(asdict(task), sort_keys=True).encode()).hexdigest()
    answered = json.loads(str(guard.get(f"answered:{task.run}", "[]")))
    if digest in answered:
        raise ConfigError(f"refused: the server asked twice for the same {task.secure_query} statistics")
    guard[f"answered:{task.run}"] = json.dumps([*answered, digest])


app = ClientApp(mods=[secure_stages])
ADAM_PREFIX = "adam:"
"""Key prefix of a persistent client's Adam state in ``context.state`` (then the run's folder)."""


def _task(msg: Message) -> LocalTask:
    return LocalTask.from_dict(json.loads(str(msg.content["config"]["task"])))


def _who(context: Context, task: LocalTask) -> tuple[Any, int]:
    return resolve_client(dict(context.node_config), task.pool, task.data_dir)


@app.query()
def query(msg: Message, context: Context) -> Message:
    """Who this client is: its name, its index in the pool and its number of pieces."""
    spec, index = _who(context, _task(msg))
    content = RecordDict({"client": ConfigRecord({"name": spec.name, "index": index, "pieces": len(spec.pieces)})})
    return Message(content, reply_to=msg)


@app.query("identify")
def identify(msg: Message, context: Context) -> Message:
    """Round 0 of an identified prior: the least-squares statistics of this client's data, once."""
    task = _task(msg)
    spec, _ = _who(context, task)
    stats = client_statistics(task, spec)  # one, or one per file when the fit chooses on folds
    content = RecordDict({f"stats.{i}": to_arrayrecord(s.to_arrays()) for i, s in enumerate(stats)})
    content["identify"] = ConfigRecord({"meta": json.dumps([s.to_meta() for s in stats]), "name": spec.name})
    return Message(content, reply_to=msg)


@app.query("stage")
def stage(msg: Message, context: Context) -> Message:
    """Round 0 of a hybrid's linear stage: the stage's statistics of this client's training windows, once."""
    task = _task(msg)
    spec, _ = _who(context, task)
    stats = client_stage_statistics(task, spec)
    content = RecordDict({"stage": to_arrayrecord(stats.to_arrays())})
    return Message(content, reply_to=msg)


@app.query("describe")
def describe(msg: Message, context: Context) -> Message:
    """A secure round's first step: this client's training windows and cube for the round's task, no training
    (the server computes the round's weights from them)."""
    task = _task(msg)
    spec, index = _who(context, task)
    windows, cube = describe_round(task, spec)
    return Message(RecordDict({"metrics": MetricRecord({"num-examples": int(windows)}),
                               "cube": _cube_record(cube, spec.name, index)}), reply_to=msg)


def _cube_record(cube: np.ndarray, name: str, index: int) -> ConfigRecord:
    return ConfigRecord({"lo": [float(x) for x in cube[0]], "hi": [float(x) for x in cube[1]], "name": name,
                         "index": index})


def _through_secure_aggregation(msg: Message, context: Context) -> int:
    """The clients in the secure sum this message's reply joins (SecAgg+'s sample number, from the mod's
    state); ConfigError unless the message came through the mod's collect stage (a server that asked for
    a secure reply in a plain message would read it unmasked)."""
    state = context.state.config_records.get(RECORD_KEY_STATE)  # the SecAgg+ mod's protocol state
    if RECORD_KEY_CONFIGS not in msg.content.config_records or state is None or "sample_num" not in state:
        raise ConfigError("refused: the server asked for a secure reply outside SecAgg+'s collect stage "
                          "(it would travel unmasked)")
    return int(state["sample_num"])  # type: ignore[arg-type]


def _secure_update(task: LocalTask, spec: Any, res: LocalResult, global_arrays: dict[str, np.ndarray],
                   weight: float, clients: int) -> RecordDict:
    """A secure round's reply: this client's weight times its update as the limbs the mod masks, after the
    checks the server would have made of a plain reply (refused, ConfigError, when one fails); its round
    metrics in clear."""
    fed = task.fed
    found = check_arrays(res.arrays, global_arrays, fed.max_update_norm)
    if found:
        raise ConfigError(f"{spec.name}: refused to send its update (its own check, {found[0]}: {found[1]})")
    content = secure_reply(weighted_update(res.arrays, global_arrays, weight, res.fixed), clients)
    content["metrics"] = MetricRecord({"num-examples": int(res.windows), **res.metrics})
    return content


def _secure_statistics(task: LocalTask, context: Context) -> RecordDict:
    """Round 0 under secure aggregation (SecAgg+'s collect stage): this client's statistics as the limbs the
    mod masks (the identification's summed over its files, with the sample count; the linear stage's),
    their meta in clear (``identify``: kind, arm, columns; never the file names)."""
    spec, _ = _who(context, task)
    guard_statistics_request(task, context)
    if task.secure_query == "identify":
        parts = client_statistics(task, spec)
        stats = sum(parts[1:], parts[0])
        meta = {**stats.to_meta(), "files": [], "samples": 0}
        content = secure_reply({**stats.to_arrays(), "samples": np.array([float(stats.samples)])})
        content["identify"] = ConfigRecord({"meta": json.dumps(meta)})
        return content
    if task.secure_query == "stage":
        return secure_reply(client_stage_statistics(task, spec).to_arrays())
    raise ConfigError(f"{spec.name}: unknown secure query {task.secure_query!r} (identify, stage)")


@app.train()
def train(msg: Message, context: Context) -> Message:
    """One round of local training from the global arrays; replies with the weights, metrics and cube.
    Under secure aggregation, round 0's statistics instead (``task.secure_query``)."""
    task = _task(msg)
    secure_reply_asked = bool(task.secure_query) or task.secure_weights is not None
    clients = _through_secure_aggregation(msg, context) if secure_reply_asked else 0
    if task.secure_query:
        return Message(_secure_statistics(task, context), reply_to=msg)
    spec, index = _who(context, task)
    arrays = from_arrayrecord(msg.content.array_records["arrays"])
    secure: tuple[float, int] | None = None
    if task.secure_weights is not None:  # checked before training: a refused weight costs no training
        fed = task.fed
        secure = (check_secure_weights(spec.name, task.secure_weights, clients, fed.secure_min_weight,
                                       weight_cap(fed.strategy, fed.max_weight)), clients)
    key = f"{ADAM_PREFIX}{task.run}"
    keep = task.optimizer_state == "persistent"
    kept = context.state.array_records.get(key) if keep else None
    correction = None
    if task.fed.drift_correction == "scaffold":  # c - c_i from the server; none yet in the first round
        records = msg.content.array_records
        correction = from_arrayrecord(records[CONTROL_KEY]) if CONTROL_KEY in records else {}
    res = train_round(task, spec, arrays, allow_faults=faults_allowed(dict(context.node_config)),
                      optimizer_state=from_arrayrecord(kept) if kept is not None else None, correction=correction)
    for old in [k for k in context.state if k.startswith(ADAM_PREFIX)]:
        del context.state[old]
    if keep and res.optimizer_state:
        context.state[key] = to_arrayrecord(res.optimizer_state)
    if secure is not None:
        return Message(_secure_update(task, spec, res, arrays, *secure), reply_to=msg)
    content = RecordDict({
        "arrays": to_arrayrecord(res.arrays),
        "metrics": MetricRecord({"num-examples": int(res.windows), **res.metrics}),
        "cube": _cube_record(res.cube, spec.name, index),
    })
    if res.control is not None:
        content[CONTROL_KEY] = to_arrayrecord(res.control)
    return Message(content, reply_to=msg)


@app.evaluate()
def evaluate(msg: Message, context: Context) -> Message:
    """The global model's MAE on this client's validation block (never the test files)."""
    task = _task(msg)
    spec, _ = _who(context, task)
    arrays = from_arrayrecord(msg.content.array_records["arrays"])
    mae, n = validate_global(task, spec, arrays)
    return Message(RecordDict({"metrics": MetricRecord({"val-mae": mae, "val-windows": n})}), reply_to=msg)
