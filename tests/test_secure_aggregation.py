"""Secure aggregation: Flower's SecAgg+ client mod, unchanged, driven by our server stages in this process."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping

import numpy as np
import pytest
from flwr.app import Context, Message, RecordDict
from flwr.client.mod import secaggplus_mod
from flwr.common.secure_aggregation.secaggplus_constants import Stage
from test_secure_codec import exact_rounded_sum

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.secure_aggregation import (
    SecureAggregationError,
    in_process_send,
    protocol_sizes,
    secure_reply,
    secure_sum,
)
from ifl_hybrid.federated.secure_codec import LimbCodec
from ifl_hybrid.prior import IdentificationStatistics, identification_statistics, solve_identification

pytestmark = pytest.mark.usefixtures("server_identity")


def fleet(data: Mapping[int, Mapping[str, np.ndarray]]) -> tuple[dict[int, Callable[[Message], Message]], list]:
    """Per node, its ClientApp with the SecAgg+ mod (its own Context, as a SuperNode keeps it); the list
    collects every reply the server receives, to check what it could read."""
    seen: list = []
    n = len(data)

    def app_of(node: int) -> Callable[[Message], Message]:
        ctx = Context(run_id=1, node_id=node, node_config={}, state=RecordDict(), run_config={})

        def app(msg: Message, ctxt: Context) -> Message:
            return Message(secure_reply(data[node], n), reply_to=msg)

        def handle(msg: Message) -> Message:
            reply = secaggplus_mod(msg, ctx, app)
            seen.append(reply)
            return reply

        return handle

    return {node: app_of(node) for node in data}, seen


@pytest.mark.parametrize(("clients", "dropped"), [(3, ()), (4, (2,)), (8, (1, 5, 6)), (12, (3, 9))])
def test_secure_sum_equals_the_exact_sum_of_the_survivors(clients, dropped):
    rng = np.random.default_rng(clients)
    data = {node: {"gram": rng.normal(size=(3, 5, 5)) * 10.0 ** rng.uniform(-3, 7, size=(3, 5, 5)),
                   "energy": rng.normal(size=3) * 1e4} for node in range(1, clients + 1)}
    apps, seen = fleet(data)
    sums, record = secure_sum(in_process_send(apps, lambda node, stage: node in dropped and
                                               stage == Stage.COLLECT_MASKED_VECTORS),
                              {node: RecordDict() for node in data}, rng=np.random.default_rng(0))
    alive = [node for node in data if node not in dropped]
    assert record.dropped == sorted(dropped) and record.answered["unmask"] == alive
    assert (record.shares, record.threshold) == protocol_sizes(clients)
    codec = LimbCodec()
    for name in ("gram", "energy"):
        exact = exact_rounded_sum(codec, [data[node][name] for node in alive]).reshape(data[1][name].shape)
        np.testing.assert_array_equal(sums[name], exact)
    # what the server received: no client's arrays (the mod empties every array record), only masked integers
    assert seen and all(len(rec) == 0 for r in seen for rec in r.content.array_records.values())


def test_secure_identification_equals_the_centralised_fit(left_arm, valencia_training):
    # Six robots, one file each (real Valencia recordings, the shipped slice): their identification
    # statistics summed under secure aggregation, the fit solved from the sum.
    stats = [identification_statistics(left_arm, [t], "identified-rbd") for t in valencia_training]
    data = {k + 1: {**s.to_arrays(), "samples": np.array([float(s.samples)])} for k, s in enumerate(stats)}
    apps, _ = fleet(data)
    sums, _ = secure_sum(in_process_send(apps), {node: RecordDict() for node in data})
    meta = {**stats[0].to_meta(), "samples": int(sums.pop("samples")[0]), "files": []}
    secure = IdentificationStatistics.from_arrays(sums, meta)
    assert secure.samples == sum(s.samples for s in stats)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        central = solve_identification([sum(stats[1:], stats[0])], left_arm, "identified-rbd")
        fitted = solve_identification([secure], left_arm, "identified-rbd")
    assert central.base is not None and fitted.base is not None
    a, b = np.array(list(fitted.base.values())), np.array(list(central.base.values()))
    # measured: 3e-12 of the largest base parameter (the statistics rounded to 2^-40, conditioning ~1e5)
    assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max()
    traj = valencia_training[0]
    tau = central.torque_trajectory(traj)
    np.testing.assert_allclose(fitted.torque_trajectory(traj), tau, rtol=0, atol=1e-9 * np.abs(tau).max())


def test_refusals_and_failures_are_named():
    with pytest.raises(ConfigError, match="at least 3 clients"):
        protocol_sizes(2)
    with pytest.raises(ConfigError, match="at most 255"):
        protocol_sizes(300)
    data = {node: {"x": np.ones(4) * node} for node in range(1, 6)}
    apps, _ = fleet(data)
    threshold = protocol_sizes(5)[1]
    with pytest.raises(SecureAggregationError, match=rf"stage collect_masked_vectors: 2 of 5 .* threshold {threshold}"):
        secure_sum(in_process_send(apps, lambda node, stage: node > 2 and stage == Stage.COLLECT_MASKED_VECTORS),
                   {node: RecordDict() for node in data})
    odd = {**data, 5: {"y": np.ones(4)}}
    apps, _ = fleet(odd)
    with pytest.raises(SecureAggregationError, match="different arrays"):
        secure_sum(in_process_send(apps), {node: RecordDict() for node in odd})


def test_masks_come_from_the_whole_seed():
    # Flower's generator folds a 32-byte seed to 32 bits: two seeds with two words swapped give the same
    # masks. Ours reads every bit; the client mod uses it (installed on import), so the sums above run on it.
    import importlib

    from flwr.common.secure_aggregation.secaggplus_utils import pseudo_rand_gen as flower_masks

    from ifl_hybrid.federated.secure_aggregation import FLOWER_MOD_MODULE, MODULUS, crypto_masks

    a = bytes(range(32))
    b = a[4:8] + a[0:4] + a[8:]  # the same XOR of its 4-byte words
    shapes = [(3, 4), (5,)]
    assert all(np.array_equal(x, y) for x, y in zip(flower_masks(a, MODULUS, shapes), flower_masks(b, MODULUS, shapes),
                                                   strict=True))
    ours_a, ours_b = crypto_masks(a, MODULUS, shapes), crypto_masks(b, MODULUS, shapes)
    assert [m.shape for m in ours_a] == shapes and all(m.dtype == np.int64 for m in ours_a)
    assert not np.array_equal(ours_a[0], ours_b[0])
    assert all(np.array_equal(x, y) for x, y in zip(ours_a, crypto_masks(a, MODULUS, shapes), strict=True))
    big = crypto_masks(a, MODULUS, [(200_000,)])[0]
    assert big.min() >= 0 and big.max() < MODULUS
    assert abs(big.mean() / MODULUS - 0.5) < 0.005  # uniform: the mean of 2e5 draws within 8 sigma (sigma 0.00065)
    assert importlib.import_module(FLOWER_MOD_MODULE).pseudo_rand_gen is crypto_masks
    with pytest.raises(ConfigError, match="expected 2\\^32"):
        crypto_masks(a, 2**20, shapes)


def test_a_client_refuses_statistics_requests_that_could_single_it_out():
    # Through the ClientApp's own mod wrapper: it notes the group at the share-keys stage; the app refuses a
    # request in another group than the run's first, and the same request twice.
    import json

    from ifl_hybrid.federated.client_app import guard_statistics_request, secure_stages
    from ifl_hybrid.federated.local import LocalTask

    contexts = {n: Context(run_id=1, node_id=n, node_config={}, state=RecordDict(), run_config={}) for n in range(1, 5)}

    def app_of(node: int) -> Callable[[Message], Message]:
        def app(msg: Message, ctxt: Context) -> Message:
            task = LocalTask.from_dict(json.loads(str(msg.content["config"]["task"])))
            guard_statistics_request(task, ctxt)
            return Message(secure_reply({"x": np.full(3, float(node))}), reply_to=msg)

        return lambda m: secure_stages(m, contexts[node], app)

    apps = {n: app_of(n) for n in contexts}

    def ask(nodes, seed):
        from flwr.app import ConfigRecord

        task = json.dumps(LocalTask(run="r", secure_query="identify", seed=seed).__dict__)
        return secure_sum(in_process_send(apps), {n: RecordDict({"config": ConfigRecord({"task": task})})
                                                  for n in nodes})[0]

    np.testing.assert_array_equal(ask([1, 2, 3], 0)["x"], np.full(3, 6.0))
    np.testing.assert_array_equal(ask([1, 2, 3], 1)["x"], np.full(3, 6.0))  # another pass, same group: answered
    with pytest.raises(ConfigError, match="asked twice for the same identify statistics"):
        ask([1, 2, 3], 0)
    with pytest.raises(ConfigError, match=r"in group \[1, 2, 4\], after group \[1, 2, 3\]"):
        ask([1, 2, 4], 2)


def test_a_flower_whose_mod_draws_masks_otherwise_is_refused(monkeypatch):
    # the cryptographic masks replace the mod's pseudo_rand_gen; a Flower without it would silently keep its
    # 32-bit-seeded masks, so the replacement refuses it (pyproject pins flwr 1.42)
    import importlib

    from ifl_hybrid.errors import MissingDependencyError
    from ifl_hybrid.federated.secure_aggregation import FLOWER_MOD_MODULE, use_crypto_masks

    monkeypatch.delattr(importlib.import_module(FLOWER_MOD_MODULE), "pseudo_rand_gen")
    with pytest.raises(MissingDependencyError, match="has no pseudo_rand_gen to replace"):
        use_crypto_masks()
