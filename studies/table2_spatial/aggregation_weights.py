"""How different are FedAvg's and FedCubeNQ's aggregation weights in seed-paired runs, and does it show?

A seed fixes the client schedule and the initial weights, so run ``seed k`` of FedAvg and of
FedCubeNQ sample the same four clients every round and differ only in how they weigh them
(FedAvg: by windows; FedCubeNQ: by workspace-cube overlap). From each pair's metrics.csv:

- ``weight_l1``: sum_k |w_k(FedCubeNQ) - w_k(FedAvg)| per round (0: identical, 2: disjoint), mean over
  rounds and seeds;
- ``small_share``: the weight both give the round's clients with fewer windows than the pool's
  median client (the spiral clients), mean over rounds;
- ``update_norm``: the clients' mean ||w_local - w_global|| (the drift the weights average), each;
- ``ratio``: test MAE FedCubeNQ / FedAvg per seed, and the correlation of the per-seed ratio with the
  per-seed mean weight_l1.

    PYTHONPATH=$PWD python studies/table2_spatial/aggregation_weights.py [--profile paper-steps-short]
        [--pair all-fresh/fedavg/brnn all-fresh/fedcubenq/brnn ...]

Writes ``results/PROFILE/aggregation_weights.json`` and ``.md`` (atomically); reads nothing but the
runs' metrics.csv and result.json (seconds).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import write_json_atomic, write_text_atomic
from ifl_hybrid.errors import DataFormatError

HERE = Path(__file__).resolve().parent
DEFAULT_PAIRS = [(f"all-{state}/fedavg/{model}", f"all-{state}/fedcubenq/{model}")
                 for state in ("fresh", "persistent") for model in ("brnn", "hybrid")]


def read_rounds(run: Path) -> list[dict[str, list]]:
    """Per round of ``run``/metrics.csv: clients, weights, windows and update norms."""
    path = run / "metrics.csv"
    out = []
    with path.open() as f:
        for row in csv.DictReader(f):
            try:
                out.append({"clients": row["clients"].split(";"),
                            "weights": [float(x) for x in row["weights"].split(";")],
                            "windows": [int(x) for x in row["windows"].split(";")],
                            "update_norms": [float(x) for x in row["update_norms"].split(";")]})
            except (KeyError, ValueError) as exc:
                raise DataFormatError(f"{path}: round {row.get('round')}: {exc}") from None
    return out


def small_share(rounds: list[dict[str, list]], median: float) -> float:
    """The weight a run gave, per round, to its clients with fewer windows than ``median``; mean over rounds."""
    return float(np.mean([sum(w for w, n in zip(r["weights"], r["windows"], strict=True) if n < median)
                          for r in rounds]))


def compare_pair(runs: Path, a: str, b: str) -> dict[str, object] | None:
    """The pair's figures over the seeds both have (None when they share none)."""
    seeds = sorted({p.name for p in (runs / a).glob("seed*") if (p / "result.json").is_file()}
                   & {p.name for p in (runs / b).glob("seed*") if (p / "result.json").is_file()})
    if not seeds:
        return None
    per_seed = []
    for s in seeds:
        ra, rb = read_rounds(runs / a / s), read_rounds(runs / b / s)
        if [r["clients"] for r in ra] != [r["clients"] for r in rb]:
            raise DataFormatError(f"{runs / a / s} and {runs / b / s} sampled different clients: not seed-paired")
        sizes = {c: n for r in ra for c, n in zip(r["clients"], r["windows"], strict=True)}
        median = float(np.median(list(sizes.values())))
        l1 = [float(np.abs(np.subtract(x["weights"], y["weights"])).sum()) for x, y in zip(ra, rb, strict=True)]
        mae = [json.loads((runs / v / s / "result.json").read_text())["test"]["mean_mae"] for v in (a, b)]
        per_seed.append({"seed": s, "rounds": len(ra), "weight_l1": float(np.mean(l1)),
                         "small_share_a": small_share(ra, median), "small_share_b": small_share(rb, median),
                         "update_norm_a": float(np.mean([np.mean(r["update_norms"]) for r in ra])),
                         "update_norm_b": float(np.mean([np.mean(r["update_norms"]) for r in rb])),
                         "mae_a": mae[0], "mae_b": mae[1], "ratio_b_a": mae[1] / mae[0]})
    col = {k: np.array([p[k] for p in per_seed]) for k in per_seed[0] if k not in ("seed", "rounds")}
    corr = (float(np.corrcoef(col["weight_l1"], col["ratio_b_a"])[0, 1])
            if len(seeds) > 2 and np.ptp(col["weight_l1"]) > 0 and np.ptp(col["ratio_b_a"]) > 0 else None)
    return {"a": a, "b": b, "seeds": len(seeds), "rounds": per_seed[0]["rounds"],
            "mean": {k: float(v.mean()) for k, v in col.items()}, "corr_weight_l1_ratio": corr, "per_seed": per_seed}


def report(pairs: list[dict[str, object]], profile: str) -> str:
    """The pairs as a markdown table."""
    lines = [f"# FedAvg vs FedCubeNQ aggregation weights, seed-paired ({profile})", "",
             "a = FedAvg, b = FedCubeNQ; means over seeds (rounds inside a seed averaged first).", "",
             "| pair (b vs a) | seeds x rounds | weight L1 | small clients' share a / b | update norm a / b | "
             "MAE a / b, N m | ratio b/a | corr(L1, ratio) |", "|---|---|---|---|---|---|---|---|"]
    for p in pairs:
        m = p["mean"]
        assert isinstance(m, dict)
        corr = p["corr_weight_l1_ratio"]
        lines.append(f"| {p['b']} vs {p['a']} | {p['seeds']} x {p['rounds']} | {m['weight_l1']:.3f} | "
                     f"{m['small_share_a']:.3f} / {m['small_share_b']:.3f} | {m['update_norm_a']:.2f} / "
                     f"{m['update_norm_b']:.2f} | {m['mae_a']:.3f} / {m['mae_b']:.3f} | {m['ratio_b_a']:.3f} | "
                     f"{'-' if corr is None else f'{corr:.2f}'} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="paper-steps-short")
    ap.add_argument("--pair", nargs=2, action="append", metavar=("A", "B"),
                    help="variant names to compare (default: FedAvg vs FedCubeNQ, fresh/persistent x brnn/hybrid)")
    args = ap.parse_args(argv)
    out_dir = HERE / "results" / args.profile
    if not (out_dir / "runs").is_dir():
        raise SystemExit(f"{out_dir / 'runs'}: no runs of profile {args.profile!r}")
    pairs = [p for a, b in (args.pair or DEFAULT_PAIRS) if (p := compare_pair(out_dir / "runs", a, b)) is not None]
    if not pairs:
        raise SystemExit(f"{out_dir / 'runs'}: no seed-paired runs of {args.pair or DEFAULT_PAIRS}")
    write_json_atomic(out_dir / "aggregation_weights.json", {"profile": args.profile, "pairs": pairs})
    text = report(pairs, args.profile)
    write_text_atomic(out_dir / "aggregation_weights.md", text)
    print(text)


if __name__ == "__main__":
    main()
