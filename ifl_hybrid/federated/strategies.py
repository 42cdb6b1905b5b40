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

Options against faulty or adversarial clients (all off by default but the weight cap of
the cube strategies; see docs/robustness.md), applied in this order by ``aggregate``:

- ``cap_weights``: no client's weight above ``max_weight`` times the equal share 1/C
  (water-filling: the excess goes to the others in proportion to their weights);
- ``clip_update`` (``dp_clip`` C > 0): each update w_c - w_global scaled to norm <= C (the
  clients of a DP run have clipped and noised their own updates already, privacy.py; the server's
  clip bounds what a client that did not can do);
- ``robust``: ``none`` (the weighted average), ``trimmed-mean`` (per coordinate, drop the
  floor(trim C) lowest and highest values, weighted average of the rest with their weights
  renormalised) or ``median`` (per coordinate, the weighted median);

The server's own step (``server_step``, FedAvgM; ``server-lr`` and ``server-momentum``, off by default)
treats the round's aggregate as a pseudo-gradient: d = w_agg - w_global, v <- beta v + d,
w_global <- w_global + eta v (eta = 1, beta = 0: the aggregate itself).

Drift correction (``federation.drift-correction = "scaffold"``; SCAFFOLD, Karimireddy et al. 2020): each
client adds c - c_i to every local gradient, c_i its own mean gradient of the last round it trained and
c = ``mean_control`` of the last round's clients, the same weights as the average; the correction turns a
client's local steps toward the fleet's gradient, so clients with other motions stop pulling apart.

Everything the server decides is derived from (run seed, round, client index), so a
resumed run replays the same choices from the round number alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ifl_hybrid.config.federation import CUBE_STRATEGIES, check_robust, check_strategy
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.fedcube import PAPER_HIGH, PAPER_LOW, fedcube_weights

CUBE_CAP = 2.0
"""Default weight cap of FedCube and FedCubeNQ, a multiple of the equal share 1/C (docs/robustness.md)."""


@dataclass(frozen=True, eq=False)
class ClientUpdate:
    """One client's reply in a round.

    Attributes:
        name: the client's name (pool client or robot); index: its place in the pool order.
        arrays: the trained weights, name -> array (the model's state dict as numpy).
        windows: training windows it trained on (Q_c).
        cube: its bounding cube, shape (2, 3) (min corner, max corner), m, in the arm's base frame.
        metrics: anything else it reported (train loss, seconds, ...).
        control: with drift correction, its control variate c_i (its loss's mean gradient over the round, by
            parameter name); None without.
    """

    name: str
    index: int
    arrays: Mapping[str, np.ndarray]
    windows: int
    cube: np.ndarray
    metrics: Mapping[str, Any] = field(default_factory=dict)
    control: Mapping[str, np.ndarray] | None = None


def weight_cap(strategy: str, max_weight: float) -> float:
    """The weight cap as a multiple of the equal share (0: none): ``max_weight`` (``federation.max-weight``);
    -1 (its default): ``CUBE_CAP`` for the cube strategies, none for FedAvg and FedProx."""
    m = float(max_weight)
    return (CUBE_CAP if check_strategy(strategy) in CUBE_STRATEGIES else 0.0) if m < 0 else m


