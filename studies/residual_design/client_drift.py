"""How much a federated run's client updates agree: one more round of every client from the run's final
global weights, each by its own ``train_round`` (the round a next round would send it), then

- the mean pairwise cosine of the updates d_c = w_c - w (the trained arrays; the linear stage's frozen
  buffers left out): 1 if every client pulls the same way, 0 if orthogonal, < 0 if they conflict;
- ||mean_c d_c|| / mean_c ||d_c||: how far the plain average moves against one client (1 / sqrt(C) for C
  orthogonal updates of equal norm);
- the same cosine for one client trained from the same weights with three other shuffle seeds: what
  a client's update varies by without another client's data (its own SGD noise).

    PYTHONPATH=$PWD python studies/residual_design/client_drift.py RUN --out RUN_DRIFT.json

RUN: a finished ``federate`` run folder (config.json, state.npz, prior_fit.json when identified), read
only; run from the folder its config's data-dir is relative to.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.config import RunConfig
from ifl_hybrid.federated.coordinator import Coordinator
from ifl_hybrid.federated.local import train_round
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.federated.state import load_state
from ifl_hybrid.provenance import run_metadata

SEEDS = (101, 202, 303)


def mean_pairwise_cosine(d: np.ndarray) -> float:
    """Mean cosine over the distinct pairs of the rows of d, shape (C, P)."""
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    c = u @ u.T
    n = d.shape[0]
    return float((c.sum() - np.trace(c)) / (n * (n - 1)))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    saved = json.loads((args.run / "config.json").read_text())["config"]
    state = load_state(args.run)
    with tempfile.TemporaryDirectory() as scratch:  # the coordinator's own files go here, never into RUN
        cfg = RunConfig.from_mapping(saved, str(args.run / "config.json"), federated=True)
        cfg = cfg.with_tables(federation={"out": scratch})
        coord = Coordinator(cfg)
        fit = args.run / "prior_fit.json"
        if fit.is_file():
            coord.set_prior_fit(json.loads(fit.read_text()))
        pool = build_pool(cfg.fed.pool, cfg.fed.data_dir)
        coord.names = [c.name for c in pool.clients]
        g = state.arrays
        keys = [k for k in g if k not in set(coord.frozen_arrays())]

        def update(arrays: dict[str, np.ndarray]) -> np.ndarray:
            return np.concatenate([(np.asarray(arrays[k], np.float64) - np.asarray(g[k], np.float64)).ravel()
                                   for k in keys])

        plan = coord.plan(state.round + 1)
        d = np.stack([update(train_round(task, pool.clients[i], g).arrays) for i, task in plan])
        i0, t0 = plan[0]
        seeds = np.stack([update(train_round(replace(t0, seed=s), pool.clients[i0], g).arrays) for s in SEEDS])
    norms = np.linalg.norm(d, axis=1)
    mean = d.mean(axis=0)
    res = {"provenance": run_metadata(), "run": str(args.run), "after_round": state.round,
           "clients": [pool.clients[i].name for i, _ in plan], "trained_weights": int(d.shape[1]),
           "update_norms": norms.round(4).tolist(), "mean_pairwise_cosine": mean_pairwise_cosine(d),
           "norm_of_mean_over_mean_norm": float(np.linalg.norm(mean) / norms.mean()),
           "orthogonal_reference": float(1 / np.sqrt(d.shape[0])),
           "cosine_to_mean": (d @ mean / (norms * np.linalg.norm(mean))).round(3).tolist(),
           "one_client_across_seeds": {"client": pool.clients[i0].name, "seeds": list(SEEDS),
                                       "mean_pairwise_cosine": mean_pairwise_cosine(seeds)}}
    write_json_atomic(args.out, res)
    print(json.dumps({k: v for k, v in res.items() if k != "provenance"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
