"""How much FedCubeNQ weight a client buys by lying about its cube, with and without the bounds.

Pure computation (no Flower, no training): the honest cubes of pool ``all`` (each client's
forward-kinematics box over its training rows), every round of 4 clients of a seeded run
(``sample_clients``); in each round one client, the attacker, sends in turn:

- ``honest``: its own cube;
- ``tiny-far``: a 1 cm cube 3 m in front of the arm (outside its reach);
- ``flat-far``: a zero-volume square (0.2 x 0.2 x 0 m) far away: today's code fails the round;
- ``tiny-inside``: a 1 cm cube inside the reachable box, away from every honest cube;
- ``huge``: the whole reachable box (overlaps everyone: pushes the others' scores down).

For each it reports the attacker's FedCubeNQ weight (mean and max over rounds, as a
multiple of the equal share 1/4) under: the paper's rule (no checks), the cube checks
(``validation.check_cube``: finite, min < max, volume floor, inside the reachable box; a
rejected cube drops the client from the round: weight 0), and the checks plus the weight
cap (``strategies.cap_weights``, ``max-weight`` x the equal share). It also reports how
often an honest round has a client above the cap (the cost of the cap for honest runs).

    python benchmarks/bench_forged_cube.py --data data/quick [--rounds 200] [--cap 2]
"""

from __future__ import annotations

import argparse

import numpy as np

from ifl_hybrid.config.federation import DEFAULT_MIN_VOLUME, FederationConfig
from ifl_hybrid.errors import InvalidCubeError
from ifl_hybrid.federated.fedcube import fedcube_weights
from ifl_hybrid.federated.local import LocalTask, client_cube, client_split, load_arm_cached
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.federated.strategies import cap_weights, sample_clients
from ifl_hybrid.federated.validation import arm_reachable_box, check_cube
from ifl_hybrid.models.hybrid import ModelConfig
from ifl_hybrid.robot import RobotSpec


def honest_cubes(data: str, pool: str) -> tuple[list[str], np.ndarray]:
    """Each pool client's cube (C, 2, 3), m, as it would send it (all its training rows)."""
    task = LocalTask(model=ModelConfig("brnn", hidden=1).to_dict(),
                     federation=FederationConfig(validate=False).to_dict())
    arm = load_arm_cached(RobotSpec())
    clients = build_pool(pool, data).clients
    return [c.name for c in clients], np.stack([client_cube(arm, client_split(task, c).train.q, c.name)
                                                for c in clients])


def forged(kind: str, honest: np.ndarray, box: np.ndarray) -> np.ndarray:
    if kind == "honest":
        return honest
    if kind == "tiny-far":
        return np.array([[3.0, 0.0, 0.0], [3.01, 0.01, 0.01]])
    if kind == "flat-far":
        return np.array([[3.0, 0.0, 0.0], [3.2, 0.2, 0.0]])
    if kind == "huge":
        return box.copy()
    if kind == "tiny-inside":  # a corner of the reachable box: no honest cube reaches it
        lo = box[0] + 0.06
        return np.stack([lo, lo + 0.01])
    raise ValueError(kind)


def attacker_weight(cubes: np.ndarray, att: int, box: np.ndarray | None, min_volume: float, cap: float
                    ) -> float:
    """The attacker's weight in one round (0 when its cube is rejected; nan when the round fails)."""
    if box is not None and check_cube(cubes[att], box, min_volume) is not None:
        return 0.0
    try:
        w = fedcube_weights(cubes)
    except InvalidCubeError:
        return float("nan")
    if cap > 0:
        w = cap_weights(w, cap / len(w))
    return float(w[att])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--pool", default="all")
    p.add_argument("--rounds", type=int, default=200)
    p.add_argument("--per-round", type=int, default=4)
    p.add_argument("--cap", type=float, default=2.0, help="max-weight, times the equal share")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    names, cubes = honest_cubes(a.data, a.pool)
    box = arm_reachable_box(RobotSpec())
    vols = np.prod(cubes[:, 1] - cubes[:, 0], axis=1)
    inside = sum(check_cube(c, box, DEFAULT_MIN_VOLUME) is None for c in cubes)
    print(f"pool {a.pool}: {len(names)} clients; honest cube volumes {vols.min():.3g} .. {vols.max():.3g} m^3; "
          f"{inside}/{len(names)} pass the checks; reachable box {np.round(box, 3).tolist()} m")
    k = a.per_round
    share = 1.0 / k
    rounds = [sample_clients(len(names), k, a.seed, r) for r in range(1, a.rounds + 1)]
    honest_max = [float(fedcube_weights(cubes[idx]).max()) for idx in rounds]
    over = np.mean([m > a.cap * share + 1e-12 for m in honest_max])
    print(f"honest rounds: largest weight per round mean {np.mean(honest_max) / share:.2f}, max "
          f"{np.max(honest_max) / share:.2f} x the equal share; {100 * over:.0f} % of rounds have a client above "
          f"the cap {a.cap:g} x")
    print()
    print(f"attacker's FedCubeNQ weight, x the equal share 1/{k} (mean / max over {a.rounds} rounds, "
          "the first sampled client attacking)")
    print(f"| forged cube | paper rule (no checks) | cube checks | checks + cap {a.cap:g} x |")
    print("|---|---|---|---|")
    for kind in ("honest", "tiny-far", "flat-far", "tiny-inside", "huge"):
        cols = []
        for box_, cap in ((None, 0.0), (box, 0.0), (box, a.cap)):
            ws = []
            for idx in rounds:
                c = cubes[idx].copy()
                c[0] = forged(kind, c[0], box)
                ws.append(attacker_weight(c, 0, box_, DEFAULT_MIN_VOLUME, cap))
            w = np.array(ws)
            failed = int(np.isnan(w).sum())
            cols.append(f"round fails ({failed}/{len(w)})" if failed else
                        f"{np.mean(w) / share:.2f} / {np.max(w) / share:.2f}")
        print(f"| {kind} | " + " | ".join(cols) + " |")


if __name__ == "__main__":
    main()
