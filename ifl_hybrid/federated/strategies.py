"""The four aggregation strategies and the round plan, as plain functions (no Flower here).

Every round the server (``server_app.py``) samples clients with ``sample_clients``,
sends each its seed (``client_seed``) and, in online-learning mode, how many of its
K segments it may use (``segments_used``); it then aggregates the replies with
``aggregate``: one weighted average of the clients' arrays,

    w_global = sum_c a_c w_c,   sum_c a_c = 1,

with the weights a_c of ``aggregation_weights``:

- ``fedavg``: a_c = Q_c / sum Q (Q_c: the client's training windows; paper eq. 2);
- ``fedprox``: the same aggregation; the clients add mu / 2 ||w - w_global||^2 to their loss;
- ``fedcube``: a_c proportional to T_c * Q_c (T_c the cube weight of ``fedcube_weights``);
- ``fedcubenq``: a_c = T_c / sum T (paper eq. 4), recomputed over each round's clients.

Everything the server decides is derived from (run seed, round, client index), so a
resumed run replays the same choices from the round number alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.fedcube import PAPER_HIGH, PAPER_LOW, fedcube_weights

STRATEGIES = ("fedavg", "fedprox", "fedcube", "fedcubenq")
CUBE_STRATEGIES = ("fedcube", "fedcubenq")


def check_strategy(name: str) -> str:
    """The strategy name, lower case; ConfigError naming the known ones otherwise."""
    key = str(name).lower()
    if key not in STRATEGIES:
        raise ConfigError(f"unknown strategy {name!r}; strategies: {', '.join(STRATEGIES)}")
    return key


@dataclass(frozen=True, eq=False)
class ClientUpdate:
    """One client's reply in a round.

    Attributes:
        name: the client's name (pool client or robot); index: its place in the pool order.
        arrays: the trained weights, name -> array (the model's state dict as numpy).
        windows: training windows it trained on (Q_c).
        cube: its bounding cube, shape (2, 3) (min corner, max corner), m, in the arm's base frame.
        metrics: anything else it reported (train loss, seconds, ...).
    """

    name: str
    index: int
    arrays: Mapping[str, np.ndarray]
    windows: int
    cube: np.ndarray
    metrics: Mapping[str, Any] = field(default_factory=dict)


def aggregation_weights(strategy: str, windows: Sequence[float] | np.ndarray, cubes: np.ndarray | None = None,
                        *, low: float = PAPER_LOW, high: float = PAPER_HIGH,
                        labels: Sequence[str] | None = None) -> np.ndarray:
    """Weights a_c of a round's clients, shape (C,), summing to 1.

    Args:
        strategy: fedavg | fedprox | fedcube | fedcubenq.
        windows: training windows per client, shape (C,).
        cubes: (C, 2, 3) bounding cubes (needed by fedcube and fedcubenq), m.
        low, high: the cube-weight range (paper 0.1, 1; the published code's 0.1, 0.1 + 1/9).
        labels: client names for error messages.
    """
    key = check_strategy(strategy)
    q = np.asarray(windows, dtype=float)
    names = list(labels) if labels is not None else [f"client {i}" for i in range(q.shape[0])]
    if q.ndim != 1 or q.shape[0] == 0:
        raise ConfigError(f"windows must be a non-empty 1-D sequence, got shape {q.shape}")
    bad = [names[i] for i in np.flatnonzero(~(np.isfinite(q) & (q > 0)))]
    if bad:
        raise ConfigError(f"every client must report > 0 training windows; {', '.join(bad)} did not")
    if key in CUBE_STRATEGIES:
        if cubes is None:
            raise ConfigError(f"{key} needs each client's bounding cube")
        return fedcube_weights(np.asarray(cubes, float), q if key == "fedcube" else None, low, high, labels=names)
    return q / q.sum()


def weighted_average(arrays: Sequence[Mapping[str, np.ndarray]], weights: Sequence[float] | np.ndarray
                     ) -> dict[str, np.ndarray]:
    """sum_c weights[c] * arrays[c][k] for every key k, accumulated in float64, cast back to the input dtype."""
    w = np.asarray(weights, dtype=np.float64)
    if len(arrays) != w.shape[0] or not len(arrays):
        raise ConfigError(f"{len(arrays)} clients' arrays but {w.shape[0]} weights")
    keys = list(arrays[0])
    for i, a in enumerate(arrays[1:], start=1):
        if list(a) != keys:
            raise ConfigError(f"client {i} sent arrays {sorted(a)}, client 0 sent {sorted(keys)}")
    out = {}
    for k in keys:
        ref = np.asarray(arrays[0][k])
        acc = np.zeros(ref.shape, dtype=np.float64)
        for wi, a in zip(w, arrays, strict=True):
            ai = np.asarray(a[k])
            if ai.shape != ref.shape:
                raise ConfigError(f"array {k!r}: shapes {ref.shape} and {ai.shape} differ between clients")
            acc += wi * ai.astype(np.float64)
        out[k] = acc.astype(ref.dtype)
    return out


@dataclass(frozen=True, eq=False)
class Aggregate:
    """A round's result: the new global arrays and each client's weight (in ``clients`` order)."""

    arrays: dict[str, np.ndarray]
    weights: np.ndarray
    clients: tuple[str, ...]


def aggregate(strategy: str, updates: Sequence[ClientUpdate], *, low: float = PAPER_LOW,
              high: float = PAPER_HIGH) -> Aggregate:
    """The global arrays of a round from its clients' updates (sorted by client index first,
    so the float summation order never depends on the order replies arrived in)."""
    ups = sorted(updates, key=lambda u: (u.index, u.name))
    if not ups:
        raise ConfigError("no client updates to aggregate")
    names = [u.name for u in ups]
    cubes = np.stack([np.asarray(u.cube, float).reshape(2, 3) for u in ups])
    w = aggregation_weights(strategy, [u.windows for u in ups], cubes, low=low, high=high, labels=names)
    return Aggregate(weighted_average([u.arrays for u in ups], w), w, tuple(names))


# ---------------------------------------------------------------------- round plan
def sample_clients(n_clients: int, per_round: int, seed: int, server_round: int) -> np.ndarray:
    """Pool indices of the clients of a round, sorted, shape (per_round,): drawn without
    replacement by ``numpy.random.default_rng([seed, round])``."""
    if not 1 <= per_round <= n_clients:
        raise ConfigError(f"clients per round must be in [1, {n_clients}] (the pool size), got {per_round}")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(server_round)])
    return np.sort(rng.choice(n_clients, size=per_round, replace=False))


def client_seed(seed: int, server_round: int, index: int) -> int:
    """The training seed of client ``index`` in ``server_round`` (shuffling of its windows)."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(server_round), int(index)]).generate_state(1)[0])


def selection_counts(n_clients: int, per_round: int, seed: int, through_round: int) -> np.ndarray:
    """How often each client was sampled in rounds 1 .. through_round, shape (n_clients,)."""
    counts = np.zeros(n_clients, dtype=np.int64)
    for r in range(1, int(through_round) + 1):
        counts[sample_clients(n_clients, per_round, seed, r)] += 1
    return counts


def segments_used(n_clients: int, per_round: int, seed: int, server_round: int, segments: int) -> np.ndarray:
    """Online learning: segments (of K = ``segments``) each client holds in ``server_round``:
    its selections so far, this round included, capped at K; shape (n_clients,)."""
    return np.minimum(selection_counts(n_clients, per_round, seed, server_round), int(segments))
