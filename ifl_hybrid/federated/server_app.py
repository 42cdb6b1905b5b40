"""Flower ServerApp: translates between Flower messages and the plain ``Coordinator``.

One strategy class, ``IflStrategy``, a subclass of ``flwr.serverapp.strategy.FedAvg``
(so Flower's round loop, timeouts and failure handling stay in use), serves all four
strategies: it overrides the sampling (``configure_train``: the Coordinator's seeded
choice of clients, one message per client with its own task) and the aggregation
(``aggregate_train``: the replies as ``ClientUpdate``s -> ``Coordinator.aggregate``). A
failed reply (Flower's error reply: the client raised, or its process died), a missing one
(no reply within ``round-timeout``) or a malformed one is a ``Rejection`` of that client; the
Coordinator checks the others (``validation.py``), aggregates the valid ones or skips the
round, and records every rejection in the round's row (docs/robustness.md).

Before round 1 a query round asks every node which client it is (``client_app.query``),
so client sampling never depends on Flower's random node ids.

Every ``val-every`` rounds an evaluate round sends the new global weights to every client, which
replies with their MAE on its validation block (``client_app.evaluate``); their window-weighted mean
is the round's ``global_val_mae`` (metrics.csv).

With an identified prior, round 0 (``identify_prior``) asks every client once for the
least-squares statistics of its data and solves the summed problem on the server (with the
``[prior]`` table's ``weighting``, ``ridge-cv`` and ``guard``; the last two need one set of
statistics per file, the folds, which the clients then send); ``huber-passes`` asks again once per
robust pass, the task carrying the current fit.

``app`` (for ``flwr run .``) reads the run config (``[tool.flwr.app.config]``: the tables of
``config.RunConfig``, which Flower passes as dotted keys, plus ``resume = true``); ``make_server_app(cfg)``
builds the same app around a config for ``ifl-hybrid federate``.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterable
from dataclasses import asdict, replace
from logging import INFO
from typing import Any

import numpy as np
from flwr.app import ArrayRecord, ConfigRecord, Context, Message, MessageType, MetricRecord, RecordDict
from flwr.common import log
from flwr.serverapp import Grid, ServerApp
from flwr.serverapp.strategy import FedAvg

from ifl_hybrid.config.federation import SECURE_MIN_CLIENTS
from ifl_hybrid.errors import ConfigError, IflHybridError
from ifl_hybrid.experiment_log import Tracking
from ifl_hybrid.federated.coordinator import Coordinator, FederatedRunError
from ifl_hybrid.federated.local import LocalTask
from ifl_hybrid.federated.records import CONTROL_KEY, from_arrayrecord, to_arrayrecord
from ifl_hybrid.federated.strategies import ClientUpdate
from ifl_hybrid.federated.validation import Rejection

TASK_KEY = "task"
SIMULATED_NODES_WAIT_S = 10.0
"""A simulation whose SuperNode count stays below the pool's clients this long is refused (flwr run's default
federation has fewer SuperNodes than most pools)."""
START_UP_TIMEOUT_S = 120.0
"""The least time the first queries (client identification, round 0's statistics) wait for every node: a node's
first message starts its ClientApp (Ray actor, torch import, data preparation), which a round timeout set
for training rounds need not cover."""


def _reason(text: str) -> str:
    """The client's own message out of Flower's error reason (which may hold a whole traceback)."""
    found = re.findall(r"Message: (.+)", text)
    died = re.search(r"ray\.exceptions\.(\w*Actor\w*)", text)
    if died and not found:
        return f"the client's process died ({died.group(1)})"
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return (found[-1] if found else lines[-1] if lines else text).strip().rstrip("'>")


def _error_kind(reason: str) -> str:
    """``crash`` when the client's process died (the simulation's Ray actor), else ``error``."""
    return "crash" if re.search(r"ray\.exceptions\.\w*Actor", reason) else "error"


def _errors(replies: list[Message], names: dict[int, str] | None = None) -> list[str]:
    names = names or {}
    return [f"{names.get(m.metadata.src_node_id, f'node {m.metadata.src_node_id}')}: {_reason(m.error.reason or '')}"
            for m in replies if m.has_error()]


def split_replies(replies: list[Message]) -> tuple[list[Message], list[Message]]:
    """The replies with content and the failed ones (``has_error()``: the client raised, or its process
    died), the failures logged on Flower's logger as Flower's strategies log them. No consistency check
    across replies (Flower's raises for the whole round when one reply differs): ``aggregate_train``
    checks each reply on its own."""
    valid = [m for m in replies if not m.has_error()]
    failed = [m for m in replies if m.has_error()]
    if replies:
        log(INFO, "aggregate_train: Received %s results and %s failures", len(valid), len(failed))
    for m in failed:
        log(INFO, "\t> Received error in reply from node %d: %s", m.metadata.src_node_id, m.error.reason)
    return valid, failed


class IflStrategy(FedAvg):
    """FedAvg / FedProx / FedCube / FedCubeNQ: Flower's FedAvg with the Coordinator's sampling and aggregation.

    ``nodes``: node id of each client, in client order; ``offset``: rounds already done
    (resume), so Flower's round r is the run's round offset + r.
    """

    def __init__(self, coord: Coordinator, nodes: list[int | None], offset: int = 0) -> None:
        k = coord.fed.clients_per_round
        super().__init__(fraction_train=k / len(nodes), fraction_evaluate=0.0, min_train_nodes=k,
                         min_evaluate_nodes=0, min_available_nodes=sum(n is not None for n in nodes))
        self.coord, self.nodes, self.offset = coord, nodes, offset
        self._sent: dict[int, tuple[float, list[int]]] = {}
        self._here: dict[int, list[ClientUpdate]] = {}  # client-trainer batched: the round's updates
        self._adam: dict[int, dict[str, np.ndarray]] = {}  # ... and each client's Adam kept (persistent)
        self._secure: dict[int, tuple[Any, ...]] = {}  # secure rounds: what aggregate_train needs

    def configure_train(self, server_round: int, arrays: ArrayRecord, config: ConfigRecord,
                        grid: Grid) -> Iterable[Message]:
        """The round's training messages: one task per client the Coordinator samples."""
        r = self.offset + server_round
        plan = self.coord.plan(r)
        self._sent[r] = (time.perf_counter(), [i for i, _ in plan])
        if self.coord.fed.client_trainer == "batched":
            self._here[r] = self._train_here(plan, from_arrayrecord(arrays))
            return []
        if self.coord.fed.secure_aggregation:  # the whole round here: describe, then SecAgg+'s four stages
            self._secure[r] = self._secure_round(r, plan, arrays, grid)
            return []
        messages = []
        for i, task in plan:
            node = self.nodes[i]
            if node is None:  # absent since the resume: its rejection comes with the round's replies
                continue
            rec = ConfigRecord({TASK_KEY: json.dumps(asdict(task)), "server-round": r})
            content = RecordDict({self.arrayrecord_key: arrays, self.configrecord_key: rec})
            correction = self.coord.correction(self.coord.names[i])
            if correction:  # drift correction: this client's c - c_i
                content[CONTROL_KEY] = to_arrayrecord(correction)
            messages.append(Message(content, message_type=MessageType.TRAIN, dst_node_id=node))
        return messages

    def _train_here(self, plan: list[tuple[int, LocalTask]], arrays: dict[str, np.ndarray]) -> list[ClientUpdate]:
        """``client-trainer = "batched"`` (simulation): the round's sampled clients trained here, in the
        server's process, as one batched model (``local.train_round_batched``, on ``train.device``); each
        client's reply is what its own node would have sent (to float32 rounding). With
        ``optimizer-state = "persistent"`` each client's Adam is kept here between the rounds it is sampled."""
        from ifl_hybrid.federated.local import train_round_batched

        keep = self.coord.fed.optimizer_state == "persistent"
        specs = self.coord.pool.clients if self.coord.pool is not None else []
        jobs = [(task, specs[i], self._adam.get(i) if keep else None) for i, task in plan]
        results = train_round_batched(jobs, arrays, [self.coord.correction(self.coord.names[i]) for i, _ in plan])
        updates = []
        for (i, _), res in zip(plan, results, strict=True):
            if keep and res.optimizer_state:
                self._adam[i] = res.optimizer_state
            updates.append(ClientUpdate(self.coord.names[i], i, res.arrays, int(res.windows), res.cube,
                                        {"num-examples": int(res.windows), **res.metrics}, res.control))
        return updates

    def _rejections(self, sent: list[int], replies: list[Message], waited_s: float) -> list[Rejection]:
        """The sampled clients (positions ``sent``) whose reply failed (error, crash) or never came (timeout:
        ``waited_s`` is how long the round waited for it)."""
        _, failed = split_replies(replies)
        rejected = [Rejection(self.coord.names[self.nodes.index(m.metadata.src_node_id)],
                              _error_kind(m.error.reason or ""), _reason(m.error.reason or "")) for m in failed]
        got = {m.metadata.src_node_id for m in replies}
        limit = self.coord.fed.round_timeout
        why = (f"no reply within round-timeout {limit:g} s" if waited_s >= 0.99 * limit else
               f"no reply: Flower ended the round after {waited_s:.0f} s without it (round-timeout {limit:g} s; "
               "the node was unreachable)")
        absent = "absent: no node answered for it when the run resumed"
        return rejected + [Rejection(self.coord.names[i], "timeout", absent if self.nodes[i] is None else why)
                           for i in sent if self.nodes[i] is None or self.nodes[i] not in got]

    def _secure_round(self, r: int, plan: list[tuple[int, LocalTask]], arrays: ArrayRecord, grid: Grid
                      ) -> tuple[Any, ...]:
        """A round under secure aggregation (secure_training.py): the sampled clients describe their round
        (windows, cube), the server checks them and computes their weights, then SecAgg+ sums their
        pre-weighted updates. Returns (survivors, weights, sums or None, rejections) for ``aggregate_train``."""
        from ifl_hybrid.federated.secure_aggregation import SecureAggregationError, secure_sum

        coord, timeout = self.coord, self.coord.fed.round_timeout
        node = {i: n for i, _ in plan if (n := self.nodes[i]) is not None}
        tasks = dict(plan)
        msgs = [Message(RecordDict({"config": ConfigRecord({TASK_KEY: json.dumps(asdict(t))})}), dst_node_id=node[i],
                        message_type=f"{MessageType.QUERY}.describe") for i, t in plan if i in node]
        replies = list(grid.send_and_receive(msgs, timeout=timeout))
        rejected = self._rejections([i for i, _ in plan], replies, time.perf_counter() - self._sent[r][0])
        described = []
        by_node = {n: i for i, n in node.items()}
        for m in replies:
            if m.has_error():
                continue
            i = by_node[m.metadata.src_node_id]
            try:
                cube = m.content.config_records["cube"]
                windows = m.content.metric_records["metrics"]["num-examples"]
                described.append(ClientUpdate(coord.names[i], i, {}, windows,  # type: ignore[arg-type]
                                              np.array([cube["lo"], cube["hi"]], dtype=float)))
            except (KeyError, TypeError, ValueError) as exc:
                rejected.append(Rejection(coord.names[i], "format", f"malformed description ({exc})"))
        good, bad, weights = coord.secure_weights(described)
        rejected += bad
        if len(good) < SECURE_MIN_CLIENTS:
            rejected.append(Rejection("secure sum", "error", f"{len(good)} clients left for the secure sum, fewer than "
                                                        f"{SECURE_MIN_CLIENTS}: the round is skipped"))
            return [], {}, None, rejected
        contents = {}
        for u in good:
            task = replace(tasks[u.index], secure_weights=weights)
            contents[node[u.index]] = RecordDict({self.arrayrecord_key: arrays, "config": ConfigRecord(
                {TASK_KEY: json.dumps(asdict(task)), "server-round": r})})
        try:
            sums, record = secure_sum(lambda ms: grid.send_and_receive(ms, timeout=timeout), contents, group=str(r),
                                      rng=np.random.default_rng([int(coord.cfg.seed) & 0xFFFFFFFF, r]))
        except SecureAggregationError as exc:
            return [], weights, None, [*rejected, Rejection("secure sum", "error", str(exc))]
        survivors = []
        for u in good:
            n = node[u.index]
            if n not in record.clear:
                why = record.errors.get(n, "no reply within round-timeout")
                rejected.append(Rejection(u.name, _error_kind(why), "lost in the secure sum (its masks removed "
                                                                    f"with its neighbours' shares): {_reason(why)}"))
                continue
            metrics = record.clear[n].get("metrics", {})
            survivors.append(replace(u, metrics={**metrics}))
        return survivors, weights, sums, rejected

    def configure_evaluate(self, server_round: int, arrays: ArrayRecord, config: ConfigRecord,
                           grid: Grid) -> Iterable[Message]:
        """When the global validation is due (``Coordinator.validation_due``): the new global arrays and the
        run's task to every client (``client_app.evaluate``); else nothing."""
        if not self.coord.validation_due(self.offset + server_round):
            return []
        rec = ConfigRecord({TASK_KEY: json.dumps(asdict(self.coord.query_task()))})
        return [Message(RecordDict({self.arrayrecord_key: arrays, self.configrecord_key: rec}),
                        message_type=MessageType.EVALUATE, dst_node_id=n) for n in self.nodes if n is not None]

    def aggregate_evaluate(self, server_round: int, replies: Iterable[Message]) -> MetricRecord | None:
        """The clients' validation MAE, weighted by their validation windows, into the round's row."""
        valid, _ = split_replies(list(replies))
        per = []
        for m in valid:
            try:
                rec = m.content.metric_records["metrics"]
                per.append((float(rec["val-mae"]), int(rec["val-windows"])))  # type: ignore[arg-type]
            except (KeyError, TypeError, ValueError):
                continue
        mae = self.coord.record_validation(self.offset + server_round, per, len(self.nodes))
        return MetricRecord({"global-val-mae": mae}) if mae is not None else None

    def aggregate_train(self, server_round: int, replies: Iterable[Message]
                        ) -> tuple[ArrayRecord | None, MetricRecord | None]:
        """Check and aggregate the round's replies with the Coordinator (None: the round is skipped)."""
        r = self.offset + server_round
        t0, sent = self._sent.pop(r)
        if r in self._here:
            updates = self._here.pop(r)
            return self._aggregate(r, updates, time.perf_counter() - t0, [])
        if r in self._secure:
            survivors, weights, sums, rejected = self._secure.pop(r)
            agg = (self.coord.aggregate_secure(r, survivors, weights, sums, time.perf_counter() - t0, rejected)
                   if sums is not None else self.coord.aggregate(r, [], time.perf_counter() - t0, rejected))
            return self._result(r, agg)
        replies = [m for m in replies if m.metadata.src_node_id in {self.nodes[i] for i in sent}]
        rejected = self._rejections(sent, replies, time.perf_counter() - t0)
        pos = {self.nodes[i]: i for i in sent}
        name = {self.nodes[i]: self.coord.names[i] for i in sent}
        updates = []
        for m in replies:
            if m.has_error():
                continue
            node = m.metadata.src_node_id
            try:  # who sent it is the server's knowledge (node -> client), not the reply's claim
                cube = m.content.config_records["cube"]
                metrics = dict(m.content.metric_records["metrics"])
                arrays = from_arrayrecord(m.content.array_records["arrays"])
                records = m.content.array_records
                control = from_arrayrecord(records[CONTROL_KEY]) if CONTROL_KEY in records else None
                updates.append(ClientUpdate(name[node], pos[node], arrays, metrics.get("num-examples"),  # type: ignore[arg-type]
                                            np.array([cube["lo"], cube["hi"]], dtype=float), metrics, control))
            except (KeyError, TypeError, ValueError) as exc:
                rejected.append(Rejection(name[node], "format", f"malformed reply ({type(exc).__name__}: {exc})"))
        return self._aggregate(r, updates, time.perf_counter() - t0, rejected)

    def _aggregate(self, r: int, updates: list[ClientUpdate], round_s: float, rejected: list[Rejection]
                   ) -> tuple[ArrayRecord | None, MetricRecord | None]:
        return self._result(r, self.coord.aggregate(r, updates, round_s, rejected))

    def _result(self, r: int, agg: Any) -> tuple[ArrayRecord | None, MetricRecord | None]:
        row = self.coord.round_record(r)
        if agg is None:  # skipped: Flower keeps the previous global arrays
            return None, None
        summary = MetricRecord({"train-loss": float(row["train_loss"] or 0.0), "windows": int(sum(row["windows"]))})
        return to_arrayrecord(agg.arrays), summary


def query_all(grid: Grid, coord: Coordinator, nodes: list[int], message_type: str, what: str, who: str,
              names: dict[int, str] | None = None, task: LocalTask | None = None, strict: bool = True
              ) -> list[Message]:
    """Send the run's query task (or ``task``) to every node and return the replies (waiting at least
    ``START_UP_TIMEOUT_S``); FederatedRunError naming ``what`` failed unless every node answered without
    error (``names``: node id -> client, for the message). ``strict`` False: the good replies, whoever did
    not answer left out (an error only when none did)."""
    record = ConfigRecord({TASK_KEY: json.dumps(asdict(task if task is not None else coord.query_task()))})
    msgs = [Message(RecordDict({"config": record}), message_type=message_type, dst_node_id=n) for n in nodes]
    replies = list(grid.send_and_receive(msgs, timeout=max(coord.fed.round_timeout, START_UP_TIMEOUT_S)))
    bad = _errors(replies, names)
    if not strict:
        good = [m for m in replies if not m.has_error()]
        if good:
            return good
    if bad or len(replies) != len(nodes):
        why = "; ".join(bad) or f"{len(nodes) - len(replies)} {who} did not reply"
        raise FederatedRunError(f"{what} failed: {why}")
    return replies


def identify_clients(grid: Grid, coord: Coordinator) -> list[int | None]:
    """Wait for the expected nodes, ask each which client it is; node ids in client order. A resumed
    deployment (``Coordinator.known_clients``) goes on after ``round-timeout`` with the nodes that answer:
    a robot gone for good is None, absent from the rounds that sample it."""
    want = coord.expected_clients()
    known = coord.known_clients()
    deadline = time.time() + coord.fed.round_timeout
    seen, since = -1, time.time()
    while len(nodes := list(grid.get_node_ids())) < want:
        if len(nodes) != seen:
            seen, since = len(nodes), time.time()
        if coord.pool is not None and time.time() - since > SIMULATED_NODES_WAIT_S:
            # simulated nodes all exist from the start: fewer than the pool's clients will stay fewer
            raise FederatedRunError(
                f"pool {coord.fed.pool!r} has {want} clients but the simulation runs {len(nodes)} SuperNodes: "
                f"give flwr run --federation-config \"num-supernodes={want}\" (one SuperNode per client)")
        if time.time() > deadline:
            if known is not None and nodes:
                break
            raise FederatedRunError(f"only {len(nodes)} of {want} nodes connected within "
                                    f"{coord.fed.round_timeout:g} s")
        time.sleep(0.05)
    replies = query_all(grid, coord, nodes, MessageType.QUERY, "client identification", "nodes",
                        strict=known is None)
    ids = [(int(m.content.config_records["client"]["index"]),  # type: ignore[arg-type]
            str(m.content.config_records["client"]["name"]), m.metadata.src_node_id) for m in replies]
    return coord.order_clients(ids)


def secure_groups(nodes: list[int]) -> list[list[int]]:
    """Round 0's groups under secure aggregation: the nodes (client order) dealt round-robin into
    ``len // 3`` groups of at least 3 (each group's statistics one secure sum, and one fold of the ridge by
    CV and the guard); ConfigError for fewer than 3 clients."""
    count = len(nodes) // SECURE_MIN_CLIENTS
    if count < 1:
        raise ConfigError(f"secure aggregation needs at least {SECURE_MIN_CLIENTS} clients, the run has {len(nodes)}")
    return [nodes[k::count] for k in range(count)]


def secure_query(grid: Grid, coord: Coordinator, nodes: list[int], query: str, what: str,
                 task: LocalTask | None = None) -> list[tuple[dict[str, np.ndarray], dict[int, dict[str, Any]]]]:
    """Round 0's statistics under secure aggregation: per group of ``secure_groups``, the sum of its clients'
    statistics (``query``: ``identify`` or ``stage``) through SecAgg+, and what each sent in clear.
    FederatedRunError naming ``what`` when a client drops out (round 0 needs every client's data)."""
    from ifl_hybrid.federated.secure_aggregation import SecureAggregationError, secure_sum

    t = replace(task if task is not None else coord.query_task(), secure_query=query)
    record = ConfigRecord({TASK_KEY: json.dumps(asdict(t))})
    timeout = max(coord.fed.round_timeout, START_UP_TIMEOUT_S)

    def send(msgs: Iterable[Message]) -> Iterable[Message]:
        return grid.send_and_receive(list(msgs), timeout=timeout)

    out = []
    for k, group in enumerate(secure_groups(nodes)):
        try:
            sums, rec = secure_sum(send, {n: RecordDict({"config": record}) for n in group}, group=f"0.{query}.{k}",
                                   rng=np.random.default_rng([coord.cfg.seed & 0xFFFFFFFF, k]))
        except (SecureAggregationError, ConfigError) as exc:
            raise FederatedRunError(f"{what} failed: {exc}") from None
        if len(rec.clear) != len(group):  # dropped after its keys, or lost before: round 0 needs every client
            names = dict(zip(nodes, coord.names, strict=True))
            lost = sorted(set(group) - set(rec.clear))
            raise FederatedRunError(f"{what} failed: {', '.join(names[n] for n in lost)} did not send its "
                                    "statistics (round 0 needs every client's)")
        out.append((sums, rec.clear))
    return out


def secure_identification_statistics(grid: Grid, coord: Coordinator, nodes: list[int], what: str,
                                     task: LocalTask | None) -> list[Any]:
    """Round 0's identification statistics under secure aggregation: one ``IdentificationStatistics`` per
    group of ``secure_groups`` (its clients' sum, the meta they sent in clear)."""
    from ifl_hybrid.prior import IdentificationStatistics

    stats = []
    for sums, clear in secure_query(grid, coord, nodes, "identify", what, task):
        metas = [json.loads(str(c["identify"]["meta"])) for c in clear.values()]
        arms = {m["arm_fingerprint"] for m in metas}
        if len(arms) != 1:
            raise FederatedRunError(f"{what}: the clients computed their statistics on different arms "
                                    f"({', '.join(sorted(arms))})")
        samples = round(float(sums.pop("samples")[0]))
        stats.append(IdentificationStatistics.from_arrays(sums, {**metas[0], "samples": samples}))
    return stats


def identify_prior(grid: Grid, coord: Coordinator, nodes: list[int]) -> None:
    """Round 0 of an identified prior: every client sends the least-squares statistics of its data
    once (``query.identify``); the server sums them, solves, and the prior is fixed for the run. With
    ``prior.huber-passes``, each robust pass queries again with the current fit in the task: the clients
    send the statistics reweighted around it (``robust_identification``), the server solves again."""
    from ifl_hybrid.prior import IdentificationStatistics, IdentifiedPrior, solve_identification
    from ifl_hybrid.prior.identified import robust_identification

    t0 = time.perf_counter()
    kind = coord.cfg.prior.kind
    counts = {"samples": 0, "groups": 0, "replies": 0}

    def solve(fit: IdentifiedPrior | None) -> IdentifiedPrior:
        task = None if fit is None else coord.query_task(fit.to_dict())
        what = f"round 0 (identification of the {kind} prior" + ("" if fit is None else
                                                                 f", robust pass {fit.fit_info['huber_passes'] + 1}")
        if coord.fed.secure_aggregation:  # one sum per group of >= 3 clients; the groups are the folds
            stats = secure_identification_statistics(grid, coord, nodes, what + ", secure)", task)
        else:
            replies = query_all(grid, coord, nodes, f"{MessageType.QUERY}.identify", what + ")", "clients",
                                dict(zip(nodes, coord.names, strict=True)), task)
            stats = []
            for m in sorted(replies, key=lambda m: nodes.index(m.metadata.src_node_id)):
                metas = json.loads(str(m.content.config_records["identify"]["meta"]))
                stats += [IdentificationStatistics.from_arrays(from_arrayrecord(m.content.array_records[f"stats.{i}"]),
                                                               meta) for i, meta in enumerate(metas)]
        if fit is None:  # query_all and secure_query fail the run unless every node answered
            counts.update(samples=sum(int(s.samples) for s in stats), groups=len(stats), replies=len(nodes))
        return solve_identification(stats, coord.arm, kind, **coord.cfg.prior.solve_options)

    prior = robust_identification(solve(None), solve, **coord.cfg.prior.robust_options)
    coord.set_prior_fit(prior.to_dict())
    per_file = (f", {counts['groups']} secure groups" if coord.fed.secure_aggregation else
                f", {counts['groups']} files" if counts["groups"] != counts["replies"] else "")
    robust = f", {coord.cfg.prior.huber_passes} robust passes" if coord.cfg.prior.huber_passes else ""
    coord.say(f"round 0: {kind} prior identified from {counts['replies']} clients' statistics "
              f"({counts['samples']} samples{per_file}{robust}) in {time.perf_counter() - t0:.2f} s")


def fit_linear_stage(grid: Grid, coord: Coordinator, nodes: list[int]) -> None:
    """Round 0 of a hybrid with a linear stage (after the prior's identification): every client sends the
    stage's statistics of its training windows once (``query.stage``), each client one group; the server
    solves the ridge (chosen by leave-one-client-out CV) and fixes the stage in the global weights. With
    ``model.stage-huber-passes``, each robust pass queries again with the current coefficients in the task:
    the clients send their statistics reweighted around them (``robust_stage``), the server solves again."""
    from ifl_hybrid.models.linear_stage import StageStatistics, StageWeighting, robust_stage

    t0 = time.perf_counter()
    queried = 0

    def collect(around: StageWeighting | None = None) -> StageStatistics:
        nonlocal queried
        task = None if around is None else coord.query_task(stage_pass=around)
        what = "round 0 (the linear residual stage" + ("" if around is None else f", robust pass {queried}")
        queried += 1
        if coord.fed.secure_aggregation:  # one sum per group of >= 3 clients: the groups of the ridge's CV
            return StageStatistics.concat([StageStatistics.from_arrays(sums) for sums, _ in
                                           secure_query(grid, coord, nodes, "stage", what + ", secure)", task)])
        replies = query_all(grid, coord, nodes, f"{MessageType.QUERY}.stage", what + ")", "clients",
                            dict(zip(nodes, coord.names, strict=True)), task)
        ordered = sorted(replies, key=lambda m: nodes.index(m.metadata.src_node_id))
        return StageStatistics.concat([StageStatistics.from_arrays(from_arrayrecord(m.content.array_records["stage"]))
                                       for m in ordered])

    stats = collect()
    fit = robust_stage(stats, collect, **coord.cfg.model.stage_robust_options)
    coord.set_stage(fit)
    robust = f", {fit.huber_passes} robust passes" if fit.huber_passes else ""
    who = "secure groups of clients'" if coord.fed.secure_aggregation else "clients'"
    coord.say(f"round 0: linear stage from {stats.groups} {who} statistics ({int(stats.count.sum())} "
              f"windows{robust}): residual RMS {np.mean(fit.rms_before):.4g} -> {np.mean(fit.residual_scale):.4g} "
              f"N m in {time.perf_counter() - t0:.2f} s")


def serve(grid: Grid, cfg: Any, resume: bool = False, started: float | None = None,
          tracking: Tracking | None = None) -> dict[str, Any]:
    """The whole server side of a run on a Grid (simulation or deployment); ``tracking``: log it to MLflow
    (ended FAILED when the run raises)."""
    coord = Coordinator(cfg, resume=resume, started=started, tracking=tracking)
    with coord.tracked:
        if hasattr(grid, "pull_interval"):  # the simulation's in-memory grid polls every 0.1 s by default
            grid.pull_interval = float(cfg.fed.poll_interval)
        nodes = identify_clients(grid, coord)
        present = [n for n in nodes if n is not None]
        if (coord.needs_identification() or coord.needs_stage()) and len(present) < len(nodes):
            raise FederatedRunError("round 0 (the identified prior, the linear stage) needs every client's data, "
                                    "and some did not answer the resumed run")
        if coord.needs_identification():
            identify_prior(grid, coord, present)
        if coord.needs_stage():
            fit_linear_stage(grid, coord, present)
        todo = cfg.fed.rounds - coord.state.round
        if todo > 0:
            strategy = IflStrategy(coord, nodes, offset=coord.state.round)

            def after_round(server_round: int, arrays: ArrayRecord) -> MetricRecord | None:
                if server_round == 0:
                    return None
                row = coord.after_round(coord.resumed_at + server_round, from_arrayrecord(arrays))
                mae = row.get("test_mean_mae")
                return MetricRecord({"test-mean-mae": mae}) if mae is not None else None

            strategy.start(grid, to_arrayrecord(coord.state.arrays), num_rounds=todo,
                           timeout=cfg.fed.round_timeout, evaluate_fn=after_round)
        summary = coord.finish()
        coord.log_outputs()
    return summary


def make_server_app(runs: Any, resume: bool = False, started: float | None = None,
                    failures: dict[int, IflHybridError] | None = None,
                    tracking: list[Tracking | None] | None = None) -> ServerApp:
    """A ServerApp running ``serve`` for one config, or for a list of (config, resume) one after the other.

    In a batch, a run that fails is recorded in ``failures`` (run index -> error) and the
    next one starts; a single run's failure is raised (the simulation re-raises it).
    ``tracking``: per run, where its MLflow run goes (None: not tracked).
    """
    batch = list(runs) if isinstance(runs, list) else [(runs, resume)]
    where = list(tracking or [None] * len(batch))
    if len(where) != len(batch):
        raise ValueError(f"{len(where)} tracking targets for {len(batch)} runs")
    server = ServerApp()

    @server.main()
    def _main(grid: Grid, context: Context) -> None:
        for i, (cfg, res) in enumerate(batch):
            try:
                serve(grid, cfg, resume=res, started=started if i == 0 else time.time(), tracking=where[i])
            except IflHybridError as exc:
                if len(batch) == 1:
                    raise
                print(f"error: {cfg.fed.out}: {exc}", flush=True)
                if failures is not None:
                    failures[i] = exc

    return server


app = ServerApp()


@app.main()
def main(grid: Grid, context: Context) -> None:
    """``flwr run``: the run config is the nested RunConfig (dotted keys, plus ``resume``, ``force`` and
    ``tracking-uri``: the MLflow store, else ``$MLFLOW_TRACKING_URI`` of the ServerApp's process, else none)."""
    from ifl_hybrid.config import RunConfig
    from ifl_hybrid.experiment_log import resolve
    from ifl_hybrid.federated.preflight import prepare_run_dir, validate

    run_config = dict(context.run_config)
    resume = bool(run_config.pop("resume", False))
    force = bool(run_config.pop("force", False))
    tracking = resolve(str(run_config.pop("tracking-uri", "")) or None)
    cfg = RunConfig.from_mapping(run_config, "run config", federated=True)
    validate(cfg)
    prepare_run_dir(cfg, resume, force=force)
    serve(grid, cfg, resume=resume, tracking=tracking)
