"""Calibration of the simulated Baxter against real recordings: per joint, the figures that say
whether the simulated residual is as hard as the real one.

For one dataset (simulated, or a real set's training files), split into leave-files-out folds:

- ``heldout_mae_nm`` / ``heldout_rms_nm``: the identified prior (``fit_identified_prior``, kind
  ``identified``) fitted on the other folds' files and scored on each fold's files, pooled over
  the folds, N m;
- ``acf_time_s``: the autocorrelation time of that held-out residual, the first lag (s) where its
  autocorrelation (each file's residual less its mean, autocovariances summed over files) falls
  below 1/e; None when it stays above 1/e up to ``max_lag_s``;
- ``dq_p50`` / ``dq_p99`` (rad/s), ``ddq_p99`` (rad/s^2): percentiles of |dq| and |ddq|;
- ``tau_p1`` / ``tau_p99`` (N m) and ``tau_span_nm`` = p99 - p1.

Every file is read as the learning reads it (``load_for_calibration``, the steps of
``data.windows.prepare_trajectory``): ddq by the rate's default estimator (or ``ddq``) at the
file's own rate, then brought to ``rate_hz`` (100 Hz), so a simulated 500 Hz file and a real
100 Hz file are compared as the models see them. ``compare`` gives per joint sim, real and
sim/real; the realism goal is 0.5 <= sim/real <= 2 for ``heldout_mae_nm`` on every joint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import save_figure_atomic
from ifl_hybrid.data import load_trajectory
from ifl_hybrid.data.columns import trajectory_columns
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.data.windows import with_ddq
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.prior.identified import solve_identification
from ifl_hybrid.prior.statistics import identification_statistics
from ifl_hybrid.robot import Arm

GOAL_METRIC = "heldout_mae_nm"
GOAL_BAND = (0.5, 2.0)
"""The realism goal: sim/real of the identified prior's held-out MAE within this band on every joint."""
RATIO_METRICS = ("heldout_mae_nm", "heldout_rms_nm", "acf_time_s", "dq_p99", "ddq_p99", "tau_span_nm")
METRIC_LABELS = {
    "heldout_mae_nm": "identified held-out MAE, N m",
    "heldout_rms_nm": "identified held-out RMS, N m",
    "acf_time_s": "residual autocorrelation time (1/e), s",
    "dq_p50": "p50 abs dq, rad/s",
    "dq_p99": "p99 abs dq, rad/s",
    "ddq_p99": "p99 abs ddq, rad/s^2",
    "tau_span_nm": "torque p1..p99 span, N m",
}


def load_for_calibration(path: str | Path, rate_hz: float = 100.0, ddq: str = "auto",
                         file_rate_hz: float | None = None) -> Trajectory:
    """One file as the learning sees it: ddq at its own rate, then at ``rate_hz`` (Hz), rows (T', n)."""
    return with_ddq(load_trajectory(path, rate_hz=file_rate_hz), ddq).resample(rate_hz)


def autocorrelation_time(residuals: Sequence[np.ndarray], rate_hz: float, max_lag_s: float = 5.0) -> np.ndarray:
    """Per joint, the first lag (s) where the residuals' autocorrelation falls below 1/e.

    Args:
        residuals: one array (T_i, n) per file, N m; each file's mean is removed, and the
            autocovariances (sum over t of r_t r_{t+k}) are summed over files before normalising.
        rate_hz: sampling rate of the rows, Hz.
        max_lag_s: longest lag looked at, s.

    Returns:
        shape (n,), s; NaN for a joint whose autocorrelation stays above 1/e up to ``max_lag_s``
        (or that has no variance).
    """
    if not residuals:
        raise DataFormatError("autocorrelation_time: no residuals given")
    n = residuals[0].shape[1]
    max_lag = max(1, round(max_lag_s * rate_hz))
    acov = np.zeros((max_lag + 1, n))
    for r in residuals:
        x = np.asarray(r, dtype=float) - np.mean(r, axis=0)
        T = len(x)
        size = 1 << math.ceil(math.log2(max(2 * T, 2)))
        f = np.fft.rfft(x, size, axis=0)
        lags = min(max_lag + 1, T)
        acov[:lags] += np.fft.irfft(f * np.conj(f), size, axis=0)[:lags]
    out = np.full(n, np.nan)
    for j in range(n):
        if acov[0, j] <= 0:
            continue
        below = np.nonzero(acov[:, j] / acov[0, j] < 1 / math.e)[0]
        if below.size:
            out[j] = below[0] / rate_hz
    return out