def aggregation_weights(strategy: str, windows: Sequence[float] | np.ndarray, cubes: np.ndarray | None = None,
                        *, low: float = PAPER_LOW, high: float = PAPER_HIGH,
                        labels: Sequence[str] | None = None) -> np.ndarray:
    """Weights a_c of a round's clients, shape (C,), summing to 1.

    Args:
        strategy: fedavg | fedprox | fedcube | fedcubenq.
        windows: training windows per client, shape (C,).
        cubes: (C, 2, 3) bounding cubes (needed by fedcube and fedcubenq), m.
        low: lower end of the cube-weight range (paper and published code: 0.1).
        high: upper end of the cube-weight range (paper 1; the published code's 0.1 + 1/9).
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


def round_weights(strategy: str, updates: Sequence[ClientUpdate], *, low: float = PAPER_LOW, high: float = PAPER_HIGH,
                  max_weight: float = 0.0) -> np.ndarray:
    """The weights a_c of a round's clients in the given order, shape (C,): the strategy's
    (``aggregation_weights``, from their windows and cubes), capped at ``max_weight`` times the equal share
    (0: no cap; ``cap_weights``)."""
    cubes = np.stack([np.asarray(u.cube, float).reshape(2, 3) for u in updates])
    w = aggregation_weights(strategy, [u.windows for u in updates], cubes, low=low, high=high,
                            labels=[u.name for u in updates])
    return cap_weights(w, max_weight / len(updates)) if max_weight > 0 else w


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
    update_norms: tuple[float, ...] = ()


def aggregate(strategy: str, updates: Sequence[ClientUpdate], *, low: float = PAPER_LOW,
              high: float = PAPER_HIGH, max_weight: float = 0.0, robust: str = "none", trim: float = 0.25,
              reference: Mapping[str, np.ndarray] | None = None, dp_clip: float = 0.0,
              frozen: Sequence[str] = ()) -> Aggregate:
    """The global arrays of a round from its clients' updates (sorted by client index first,
    so the float summation order never depends on the order replies arrived in).

    ``max_weight`` (0: no cap), ``robust``, ``trim`` and ``dp_clip`` as in the module docstring;
    ``reference``: the global arrays the round started from (needed by ``dp_clip``, ``frozen`` and reported
    update norms); ``frozen``: arrays the server fixed (a hybrid's linear stage), kept as in ``reference``
    whatever the clients sent."""
    ups = sorted(updates, key=lambda u: (u.index, u.name))
    if not ups:
        raise ConfigError("no client updates to aggregate")
    names = [u.name for u in ups]
    w = round_weights(strategy, ups, low=low, high=high, max_weight=max_weight)
    arrays = [u.arrays for u in ups]
    norms: tuple[float, ...] = ()
    if reference is not None:
        norms = tuple(_norm({k: np.asarray(a[k], np.float64) - np.asarray(v, np.float64) for k, v in reference.items()})
                      for a in arrays)
    if dp_clip > 0:
        if reference is None:
            raise ConfigError("dp-clip needs the round's global arrays (reference)")
        arrays = [clip_update(a, reference, dp_clip) for a in arrays]
    key = check_robust(robust)
    if key == "none":
        out = weighted_average(arrays, w)
    elif key == "trimmed-mean":
        out = _coordinatewise(arrays, w, lambda x, ww: weighted_trimmed_mean(x, ww, trim))
    else:
        out = _coordinatewise(arrays, w, weighted_median)
    for k in frozen:  # fixed by the server (a hybrid's linear stage): never averaged or clipped
        if reference is None or k not in reference:
            raise ConfigError(f"frozen array {k!r} needs the round's global arrays (reference)")
        out[k] = np.array(reference[k], copy=True)
    return Aggregate(out, w, tuple(names), norms)


def server_step(reference: Mapping[str, np.ndarray], aggregated: Mapping[str, np.ndarray],
                velocity: Mapping[str, np.ndarray], *, lr: float, momentum: float,
                frozen: Sequence[str] = ()) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The server's momentum step on a round's aggregate (FedAvgM; Hsu, Qi and Brown 2019).

    d = aggregated - reference (the round's averaged update), v' = momentum v + d (v: ``velocity``, zeros
    where it has no entry yet), w' = reference + lr v'; float64 arithmetic, cast to the reference's dtype.
    ``frozen`` arrays (a hybrid's linear stage) stay as in ``reference`` and get no velocity.
    Returns (w', v'); lr = 1 with momentum = 0 returns the aggregate unchanged and no velocity."""
    if lr == 1 and momentum == 0:
        return dict(aggregated), {}
    fixed = set(frozen)
    arrays: dict[str, np.ndarray] = {}
    vel: dict[str, np.ndarray] = {}
    for k, ref in reference.items():
        r = np.asarray(ref)
        if k in fixed:
            arrays[k] = np.array(r, copy=True)
            continue
        d = np.asarray(aggregated[k], np.float64) - r.astype(np.float64)
        v = momentum * np.asarray(velocity[k], np.float64) + d if k in velocity else d
        vel[k] = v
        arrays[k] = (r.astype(np.float64) + lr * v).astype(r.dtype)
    return arrays, vel


def mean_control(agg: Aggregate, updates: Sequence[ClientUpdate]) -> dict[str, np.ndarray]:
    """SCAFFOLD's c of a round: the aggregated clients' control variates weighted as their weights were
    (``agg.weights``, in ``agg.clients`` order), so c is the mean gradient of the objective the strategy's
    average follows (FedAvg: windows; the cube strategies: cube overlap). Every update named in ``agg``
    needs its ``control``."""
    by_name = {u.name: u.control for u in updates}
    controls = [by_name[n] for n in agg.clients]
    if any(c is None for c in controls):
        raise ConfigError("drift correction: an aggregated reply carries no control variate")
    return weighted_average([dict(c) for c in controls if c is not None], agg.weights)


def cap_weights(weights: Sequence[float] | np.ndarray, cap: float) -> np.ndarray:
    """Weights (summing to 1) with none above ``cap``: each capped one is set to ``cap`` and the
    excess shared by the others in proportion to their weights, repeated until none exceeds it
    (water-filling). ``cap`` >= 1 / C (else no weights summing to 1 fit under it)."""
    a = np.asarray(weights, dtype=float)
    a = a / a.sum()
    if cap * a.shape[0] < 1 - 1e-12:
        raise ConfigError(f"a weight cap of {cap:g} cannot hold {a.shape[0]} weights summing to 1")
    capped = np.zeros(a.shape, dtype=bool)
    while True:
        free = ~capped
        rest = 1.0 - cap * capped.sum()
        w = np.where(capped, cap, a * rest / a[free].sum() if free.any() else 0.0)
        over = free & (w > cap * (1 + 1e-12))
        if not over.any():
            return w
        capped |= over


def _norm(arrays: Mapping[str, np.ndarray]) -> float:
    return float(np.sqrt(sum(float(np.sum(np.square(np.asarray(v, np.float64)))) for v in arrays.values())))


def clipped_deltas(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], clip: float
                   ) -> dict[str, np.ndarray]:
    """The update (w - w_ref) min(1, clip / ||w - w_ref||_2) of every array of ``reference`` (the norm over
    all of them), float64."""
    delta = {k: np.asarray(arrays[k], np.float64) - np.asarray(v, np.float64) for k, v in reference.items()}
    n = _norm(delta)
    scale = min(1.0, clip / n) if n > 0 else 1.0
    return {k: scale * d for k, d in delta.items()}


