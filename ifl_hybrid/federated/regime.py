"""A federated run's regime (how much optimisation it did) and its learning curve, from its round rows.

Counting optimizer steps with the run's batch (``[train] batch-size``, 1024) and local epochs:

- ``windows_per_client``: mean training windows of a client's reply;
- ``local_steps_per_round``: mean over replies of epochs x ceil(windows / batch);
- ``global_steps``: steps along the global model's path, the sum over aggregated rounds of the
  round's mean local steps (each round moves the global model by one local run);
- ``passes_per_sample``: window passes of all replies / the windows all clients hold (a sample's
  expected number of passes; the clients never sampled are counted at the mean windows of the others).

``PAPER_REGIME``: the paper's (500 rounds, 4 of 18 clients a round, 10 local epochs, batch 1024,
about 12.8 k windows a client). ``learning_curve`` picks the rounds with a global validation or
test figure; ``plot_learning_curves`` draws one or several runs' curves into a PNG.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

PAPER_REGIME = {"windows_per_client": 12_800.0, "local_steps_per_round": 125.0, "global_steps": 62_500.0,
                "passes_per_sample": 500 * 4 / 18 * 10}
"""The paper's regime: 12.8 k windows a client, 10 epochs of 1,024 = 125 local steps a round, x 500 rounds."""

REGIME_LABELS = {"windows_per_client": "windows per client", "local_steps_per_round": "local steps per round",
                 "global_steps": "steps along the global path", "passes_per_sample": "passes per sample"}


def regime(rows: Sequence[Mapping[str, Any]], epochs: int, batch_size: int, n_clients: int) -> dict[str, float]:
    """The regime of a run from its metrics rows (``windows``: per reply) and settings; see the module."""
    steps_round: list[float] = []
    windows: list[int] = []
    per_client: dict[str, int] = {}
    for r in rows:
        w = [int(x) for x in (r.get("windows") or [])]
        if r.get("skipped") or not w:
            continue
        steps = [epochs * math.ceil(x / batch_size) for x in w]
        steps_round.append(sum(steps) / len(steps))
        windows += w
        per_client.update(zip(r.get("clients") or [], w, strict=False))
    if not windows:
        return {k: 0.0 for k in PAPER_REGIME} | {"rounds": 0.0}
    mean_client = sum(per_client.values()) / len(per_client)
    held = sum(per_client.values()) + max(n_clients - len(per_client), 0) * mean_client
    return {"windows_per_client": sum(windows) / len(windows),
            "local_steps_per_round": sum(epochs * math.ceil(x / batch_size) for x in windows) / len(windows),
            "global_steps": float(sum(steps_round)), "passes_per_sample": epochs * sum(windows) / held,
            "rounds": float(len(steps_round))}


def learning_curve(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, float | None]]:
    """Per round with a global figure: ``round``, ``global_val_mae`` and ``test_mean_mae`` (N m, None where
    not evaluated) and the clients' ``train_loss`` (scaled MSE)."""
    keys = ("global_val_mae", "test_mean_mae")
    return [{"round": int(r["round"]), **{k: _num(r.get(k)) for k in keys}, "train_loss": _num(r.get("train_loss"))}
            for r in rows if any(_num(r.get(k)) is not None for k in keys)]


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def plot_learning_curves(path: str | Path, curves: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]],
                         title: str) -> Path:
    """One line per run (thin) and the mean over a label's runs (thick) of the global validation MAE
    (solid) and test MAE (dashed) against the round; ``curves``: label -> runs' ``learning_curve``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ifl_hybrid.atomic_io import save_figure_atomic

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, runs) in enumerate(curves.items()):
        c = colours[i % len(colours)]
        for key, style in (("global_val_mae", "-"), ("test_mean_mae", "--")):
            series = [{int(p["round"]): p[key] for p in run if p.get(key) is not None} for run in runs]
            series = [s for s in series if s]
            if not series:
                continue
            for s in series if len(series) > 1 else []:
                ax.plot(list(s), list(s.values()), style, color=c, lw=0.6, alpha=0.35)
            common = sorted(set.intersection(*(set(s) for s in series)))
            mean = [sum(s[r] for s in series) / len(series) for r in common]
            what = "validation" if key == "global_val_mae" else "test"
            ax.plot(common, mean, style, color=c, lw=1.8, marker="o", ms=2.5,
                    label=f"{label} {what}" + (f" (mean of {len(series)})" if len(series) > 1 else ""))
    ax.set_xlabel("round")
    ax.set_ylabel("global model's mean MAE, N m")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.set_title(textwrap.fill(title, 80), fontsize=9)  # a study's long title would run off the figure
    if ax.lines:
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = save_figure_atomic(fig, path, dpi=100)
    plt.close(fig)
    return out