def dataset_statistics(arm: Arm, folds: Sequence[Sequence[Trajectory]], max_lag_s: float = 5.0) -> dict[str, Any]:
    """The calibration figures of one dataset, per joint (module docstring).

    Args:
        arm: the nominal arm (its joint order gives the columns).
        folds: the dataset's trajectories in >= 2 leave-files-out folds, all at one rate, with ddq.
        max_lag_s: longest lag of the autocorrelation, s.

    Returns:
        JSON-able: ``joints``, per metric a mapping joint -> value, ``files``, ``samples``, ``rate_hz``.
    """
    if len(folds) < 2 or any(not f for f in folds):
        raise ConfigError(f"calibration needs >= 2 non-empty folds of files, got sizes {[len(f) for f in folds]}")
    trajs = [t for f in folds for t in f]
    rates = sorted({t.rate_hz for t in trajs})
    if len(rates) != 1 or any(t.ddq is None for t in trajs):
        raise DataFormatError(f"calibration: files must share one rate and hold ddq, got rates {rates} Hz")
    spring = arm.has_s1_spring
    stats = [[identification_statistics(arm, [t], "identified", spring) for t in f] for f in folds]
    residuals, signals = [], []
    for k, fold in enumerate(folds):
        fit_on = [s for i, ss in enumerate(stats) if i != k for s in ss]
        prior = solve_identification(fit_on, arm, "identified")
        for t in fold:
            cols = trajectory_columns(arm, t)
            residuals.append(t.tau[:, cols] - prior.torque_trajectory(t))
            assert t.ddq is not None
            signals.append((t.dq[:, cols], t.ddq[:, cols], t.tau[:, cols]))
    res = np.concatenate(residuals)
    dq, ddq, tau = (np.concatenate([x[i] for x in signals]) for i in range(3))
    tau_p1, tau_p99 = np.percentile(tau, [1, 99], axis=0)
    values = {
        "heldout_mae_nm": np.abs(res).mean(0),
        "heldout_rms_nm": np.sqrt((res ** 2).mean(0)),
        "acf_time_s": autocorrelation_time(residuals, rates[0], max_lag_s),
        "dq_p50": np.percentile(np.abs(dq), 50, axis=0),
        "dq_p99": np.percentile(np.abs(dq), 99, axis=0),
        "ddq_p99": np.percentile(np.abs(ddq), 99, axis=0),
        "tau_p1": tau_p1, "tau_p99": tau_p99, "tau_span_nm": tau_p99 - tau_p1,
    }
    joints = list(arm.short_joint_names)
    out: dict[str, Any] = {"joints": joints, "rate_hz": rates[0], "samples": len(res),
                           "folds": [[t.source for t in f] for f in folds]}
    for name, v in values.items():
        out[name] = {j: (None if not np.isfinite(x) else float(x)) for j, x in zip(joints, v, strict=True)}
    return out


def compare(sim: Mapping[str, Any], real: Mapping[str, Any]) -> dict[str, Any]:
    """Per metric of RATIO_METRICS and joint: sim, real and sim/real; and the goal's verdict.

    Returns:
        ``{"metrics": {metric: {joint: {"sim", "real", "ratio"}}}, "goal": {...}}``; a ratio is
        None where either side is None or the real value is 0.
    """
    joints = list(sim["joints"])
    if joints != list(real["joints"]):
        raise ConfigError(f"calibration: joints differ, sim {joints} vs real {list(real['joints'])}")
    metrics: dict[str, dict[str, dict[str, float | None]]] = {}
    for m in RATIO_METRICS:
        metrics[m] = {}
        for j in joints:
            s, r = sim[m][j], real[m][j]
            ratio = s / r if s is not None and r not in (None, 0) else None
            metrics[m][j] = {"sim": s, "real": r, "ratio": ratio}
    lo, hi = GOAL_BAND
    ratios = {j: metrics[GOAL_METRIC][j]["ratio"] for j in joints}
    outside = [j for j, x in ratios.items() if x is None or not lo <= x <= hi]
    goal = {"metric": GOAL_METRIC, "band": [lo, hi], "ratios": ratios, "joints_outside": outside,
            "met": not outside}
    return {"metrics": metrics, "goal": goal}


