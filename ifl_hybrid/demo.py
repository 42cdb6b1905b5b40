"""``make demo``: the main job end to end on the quick simulated Baxter dataset.

Steps, each writing into the output folder:

1. ``data/``: the quick simulated dataset of the left arm (paper protocol, as-built plant).
2. ``baseline.json`` / ``baseline.png``: the analytic prior, prior+spring and the identified
   prior (fitted on the training motions: random, spiral) on the test motions (square, circle).
3. ``runs/brnn``, ``runs/hybrid``: a short centralised training of the pure BRNN and of the
   hybrid (prior + BRNN residual) on the training motions, same epochs and seed;
   ``learned.json``: both on the test motions, beside the prior.
4. ``runs/fed-fedavg``, ``runs/fed-fedcubenq``: a short federated hybrid run on Flower's
   simulation engine, pool ``all`` (18 clients, 4 per round), FedAvg and FedCubeNQ, same seed;
   the global model evaluated on the replicated test set (square, circle at theta = 70).
5. ``tracking/``: the square at the (15, 70) workspace tracked by the simulated as-built arm
   with PD only, the prior, the BRNN and the hybrid as feedforward (``ifl-hybrid track --compare``).
6. ``report.md``: the figures of every step, with links to the plots, and the provenance.

Every step runs the same ``ifl-hybrid`` command a user types.

Run: ``python -m ifl_hybrid.demo --out demo-output`` (``make demo``). A script on top of the
package, beside the command line: nothing in ifl_hybrid imports it (the layers contract in
pyproject.toml, checked by ``make check``, keeps it so).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from ifl_hybrid.atomic_io import write_json_atomic, write_text_atomic
from ifl_hybrid.baseline_report import plot_mae_bars, run_baseline
from ifl_hybrid.cli import main as cli
from ifl_hybrid.config import DEFAULT_FIT_OPTIONS
from ifl_hybrid.errors import IflHybridError
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.robot import RobotSpec

TRAIN_MOTIONS = ("random", "spiral")
TEST_MOTIONS = ("square", "circle")


def split_files(data: Path) -> tuple[list[Path], list[Path]]:
    """Training (random, spiral) and test (square, circle) files of a dataset folder."""
    files = sorted(data.glob("*.csv"))
    train = [f for f in files if f.name.split("_")[0] in TRAIN_MOTIONS]
    test = [f for f in files if f.name.split("_")[0] in TEST_MOTIONS]
    return train, test


def step_dataset(out: Path, seed: int) -> tuple[Path, float]:
    """Generate the quick simulated dataset under ``out/data``; returns its folder and the seconds it took."""
    from ifl_hybrid.sim import generate_dataset

    data = out / "data"
    if data.exists():
        shutil.rmtree(data)
    t0 = time.perf_counter()
    generate_dataset(data, side="left", profile="quick", seed=seed, progress=True)
    return data, time.perf_counter() - t0


def step_baseline(out: Path, data: Path) -> dict[str, Any]:
    """The analytic priors on the test motions: ``baseline.json`` and ``baseline.png`` in ``out``."""
    train, test = split_files(data)
    result = run_baseline(RobotSpec("baxter", "left"), test, fit_on=train, fit_options=DEFAULT_FIT_OPTIONS)
    write_json_atomic(out / "baseline.json", result)
    plot_mae_bars(result["models"], out / "baseline.png",
                  "analytic prior on the simulated test motions (square, circle)")
    return result


def _run(args: list[str]) -> None:
    print("$ ifl-hybrid " + " ".join(args), flush=True)
    code = cli(args)
    if code != 0:
        raise IflHybridError(f"demo step failed (exit {code}): ifl-hybrid {' '.join(args)}")


def step_learning(out: Path, data: Path, epochs: int, seed: int) -> dict[str, Any]:
    """Train the pure BRNN and the hybrid briefly; evaluate both on the test motions."""
    train, test = split_files(data)
    models: dict[str, Any] = {}
    for kind in ("brnn", "hybrid"):
        run = out / "runs" / kind
        if run.exists():
            shutil.rmtree(run)
        _run(["train", "--data", *map(str, train), "--model", kind, "--epochs", str(epochs),
              "--seed", str(seed), "--out", str(run)])
        _run(["evaluate", str(run), *map(str, test), "--out", str(out / f"evaluate-{kind}.json")])
        rep = json.loads((out / f"evaluate-{kind}.json").read_text())["models"]
        models[kind] = next(iter(rep.values()))
    return models


def step_federated(out: Path, data: Path, rounds: int, seed: int) -> dict[str, Any]:
    """Short federated hybrid runs, FedAvg and FedCubeNQ on pool ``all``; test MAE of the final global model."""
    results: dict[str, Any] = {}
    for strategy in ("fedavg", "fedcubenq"):
        run = out / "runs" / f"fed-{strategy}"
        _run(["federate", "--data", str(data), "--pool", "all", "--strategy", strategy, "--model", "hybrid",
              "--rounds", str(rounds), "--local-epochs", "2", "--clients-per-round", "4", "--seed", str(seed),
              "--eval-every", str(rounds), "--val-every", "1", "--out", str(run), "--force"])
        results[strategy] = json.loads((run / "summary.json").read_text())
    return results


def _federated_table(results: dict[str, Any]) -> str:
    lines = ["| strategy | rounds | test mean MAE, global model [N m] | prior on the same windows [N m] | "
             "Flower overhead (median share of a round) | run time [s] |", "|---|---|---|---|---|---|"]
    for name, summ in results.items():
        lines.append(f"| {name} | {summ['rounds']} | {summ['test']['mean_mae']:.3f} | "
                     f"{summ['prior_test']['mean_mae']:.3f} | {summ['median_overhead_fraction']:.0%} | "
                     f"{summ['total_s']:.0f} |")
    return "\n".join(lines)


def step_tracking(out: Path) -> dict[str, Any]:
    """Square at (15, 70): PD only, prior, BRNN and hybrid as feedforward on the as-built arm."""
    track = out / "tracking"
    _run(["track", "--model", str(out / "runs" / "brnn"), str(out / "runs" / "hybrid"), "--motion", "square",
          "--workspace", "15,70", "--arm", "left", "--compare", "--out", str(track)])
    return dict(json.loads((track / "results.json").read_text())["models"])


def _tracking_table(models: dict[str, Any]) -> str:
    lines = ["| feedforward | EE RMS error [mm] | EE max error [mm] | RMS effort [N m] | saturated ticks |",
             "|---|---|---|---|---|"]
    for name, rep in models.items():
        sat = sum(rep["saturations"].values()) if isinstance(rep.get("saturations"), dict) else rep.get("saturations")
        lines.append(f"| {name} | {rep['ee_rms_mm']:.2f} | {rep['ee_max_mm']:.2f} | "
                     f"{rep['effort_rms_total_nm']:.2f} | {sat} |")
    return "\n".join(lines)


def _mae_table(models: dict[str, Any]) -> str:
    joints = list(next(iter(models.values()))["mae"])
    lines = ["| model | " + " | ".join(joints) + " | mean MAE | pooled r^2 |",
             "|---|" + "---|" * (len(joints) + 2)]
    for name, rep in models.items():
        lines.append(f"| {name} | " + " | ".join(f"{rep['mae'][j]:.3f}" for j in joints)
                     + f" | {rep['mean_mae']:.3f} | {rep['r2_pooled']:.4f} |")
    return "\n".join(lines)


def _manifest_rate(data: Path) -> float:
    """The record rate of the generated dataset, Hz (its manifest's ``rate_hz``)."""
    return float(json.loads((data / "manifest.json").read_text())["rate_hz"])


def write_report(out: Path, sections: list[str]) -> Path:
    """Write ``out/report.md`` from the steps' ``sections``; returns its path."""
    meta = run_metadata()
    head = (f"# ifl_hybrid demo report\n\nifl_hybrid {meta['version']}, commit {meta['git_commit']}, "
            f"{meta['created']}. Simulated data: a stand-in for the paper's dataset (docs/simulator.md).\n")
    return write_text_atomic(out / "report.md", head + "\n" + "\n\n".join(sections) + "\n")


def run_demo(out: Path, seed: int = 0, epochs: int = 20, fed_rounds: int = 4) -> Path:
    """Run the whole demo into ``out``; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    sections: list[str] = []
    print("[1/5] generating the quick simulated dataset (left arm)", flush=True)
    data, secs = step_dataset(out, seed)
    train, test = split_files(data)
    sections.append(f"## Dataset\n\n`{data}`: {len(train)} training files (random, spiral) and {len(test)} test "
                    f"files (square, circle), six workspaces, {_manifest_rate(data):g} Hz, the default plant "
                    f"(docs/simulator.md); generated in {secs:.1f} s (seed {seed}).")
    print("[2/5] analytic baseline on the test motions", flush=True)
    base = step_baseline(out, data)
    sections.append("## Analytic baseline (test motions, N m)\n\nThe identified prior is fitted on the training "
                    "motions.\n\n" + _mae_table(base["models"]) + "\n\n![baseline](baseline.png)")
    print(f"[3/5] centralised training, BRNN and hybrid, {epochs} epochs each", flush=True)
    learned = step_learning(out, data, epochs, seed)
    table = {"identified-rbd": base["models"]["identified-rbd"], **learned}
    write_json_atomic(out / "learned.json", {"models": table, "epochs": epochs, "seed": seed})
    plot_mae_bars(table, out / "learned.png", f"test motions: prior vs learned ({epochs} epochs, seed {seed})")
    sections.append(f"## Learned models (test motions, N m)\n\nCentralised training on the training motions, "
                    f"`train`'s default ensemble of 3 networks (seeds {seed} .. {seed + 2}, each stopped on its own "
                    f"held-out training files, averaged), at most {epochs} epochs each (a short "
                    "demo budget; docs/learning.md has longer runs), beside the best analytic model (the identified "
                    "rigid-body prior, the hybrid's own). The learned models are scored at window centres, the "
                    "prior at every sample.\n\n"
                    + _mae_table(table) + "\n\n![learned](learned.png)")
    print(f"[4/5] federated hybrid on Flower, pool all, FedAvg and FedCubeNQ, {fed_rounds} rounds", flush=True)
    fed = step_federated(out, data, fed_rounds, seed)
    sections.append(f"## Federated hybrid (Flower simulation, pool `all`, 4 of 18 clients per round, {fed_rounds} "
                    "rounds x 2 local epochs)\n\nTest set: square and circle at theta = 70. A short demo run, one "
                    "seed: the strategies are not told apart at this budget (see docs/federated.md).\n\n"
                    + _federated_table(fed) + "\n\nThe global model's MAE on the clients' validation blocks after "
                    "every round (and on the test set at the end), each run's `learning_curve.png`:\n\n"
                    + "\n".join(f"![{name}](runs/fed-{name}/learning_curve.png)" for name in fed))
    print("[5/5] tracking the square at (15, 70) with each model as feedforward", flush=True)
    tracked = step_tracking(out)
    sections.append("## Tracking (square at (15, 70), as-built arm, 1 kHz)\n\n" + _tracking_table(tracked)
                    + "\n\n![tracking](tracking/tracking.png)")
    write_json_atomic(out / "config.json", {"seed": seed, "epochs": epochs, "fed_rounds": fed_rounds, "out": str(out),
                                            "provenance": run_metadata()})
    report = write_report(out, sections)
    print(f"wrote {report}")
    return report


def main(argv: list[str] | None = None) -> int:
    """Run ``python -m ifl_hybrid.demo``; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m ifl_hybrid.demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("demo-output"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epochs", type=int, default=20, help="training epochs of each learned model")
    parser.add_argument("--fed-rounds", type=int, default=4, help="rounds of each federated run")
    args = parser.parse_args(argv)
    try:
        run_demo(args.out, args.seed, args.epochs, args.fed_rounds)
    except IflHybridError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
