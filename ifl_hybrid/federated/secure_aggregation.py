"""Secure aggregation of named arrays: Flower's SecAgg+ client mod, unchanged, and a server driver of ours.

The server learns the *sum* of the clients' arrays and nothing else about any one of them
(Bonawitz et al. 2017; Bell et al. 2020 for the "+": masks shared with a ring of neighbours).
Flower 1.42 ships the protocol's client side as a mod (``flwr.client.mod.secaggplus_mod``) and its
server side only as a workflow for the legacy Strategy API, so the four server stages are here
(``secure_sum``), driving the mod through any ``send_and_receive(messages) -> replies`` (the
ServerApp's ``Grid``; an in-process loop in the tests):

1. **setup**: every sampled client gets the protocol's parameters and answers two public keys;
2. **share keys**: each gets its neighbours' public keys and answers Shamir shares of its mask seed
   and of its first private key, encrypted for each neighbour;
3. **collect**: each gets the shares meant for it and, with them, the app's own message: the mod
   calls the app, takes the arrays of its reply (``secure_reply``: the limbs of secure_codec.py),
   adds its private mask and the pairwise masks modulo 2^32 and sends only the masked vector (the
   mod clears every array of the reply; its other records go out in clear);
4. **unmask**: the survivors send, per neighbour, the share of its mask seed (alive) or of its
   private key (dropped); the server rebuilds the seeds (at least ``threshold`` shares each),
   removes the masks and decodes the exact sum (``LimbCodec.decode``).

**Masks from a cryptographic generator.** Flower's ``pseudo_rand_gen`` folds each 32-byte seed to 32
bits (XOR of its words) and feeds numpy's MT19937: a server that declares a client dead after it
sent its masked vector could search the 2^32 seeds of its private mask. ``crypto_masks`` draws the
masks from SHAKE-256 of the whole seed instead (uniform modulo 2^32, 256-bit seeds), and importing
this module installs it in Flower's client-mod module (``use_crypto_masks``; the mod's code is
otherwise untouched); the server stages here use it too, so both sides agree.

A client lost after stage 2 is recovered (its pairwise masks rebuilt from its key's shares); a
round keeps going while at least ``threshold`` clients answer every stage. The mod acts only on
messages of type ``train``, exactly: every message of the protocol has that type.
"""

from __future__ import annotations

import hashlib
import importlib
import json
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from flwr.app import ConfigRecord, Message, RecordDict
from flwr.app.message_type import MessageType
from flwr.common import Code, FitRes, Status, bytes_to_ndarray, ndarrays_to_parameters
from flwr.common.secure_aggregation.crypto.shamir import combine_shares
from flwr.common.secure_aggregation.crypto.symmetric_encryption import generate_shared_key
from flwr.common.secure_aggregation.ndarrays_arithmetic import (
    factor_extract,
    get_parameters_shape,
    parameters_addition,
    parameters_mod,
    parameters_subtraction,
)
from flwr.common.secure_aggregation.secaggplus_constants import RECORD_KEY_CONFIGS, Key, Stage
from flwr.compat.common import recorddict_compat as compat
from flwr.supercore.primitives.asymmetric import bytes_to_private_key, bytes_to_public_key

from ifl_hybrid.config.federation import SECURE_MIN_CLIENTS
from ifl_hybrid.errors import ConfigError, IflHybridError, MissingDependencyError
from ifl_hybrid.federated.secure_codec import CLIPPING_RANGE, MODULUS, TARGET_RANGE, LimbCodec

DEFAULT_CODEC = LimbCodec()
"""The limbs' codec of both sides unless told otherwise: 4 limbs at 2^-40."""
LAYOUT_RECORD = "ifl.secure-layout"
"""The reply's ConfigRecord naming the arrays in its masked vector and their shapes (sent in clear)."""

MASK_DOMAIN = b"ifl_hybrid.secagg-mask/1"
"""Domain separation of the masks' SHAKE-256 stream."""
FLOWER_MOD_MODULE = "flwr.client.mod.secure_aggregation.secaggplus_mod"


def crypto_masks(seed: bytes, num_range: int, dimensions_list: list[tuple[int, ...]]) -> list[np.ndarray]:
    """Masks of the given shapes, int64 uniform in [0, num_range), from SHAKE-256 of the whole ``seed``: the
    drop-in for Flower's ``pseudo_rand_gen`` (same arguments and result types). ``num_range`` must be 2^32
    (the protocol's modulus; uniform without rejection)."""
    if num_range != MODULUS:
        raise ConfigError(f"secure aggregation masks: modulus {num_range}, expected 2^32")
    counts = [int(np.prod(d, dtype=np.int64)) for d in dimensions_list]
    stream = np.frombuffer(hashlib.shake_256(MASK_DOMAIN + bytes(seed)).digest(4 * max(sum(counts), 1)), dtype="<u4")
    out, start = [], 0
    for d, c in zip(dimensions_list, counts, strict=True):
        out.append(stream[start:start + c].astype(np.int64).reshape(d))
        start += c
    return out