def clip_update(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], clip: float
                ) -> dict[str, np.ndarray]:
    """w_ref + (w - w_ref) min(1, clip / ||w - w_ref||_2) (norm over all arrays), in the arrays' dtypes."""
    return {k: (np.asarray(reference[k], np.float64) + d).astype(np.asarray(arrays[k]).dtype)
            for k, d in clipped_deltas(arrays, reference, clip).items()}


def weighted_trimmed_mean(x: np.ndarray, w: np.ndarray, trim: float) -> np.ndarray:
    """Per column of x (C, P): drop the floor(trim C) smallest and largest values, weighted mean of
    the rest with their weights w (C,) renormalised; shape (P,)."""
    c = x.shape[0]
    cut = int(np.floor(trim * c))
    if not 0 <= trim < 0.5 or c - 2 * cut < 1:
        raise ConfigError(f"trim must be in [0, 0.5) and leave a client, got {trim} with {c} clients")
    order = np.argsort(x, axis=0, kind="stable")
    xs = np.take_along_axis(x, order, axis=0)[cut:c - cut]
    ws = np.asarray(w, float)[order][cut:c - cut]
    return np.sum(xs * ws, axis=0) / np.sum(ws, axis=0)


def weighted_median(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per column of x (C, P) the weighted median with weights w (C,): the smallest value whose
    cumulative weight reaches half the total; the mean of it and the next when it is exactly half
    (so equal weights give numpy's median); shape (P,)."""
    order = np.argsort(x, axis=0, kind="stable")
    xs = np.take_along_axis(x, order, axis=0)
    ws = np.asarray(w, float)[order]
    cum = np.cumsum(ws, axis=0) / np.sum(ws, axis=0)
    i = np.argmax(cum >= 0.5 - 1e-12, axis=0)
    cols = np.arange(x.shape[1])
    lo = xs[i, cols]
    tie = np.abs(cum[i, cols] - 0.5) <= 1e-12
    hi = xs[np.minimum(i + 1, x.shape[0] - 1), cols]
    return np.where(tie, 0.5 * (lo + hi), lo)


def _coordinatewise(arrays: Sequence[Mapping[str, np.ndarray]], weights: np.ndarray, fn: Any
                    ) -> dict[str, np.ndarray]:
    out = {}
    for k in arrays[0]:
        ref = np.asarray(arrays[0][k])
        x = np.stack([np.asarray(a[k], np.float64).reshape(-1) for a in arrays])
        out[k] = np.asarray(fn(x, np.asarray(weights, float))).reshape(ref.shape).astype(ref.dtype)
    return out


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
