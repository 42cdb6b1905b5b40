"""Training rounds under secure aggregation: the clients' weight checks, the pre-weighted updates and the
server's average of the survivors, through Flower's SecAgg+ mod in this process."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from flwr.app import Context, Message, RecordDict
from flwr.client.mod import secaggplus_mod
from flwr.common.secure_aggregation.secaggplus_constants import Stage

from ifl_hybrid.config.federation import FederationConfig
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.secure_aggregation import in_process_send, secure_reply, secure_sum
from ifl_hybrid.federated.secure_training import apply_weighted_sum, check_secure_weights, weighted_update
from ifl_hybrid.federated.strategies import weighted_average

pytestmark = pytest.mark.usefixtures("server_identity")


def test_weight_checks_refuse_what_could_isolate_a_client():
    even = {"a": 0.25, "b": 0.25, "c": 0.25, "d": 0.25}
    assert check_secure_weights("a", even, 4, 0.1, 2.0) == 0.25
    cases = [  # (weights, clients, what the refusal says)
        ({"b": 0.5, "c": 0.5}, 2, "not this client"),
        (even, 5, "4 weights for a secure sum of 5"),
        ({"a": 0.5, "b": 0.5, "c": 0.5, "d": -0.5}, 4, "not non-negative and summing to 1"),
        ({"a": 0.02, "b": 0.38, "c": 0.3, "d": 0.3}, 4, r"below secure-min-weight 0.1 x the equal share 1/4"),
        ({"a": 0.97, "b": 0.01, "c": 0.01, "d": 0.01}, 4, r"above the weight cap 2 x the equal share 1/4"),
    ]
    for weights, clients, says in cases:
        with pytest.raises(ConfigError, match=says):
            check_secure_weights("a", weights, clients, 0.1, 2.0)
    # without a cap (FedAvg's default) a large weight is accepted; the minimum still holds for the others
    assert check_secure_weights("a", {"a": 0.91, "b": 0.03, "c": 0.03, "d": 0.03}, 4, 0.1, 0.0) == 0.91
    with pytest.raises(ConfigError, match="below secure-min-weight"):
        check_secure_weights("b", {"a": 0.91, "b": 0.02, "c": 0.035, "d": 0.035}, 4, 0.1, 0.0)


def test_what_secure_aggregation_rules_out_is_refused_by_name():
    ok = FederationConfig(secure_aggregation=True, clients_per_round=3, faults="1:2:crash")
    assert ok.secure_min_weight == 0.1
    cases: list[tuple[dict[str, Any], str]] = [
        ({"robust": "median"}, "coordinate-wise median"),
        ({"clients_per_round": 2}, "clients-per-round >= 3"),
        ({"save_replies": True}, "save-replies"),
        ({"faults": "0:1:scale=-5"}, "only dropouts .* scale would forge"),
        ({"secure_min_weight": 1.5}, r"secure-min-weight must be in \[0, 1\]")]
    for kwargs, says in cases:
        with pytest.raises(ConfigError, match=says):
            FederationConfig(secure_aggregation=True, **kwargs)
    FederationConfig(robust="median", clients_per_round=2)  # the same without secure aggregation


def _client(node: int, arrays: dict[str, np.ndarray], reference: dict[str, np.ndarray], weight: float,
            clients: int):
    ctx = Context(run_id=1, node_id=node, node_config={}, state=RecordDict(), run_config={})

    def app(msg: Message, ctxt: Context) -> Message:
        return Message(secure_reply(weighted_update(arrays, reference, weight, fixed=["stage"]), clients),
                       reply_to=msg)

    return lambda msg: secaggplus_mod(msg, ctx, app)


@pytest.mark.parametrize("lost", [(), (3,)])
def test_secure_average_of_the_survivors_equals_the_plain_weighted_average(lost):
    # five clients' float32 weights around a global model; client 3 lost in the collect stage (its masks removed
    # with its neighbours' shares): the server's w + S / sum(a) is the survivors' renormalised weighted average
    rng = np.random.default_rng(7)
    reference = {"w": rng.normal(size=(6, 4)).astype(np.float32), "b": rng.normal(size=4).astype(np.float32),
                 "stage": rng.normal(size=3).astype(np.float32)}
    clients = {n: {k: (v + (0.01 * rng.normal(size=v.shape) if k != "stage" else 0)).astype(np.float32)
                   for k, v in reference.items()} for n in range(1, 6)}
    a = dict(zip(range(1, 6), rng.dirichlet(np.ones(5) * 5), strict=True))
    apps = {n: _client(n, clients[n], reference, a[n], 5) for n in clients}
    sums, record = secure_sum(in_process_send(apps, lambda n, stage: n in lost and
                                              stage == Stage.COLLECT_MASKED_VECTORS), {n: RecordDict() for n in apps})
    alive = [n for n in apps if n not in lost]
    assert sorted(record.clear) == alive and record.dropped == sorted(lost)
    got = apply_weighted_sum(reference, sums, sum(a[n] for n in alive), fixed=["stage"])
    w = np.array([a[n] for n in alive])
    want = weighted_average([clients[n] for n in alive], w / w.sum())
    for k, v in want.items():
        assert got[k].dtype == v.dtype
        np.testing.assert_allclose(got[k], v, rtol=0, atol=float(np.spacing(np.abs(v).max())))
    np.testing.assert_array_equal(got["stage"], reference["stage"])  # fixed by the server, never summed
    with pytest.raises(ConfigError, match="the model trains"):
        apply_weighted_sum(reference, sums, 1.0)


def test_a_client_sends_a_secure_reply_only_through_the_mod():
    # a server asking for a pre-weighted update (or round-0 statistics) in a plain train message would read
    # the limbs unmasked: the client refuses before it touches its data
    import json
    from dataclasses import asdict

    from flwr.app import ConfigRecord, MessageType

    from ifl_hybrid.federated.client_app import train
    from ifl_hybrid.federated.local import LocalTask

    ctx = Context(run_id=1, node_id=5, node_config={}, state=RecordDict(), run_config={})
    for task in (LocalTask(secure_weights={"a": 1 / 3, "b": 1 / 3, "c": 1 / 3}), LocalTask(secure_query="identify")):
        msg = Message(RecordDict({"config": ConfigRecord({"task": json.dumps(asdict(task))})}),
                      dst_node_id=5, message_type=MessageType.TRAIN)
        with pytest.raises(ConfigError, match="outside SecAgg\\+'s collect stage"):
            train(msg, ctx)
