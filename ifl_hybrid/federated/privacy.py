"""Differential privacy of a federated run: each client clips and noises its own update, and the run's
privacy spent, from Flower's RDP accountant.

**The mechanism** (``dp_update``, on the client, ``federation.dp-clip`` C > 0 and ``dp-noise`` z > 0):
the client's update ``d = w_client - w_global`` (every trained array; the server-fixed buffers of a
hybrid's linear stage are returned unchanged) is scaled to L2 norm <= C and Gaussian noise of std ``z C``
is added to every coordinate before the reply leaves the robot, seeded by the client's round seed (a
resumed run replays it). So the noise protects each robot's update against the server itself, not only
the released model: each reply is a Gaussian mechanism of noise multiplier z on one client's data
(client-level DP, add-or-remove-one). The server aggregates the noisy updates as usual (no noise of its
own): the released average carries ``sum_c a_c n_c``, std ``z C sqrt(sum_c a_c^2)``, against a
sensitivity of ``C max_c a_c``.

**The accounting** (``privacy_spent``, on the server from the run's round records, Flower's
``RdpAccountant`` over Google's dp-accounting, ``flwr[dp]``):

- ``against_server``: the most-sampled client's replies, each with multiplier z and no sampling
  amplification (the server chooses whom it asks, so sampling hides nothing from it):
  ``SamplingMethod.NO_AMPLIFICATION``, ``NeighboringRelation.ADD_OR_REMOVE_ONE``.
- ``released_model``: what anyone holding the final model can learn: every round a release of
  multiplier ``z sqrt(sum a^2) / max a`` with the round's clients sampled from the population; the
  rounds' uniform fixed-size sampling taken as Poisson sampling at rate m / N (the standard
  approximation; ``SamplingMethod.POISSON``), add-or-remove-one.

Both at ``DP_DELTA`` (1e-5) unless told. Neither counts the round-0 statistics of an identified prior
or a linear stage, which are sent without noise (said in summary.json and docs/robustness.md).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ifl_hybrid.errors import ConfigError, MissingDependencyError
from ifl_hybrid.federated.strategies import clipped_deltas

DP_DELTA = 1e-5
"""The delta every epsilon is reported at."""
NOISE_STREAM = 0x4450
"""Mixed into a client's round seed for its DP noise (independent of its training's random stream)."""


def dp_update(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], clip: float, noise: float,
              seed: int, fixed: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """The client's arrays with their update clipped to L2 norm ``clip`` (over every array but ``fixed``)
    and Gaussian noise of std ``noise x clip`` added to each of its coordinates (seeded by ``seed``); the
    ``fixed`` arrays are ``reference``'s. Dtypes kept (float64 arithmetic)."""
    if not clip > 0:
        raise ConfigError(f"federation.dp-clip must be > 0 for a clipped update, got {clip!r}")
    if noise < 0:
        raise ConfigError(f"federation.dp-noise must be >= 0, got {noise!r}")
    skip = set(fixed)
    trained = {k: reference[k] for k in sorted(reference) if k not in skip}
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, NOISE_STREAM])
    out = {k: np.array(reference[k], copy=True) for k in reference if k in skip}
    for k, d in clipped_deltas(arrays, trained, clip).items():
        if noise > 0:
            d = d + rng.normal(0.0, noise * clip, d.shape)
        out[k] = (np.asarray(reference[k], np.float64) + d).astype(np.asarray(arrays[k]).dtype)
    return out


def _accountant(population: int, sampling: str, delta: float) -> Any:
    try:
        from flwr.serverapp import NeighboringRelation, PrivacyConfig, RdpAccountant, SamplingMethod
        accountant = RdpAccountant(PrivacyConfig(delta, population, NeighboringRelation.ADD_OR_REMOVE_ONE,
                                                 SamplingMethod(sampling)))
    except ImportError as exc:  # dp-accounting is flwr's "dp" extra
        raise MissingDependencyError("the privacy accounting needs dp-accounting: pip install 'flwr[dp]'") from exc
    return accountant


def privacy_spent(rounds: Sequence[Mapping[str, Any]], noise: float, population: int,
                  delta: float = DP_DELTA) -> dict[str, Any]:
    """Epsilon at ``delta`` of a run whose clients noised their updates with multiplier ``noise``.

    ``rounds``: the aggregated rounds' records (``clients``: names, ``weights``: their aggregation
    weights); ``population``: the run's clients. See the module docstring for the two figures."""
    from flwr.serverapp import GaussianPrivacyEvent

    if not noise > 0:
        raise ConfigError(f"privacy accounting needs a noise multiplier > 0, got {noise!r}")
    done = [r for r in rounds if r.get("clients")]
    out: dict[str, Any] = {"delta": delta, "noise_multiplier": float(noise), "population": int(population),
                           "rounds": len(done), "round0_statistics": "not counted: sent without noise"}
    if not done:
        return out | {"against_server": {"epsilon": 0.0}, "released_model": {"epsilon": 0.0}}
    quiet = logging.getLogger("absl")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # dp-accounting logs each fractional order it drops
    try:
        counts: dict[str, int] = {}
        for r in done:
            for c in r["clients"]:
                counts[c] = counts.get(c, 0) + 1
        most = max(counts.values())
        server = _accountant(1, "no-amplification", delta)
        server.compose(GaussianPrivacyEvent(float(noise), 1, 1), most)
        released = _accountant(population, "poisson", delta)
        multipliers = []
        for r in done:
            w = np.asarray(r["weights"], float)
            z = float(noise * np.sqrt(np.sum(w * w)) / np.max(w))
            multipliers.append(z)
            released.compose(GaussianPrivacyEvent(z, len(w), population), 1)
        s, m = server.get_privacy_spent(delta), released.get_privacy_spent(delta)
    finally:
        quiet.setLevel(level)
    out["against_server"] = {"epsilon": s.epsilon, "releases": most, "optimal_order": s.optimal_order,
                             "model": "each reply of the most-sampled client, multiplier z, no amplification "
                                      "(the server picks the clients), add-or-remove-one"}
    out["released_model"] = {"epsilon": m.epsilon, "releases": len(done), "optimal_order": m.optimal_order,
                             "multiplier_range": [min(multipliers), max(multipliers)],
                             "model": "each round's average, multiplier z sqrt(sum a^2) / max a, its clients "
                                      "taken as Poisson-sampled at rate m / N, add-or-remove-one"}
    return out