def motion_ranges(arm: Arm, groups: Mapping[str, Sequence[Trajectory]]) -> dict[str, dict[str, dict[str, float]]]:
    """Per group (a motion, a real set) and joint: p50 and p99 of |dq| (rad/s) and |ddq| (rad/s^2).

    ``groups``: label -> trajectories holding ddq. Returns label -> ``dq_p50``, ``dq_p99``,
    ``ddq_p50``, ``ddq_p99`` -> joint -> value.
    """
    joints = list(arm.short_joint_names)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for label, trajs in groups.items():
        cols = [trajectory_columns(arm, t) for t in trajs]
        if any(t.ddq is None for t in trajs) or not trajs:
            raise DataFormatError(f"motion_ranges: group {label!r} is empty or lacks ddq")
        out[label] = {}
        for what in ("dq", "ddq"):
            x = np.abs(np.concatenate([getattr(t, what)[:, c] for t, c in zip(trajs, cols, strict=True)]))
            for q in (50, 99):
                out[label][f"{what}_p{q}"] = dict(zip(joints, np.percentile(x, q, axis=0).tolist(), strict=True))
    return out


def format_ranges(ranges: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """``motion_ranges`` as two markdown tables (|dq| and |ddq|), cells p50 / p99 per joint."""
    joints = list(next(iter(ranges.values()))["dq_p50"])
    lines = []
    for what, unit in (("dq", "rad/s"), ("ddq", "rad/s^2")):
        lines += [f"abs {what}, {unit}, p50 / p99:", "", "| data | " + " | ".join(joints) + " |",
                  "|---|" + "---|" * len(joints)]
        lines += [f"| {label} | " + " | ".join(f"{r[what + '_p50'][j]:.2f} / **{r[what + '_p99'][j]:.2f}**"
                                              for j in joints) + " |" for label, r in ranges.items()]
        lines.append("")
    return "\n".join(lines)


def _fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def format_markdown(comparison: Mapping[str, Any], sim_label: str, real_label: str) -> str:
    """The comparison as a markdown table: one row per joint, per metric sim / real / sim/real."""
    metrics = comparison["metrics"]
    joints = list(next(iter(metrics.values())))
    head = ["joint"] + [f"{METRIC_LABELS[m]}: sim / real / ratio" for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for j in joints:
        cells = [j] + [f"{_fmt(metrics[m][j]['sim'])} / {_fmt(metrics[m][j]['real'])} / "
                       f"**{_fmt(metrics[m][j]['ratio'], 2)}**" for m in metrics]
        lines.append("| " + " | ".join(cells) + " |")
    g = comparison["goal"]
    verdict = "met" if g["met"] else f"NOT met (outside: {', '.join(g['joints_outside'])})"
    lines.append("")
    lines.append(f"sim = {sim_label}; real = {real_label}. Goal: sim/real of {METRIC_LABELS[g['metric']]} "
                 f"within {g['band'][0]:g}x-{g['band'][1]:g}x on every joint: {verdict}.")
    return "\n".join(lines) + "\n"


def plot_ratios(comparison: Mapping[str, Any], path: str | Path, title: str) -> Path:
    """Bar chart of sim/real per joint for each metric (log scale, the goal band shaded), PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = comparison["metrics"]
    joints = list(next(iter(metrics.values())))
    x = np.arange(len(joints))
    w = 0.8 / len(metrics)
    fig, ax = plt.subplots(figsize=(8, 3.8), dpi=120)
    ax.axhspan(*GOAL_BAND, color="0.9", zorder=0, label=f"goal band ({METRIC_LABELS[GOAL_METRIC]})")
    ax.axhline(1.0, color="0.5", lw=0.8)
    for i, m in enumerate(metrics):
        vals = [metrics[m][j]["ratio"] or np.nan for j in joints]
        ax.bar(x + (i - (len(metrics) - 1) / 2) * w, vals, w, label=METRIC_LABELS[m], zorder=2)
    ax.set_xticks(x, joints)
    ax.set_yscale("log")
    ax.set_ylabel("sim / real")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    out = save_figure_atomic(fig, path)
    plt.close(fig)
    return out