def use_crypto_masks() -> None:
    """Make Flower's SecAgg+ client mod draw its masks from ``crypto_masks`` (idempotent). MissingDependencyError
    when the mod no longer draws them through ``pseudo_rand_gen`` (another Flower than the pinned 1.42: the
    replacement would be silently unused and the masks would stay 32-bit-seeded)."""
    module = importlib.import_module(FLOWER_MOD_MODULE)
    if not callable(getattr(module, "pseudo_rand_gen", None)):
        import flwr

        raise MissingDependencyError(f"Flower {flwr.__version__}: {FLOWER_MOD_MODULE} has no pseudo_rand_gen to "
                                     "replace with the cryptographic masks; install the pinned flwr 1.42")
    module.pseudo_rand_gen = crypto_masks  # type: ignore[attr-defined]


use_crypto_masks()


class SecureAggregationError(IflHybridError):
    """A secure sum could not complete: too few clients answered a stage, or their replies disagree."""


SendAndReceive = Callable[[Iterable[Message]], Iterable[Message]]


def protocol_sizes(clients: int) -> tuple[int, int]:
    """(share number, threshold) for ``clients`` sampled clients: every client shares with all the others
    (SecAgg) up to 9, else with a ring of the nearest odd ~half (SecAgg+); the threshold is a majority of
    the shares (so no server can gather both kinds of share of one client from honest neighbours).
    ConfigError below SECURE_MIN_CLIENTS or above the codec's limit."""
    if clients < SECURE_MIN_CLIENTS:
        raise ConfigError(f"secure aggregation needs at least {SECURE_MIN_CLIENTS} clients a round, got {clients}: "
                          "with fewer, a client learns the others' arrays from the sum")
    if clients > LimbCodec.max_clients():
        raise ConfigError(f"secure aggregation: at most {LimbCodec.max_clients()} clients a round "
                          f"(the limb sums would wrap modulo 2^32), got {clients}")
    shares = clients if clients <= 9 else min(clients, 2 * (clients // 4) + 1)
    return shares, shares // 2 + 1


def secure_reply(arrays: Mapping[str, np.ndarray], clients: int | None = None,
                 codec: LimbCodec = DEFAULT_CODEC) -> RecordDict:
    """The client app's reply to the collect stage: ``arrays`` as limbs in the legacy FitRes layout the mod
    expects (weight 1 of a maximum weight 1, so the mod scales nothing), their names and shapes in clear.
    ``clients``: how many will be summed (the codec's capacity check; default the most it allows)."""
    clients = LimbCodec.max_clients() if clients is None else clients
    names = sorted(arrays)
    limbs = [codec.encode(np.asarray(arrays[k]), clients, k) for k in names]
    layout = {"names": names, "shapes": [list(np.shape(arrays[k])) for k in names],
              "fraction_bits": codec.fraction_bits, "limbs": codec.limbs}
    fitres = FitRes(status=Status(code=Code.OK, message=""),
                           parameters=ndarrays_to_parameters(limbs), num_examples=1, metrics={})
    content = compat.fitres_to_recorddict(fitres, keep_input=False)
    content.config_records[LAYOUT_RECORD] = ConfigRecord({"layout": json.dumps(layout)})
    return content


@dataclass
class SecureRound:
    """What one secure sum saw: the clients per stage and the ones recovered as dropped."""

    sampled: list[int]
    shares: int
    threshold: int
    answered: dict[str, list[int]] = field(default_factory=dict)
    dropped: list[int] = field(default_factory=list)
    clear: dict[int, dict[str, dict[str, Any]]] = field(default_factory=dict)
    """Per client whose vector was summed, the ConfigRecords and MetricRecords its app's reply carried in clear
    (the mod sends them as they are), as dicts: record name -> its keys and values."""
    errors: dict[int, str] = field(default_factory=dict)
    """Per client that sent an error reply, the stage and Flower's reason (the client raised or died)."""


def _message(content: RecordDict, node: int, group: str) -> Message:
    return Message(content=content, dst_node_id=node, message_type=MessageType.TRAIN, group_id=group)


def _replies(send: SendAndReceive, messages: list[Message], record: SecureRound, stage: str) -> dict[int, RecordDict]:
    out = {}
    for m in send(messages):
        if m.has_error():
            record.errors.setdefault(m.metadata.src_node_id, f"{stage}: {m.error.reason}")
        else:
            out[m.metadata.src_node_id] = m.content
    return out


def secure_sum(send: SendAndReceive, contents: Mapping[int, RecordDict], group: str = "0",
               codec: LimbCodec = DEFAULT_CODEC, rng: np.random.Generator | None = None
               ) -> tuple[dict[str, np.ndarray], SecureRound]:
    """The exact sum of the arrays the sampled clients' apps return, learnt through SecAgg+.

    Args:
        send: sends messages and returns the replies (``Grid.send_and_receive``).
        contents: per sampled node, the app's message content for the collect stage (the task).
        group: the messages' group id (the round).
        codec: the limbs' codec (the clients' ``secure_reply`` must use the same).
        rng: shuffles the clients into the ring (seeded for reproducible rings).
    Returns the sums by name (float64, the arrays' shapes) and the round's record. SecureAggregationError when
    fewer than the threshold answer a stage, or the clients' layouts differ."""
    sampled = sorted(int(n) for n in contents)
    shares, threshold = protocol_sizes(len(sampled))
    record = SecureRound(sampled, shares, threshold)
    order = list(sampled)
    (rng or np.random.default_rng(0)).shuffle(order)
    half = shares // 2
    neighbours = {nid: {order[(i + k) % len(order)] for k in range(-half, half + 1)} for i, nid in enumerate(order)}

    def alive(stage: str, answered: Iterable[int]) -> set[int]:
        got = sorted(set(answered))
        record.answered[stage] = got
        if len(got) < threshold:
            raise SecureAggregationError(f"secure aggregation, stage {stage}: {len(got)} of {len(sampled)} clients "
                                         f"answered, fewer than the threshold {threshold}")
        return set(got)

    setup = {Key.STAGE: Stage.SETUP, Key.SAMPLE_NUMBER: len(sampled), Key.SHARE_NUMBER: shares,
             Key.THRESHOLD: threshold, Key.CLIPPING_RANGE: float(CLIPPING_RANGE), Key.TARGET_RANGE: TARGET_RANGE,
             Key.MOD_RANGE: MODULUS, Key.MAX_WEIGHT: 1.0}
    replies = _replies(send, [_message(RecordDict({RECORD_KEY_CONFIGS: ConfigRecord(setup)}), n, group)
                              for n in sampled], record, Stage.SETUP)
    active = alive(Stage.SETUP, replies)
    keys = {n: [cast(bytes, replies[n].config_records[RECORD_KEY_CONFIGS][Key.PUBLIC_KEY_1]),
                cast(bytes, replies[n].config_records[RECORD_KEY_CONFIGS][Key.PUBLIC_KEY_2])] for n in active}

    def share_keys(n: int) -> Message:
        cfg = ConfigRecord({str(m): keys[m] for m in neighbours[n] & active})
        cfg[Key.STAGE] = Stage.SHARE_KEYS
        return _message(RecordDict({RECORD_KEY_CONFIGS: cfg}), n, group)

    replies = _replies(send, [share_keys(n) for n in sorted(active)], record, Stage.SHARE_KEYS)
    active = alive(Stage.SHARE_KEYS, replies)
    forward: dict[int, tuple[list[int], list[bytes]]] = {n: ([], []) for n in active}
    for src in sorted(active):
        cfg = replies[src].config_records[RECORD_KEY_CONFIGS]
        for dst, text in zip(cast(list[int], cfg[Key.DESTINATION_LIST]), cast(list[bytes], cfg[Key.CIPHERTEXT_LIST]),
                             strict=True):
            if dst in forward:
                forward[dst][0].append(src)
                forward[dst][1].append(text)

    def collect(n: int) -> Message:
        content = RecordDict(dict(contents[n].items()))  # the caller's content unchanged
        content.config_records[RECORD_KEY_CONFIGS] = ConfigRecord(
            {Key.STAGE: Stage.COLLECT_MASKED_VECTORS, Key.SOURCE_LIST: forward[n][0],
             Key.CIPHERTEXT_LIST: forward[n][1]})
        return _message(content, n, group)

    replies = _replies(send, [collect(n) for n in sorted(active)], record, Stage.COLLECT_MASKED_VECTORS)
    collected = alive(Stage.COLLECT_MASKED_VECTORS, replies)
    def in_clear(content: RecordDict) -> dict[str, dict[str, Any]]:
        records: list[tuple[str, Mapping[str, Any]]] = [*content.config_records.items(),
                                                        *content.metric_records.items()]
        return {k: dict(v) for k, v in records if k not in (RECORD_KEY_CONFIGS, LAYOUT_RECORD)
                and not k.startswith("fitres.")}

    record.clear = {n: in_clear(replies[n]) for n in sorted(collected)}
    layouts = {n: str(replies[n].config_records[LAYOUT_RECORD]["layout"]) for n in collected}
    if len(set(layouts.values())) != 1:
        raise SecureAggregationError("secure aggregation: the clients' replies hold different arrays (names or "
                                     "shapes): " + "; ".join(f"node {n}: {v}" for n, v in sorted(layouts.items())))
    layout = json.loads(next(iter(layouts.values())))
    if (layout["fraction_bits"], layout["limbs"]) != (codec.fraction_bits, codec.limbs):
        raise SecureAggregationError(f"secure aggregation: the clients encode with {layout['limbs']} limbs at "
                                     f"2^-{layout['fraction_bits']}, the server decodes {codec.limbs} at "
                                     f"2^-{codec.fraction_bits}")
    masked: list[np.ndarray] | None = None
    for n in sorted(collected):
        vec = [bytes_to_ndarray(b) for b in cast(list[bytes], replies[n][RECORD_KEY_CONFIGS][Key.MASKED_PARAMETERS])]
        masked = vec if masked is None else parameters_addition(masked, vec)
    assert masked is not None
    masked = parameters_mod(masked, MODULUS)
    dead = set(sampled) - collected
    record.dropped = sorted(dead & set(keys))

    def unmask(n: int) -> Message:
        cfg = ConfigRecord({Key.STAGE: Stage.UNMASK, Key.ACTIVE_NODE_ID_LIST: sorted(neighbours[n] & collected),
                            Key.DEAD_NODE_ID_LIST: sorted(neighbours[n] & dead & set(keys))})
        return _message(RecordDict({RECORD_KEY_CONFIGS: cfg}), n, group)

    replies = _replies(send, [unmask(n) for n in sorted(collected)], record, Stage.UNMASK)
    alive(Stage.UNMASK, replies)
    pieces: dict[int, list[bytes]] = {}
    for n in sorted(replies):
        cfg = replies[n].config_records[RECORD_KEY_CONFIGS]
        for owner, share in zip(cast(list[int], cfg[Key.NODE_ID_LIST]), cast(list[bytes], cfg[Key.SHARE_LIST]),
                                strict=True):
            pieces.setdefault(int(owner), []).append(share)
    shapes = get_parameters_shape(masked)
    for owner in sorted(collected | set(record.dropped)):
        got = pieces.get(owner, [])
        if len(got) < threshold:
            raise SecureAggregationError(f"secure aggregation: {len(got)} shares of node {owner}'s secret came back, "
                                         f"fewer than the threshold {threshold}: its mask cannot be removed")
        secret = combine_shares(got)
        if owner in collected:  # its private mask
            masked = parameters_subtraction(masked, crypto_masks(secret, MODULUS, shapes))
            continue
        for other in sorted((neighbours[owner] - {owner}) & collected):  # a dropped client's pairwise masks
            key = generate_shared_key(bytes_to_private_key(secret), bytes_to_public_key(keys[other][0]))
            pair = crypto_masks(key, MODULUS, shapes)
            masked = parameters_addition(masked, pair) if owner > other else parameters_subtraction(masked, pair)
    total = parameters_mod(masked, MODULUS)
    factor, limbs = factor_extract(total)
    if int(factor) != len(collected) * TARGET_RANGE:
        raise SecureAggregationError(f"secure aggregation: the weights sum to {int(factor)}, expected "
                                     f"{len(collected)} x {TARGET_RANGE}: a client scaled its reply")
    sums = {name: codec.decode(np.asarray(limb, dtype=np.int64), len(collected), tuple(shape))
            for name, shape, limb in zip(layout["names"], layout["shapes"], limbs, strict=True)}
    return sums, record


def in_process_send(apps: Mapping[int, Callable[[Message], Message]], drop: Callable[[int, str], bool] | None = None
                    ) -> SendAndReceive:
    """A ``send_and_receive`` that delivers each message to ``apps[node](message)`` in this process (the
    tests, and a check of a deployment's arithmetic); ``drop(node, stage)`` true loses the node's reply."""

    def send(messages: Iterable[Message]) -> list[Message]:
        out = []
        for m in messages:
            node = m.metadata.dst_node_id
            stage = str(m.content.config_records[RECORD_KEY_CONFIGS][Key.STAGE])
            if drop is not None and drop(node, stage):
                continue
            out.append(apps[node](m))
        return out

    return send
