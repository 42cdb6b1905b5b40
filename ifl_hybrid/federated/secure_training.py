"""Training rounds under secure aggregation: the server learns the round's weighted sum of updates, never one.

A plain round's server receives every sampled client's weights ``w_c`` and averages them,
``w = sum_c a_c w_c``. A secure round (``federation.secure-aggregation``) gets the same average
from a sum it can only see whole (SecAgg+, secure_aggregation.py):

1. **describe** (a ``query.describe`` message, no training): each sampled client answers the round's
   training windows ``Q_c`` and bounding cube, which a plain reply carries anyway; the server checks
   the cubes and windows as it checks a plain reply's (validation.py) and computes the weights ``a_c``
   of the run's strategy (FedAvg's windows, FedCube's or FedCubeNQ's cubes, the weight cap);
2. **collect**: each client gets the global weights and every client's ``a_c`` by name, checks
   them (``check_secure_weights``), trains, checks its own update as the server would check a plain
   reply (names, shapes, finite values, ``max-update-norm``), and sends ``a_c (w_c - w)``
   (``weighted_update``, every trained array; the server-fixed ones are left out) as the codec's
   limbs; its round metrics (loss, seconds, validation MAE) go in clear;
3. **unmask**: the server decodes ``S = sum_{c in C'} a_c (w_c - w)`` over the clients ``C'``
   whose vectors arrived and sets ``w' = w + S / sum_{c in C'} a_c`` (``apply_weighted_sum``): the
   weighted average of the survivors, as a plain round that lost the same clients would give.

What a secure round cannot do, and so refuses (``FederationConfig``): robust aggregation (median,
trimmed mean), the server's DP clip (each client clips its own, privacy.py), saved replies and the
batched trainer; per-reply checks become the clients' own. **The weight checks**: a server that sent
every client but one a weight near 0 would read that one's update from the sum. So each client refuses
a weight below ``secure-min-weight`` times the equal share ``1 / C`` (``C``: the clients in the sum,
as SecAgg+'s setup declared them) or above the run's weight cap times it, and a weight list that is
not ``C`` non-negative weights summing to 1 with its own name in it: the others then hold at least
``(C - 1) m / C`` of the sum (``m`` the minimum), and with a cap ``k`` at least ``1 - k / C``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from ifl_hybrid.errors import ConfigError

WEIGHT_TOLERANCE = 1e-9
"""Slack of the weight checks (the weights travel as JSON floats: exact to 1e-16)."""


def check_secure_weights(name: str, weights: Mapping[str, float], clients: int, min_share: float,
                         cap: float) -> float:
    """A client's own weight, after its checks of the list the server sent (ConfigError ``refused: ...``).

    Args:
        name: this client's name.
        weights: every summed client's weight, by name.
        clients: the clients in the sum (SecAgg+'s sample number, which the setup stage declared).
        min_share: the least weight accepted, a fraction of the equal share 1 / clients.
        cap: the most, a multiple of the equal share (0: no cap).
    """
    if name not in weights:
        raise ConfigError(f"{name}: refused: the secure round's weights name {sorted(weights)}, not this client")
    w = np.array([float(v) for v in weights.values()])
    if len(w) != clients:
        raise ConfigError(f"{name}: refused: {len(w)} weights for a secure sum of {clients} clients")
    if not (np.all(np.isfinite(w)) and np.all(w >= 0) and abs(w.sum() - 1.0) <= WEIGHT_TOLERANCE):
        raise ConfigError(f"{name}: refused: the secure round's weights are not non-negative and summing to 1 "
                          f"({w.tolist()})")
    own, share = float(weights[name]), 1.0 / clients
    if own < min_share * share - WEIGHT_TOLERANCE:
        raise ConfigError(f"{name}: refused: its weight {own:.4g} is below secure-min-weight {min_share:g} x the "
                          f"equal share 1/{clients} (a server isolating another client gives the rest tiny weights)")
    if cap > 0 and own > cap * share + WEIGHT_TOLERANCE:
        raise ConfigError(f"{name}: refused: its weight {own:.4g} is above the weight cap {cap:g} x the equal "
                          f"share 1/{clients} (a server isolating this client's update gives it the largest weight)")
    return own


def weighted_update(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], weight: float,
                    fixed: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """``weight x (arrays[k] - reference[k])`` for every array of ``reference`` but ``fixed``, float64 (what a
    client sends into a secure sum)."""
    skip = set(fixed)
    return {k: float(weight) * (np.asarray(arrays[k], np.float64) - np.asarray(v, np.float64))
            for k, v in sorted(reference.items()) if k not in skip}


def apply_weighted_sum(reference: Mapping[str, np.ndarray], sums: Mapping[str, np.ndarray], total_weight: float,
                       fixed: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """The new global arrays ``reference + sums / total_weight`` (the survivors' weighted average), in the
    reference's dtypes; ``fixed`` arrays are the reference's. ConfigError when the sums' names are not the
    trained arrays', or the total weight is not positive."""
    skip = set(fixed)
    trained = sorted(k for k in reference if k not in skip)
    if sorted(sums) != trained:
        raise ConfigError(f"the secure sum holds arrays {sorted(sums)}, the model trains {trained}")
    if not total_weight > 0:
        raise ConfigError(f"the secure round's surviving clients weigh {total_weight!r} in all")
    out = {k: np.array(v, copy=True) for k, v in reference.items()}
    for k in trained:
        ref = np.asarray(reference[k])
        s = np.asarray(sums[k], np.float64)
        if s.shape != ref.shape:
            raise ConfigError(f"the secure sum's array {k!r} has shape {s.shape}, the model {ref.shape}")
        out[k] = (ref.astype(np.float64) + s / float(total_weight)).astype(ref.dtype)
    return out
