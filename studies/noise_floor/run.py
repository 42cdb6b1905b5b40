"""The noise floor of the real torque recordings, measured two independent ways, per joint.

The floor is the mean absolute torque error (N m) that even the true E[tau | state] makes:
the part of the measured torque that the state does not determine. Two estimates, on the
training files of each real set (test files never read):

- **A, repeated periods** (Valencia sinusoids, each repeating its motion 4-7.5 times): each
  sample is matched, in every other repetition of the same file, to the sample of closest
  state (q, dq, ddq) within SEARCH_SAMPLES of one period later; pairs with every component of
  the state difference within the tolerance are kept. A linear map of the state difference
  (per file, least squares) is removed from the torque difference, and the single-copy MAE
  is mean |d| / sqrt(2) (exact for two independent Gaussian copies).
- **B, unpredictable high-frequency part**: per joint, tau high-passed at 5 Hz, minus its
  least-squares prediction from the centred 25-sample windows of q and dq, fitted on one half
  of the files and scored on the other (and swapped): the MAE of what is left.

Beside them: the lag-1 and lag-2 autocorrelation of A's residual, and the white-noise
second-difference estimate mean |tau[t+1] - 2 tau[t] + tau[t-1]| / sqrt(6), with and without
the correction for that colour.

    PYTHONPATH=$PWD python studies/noise_floor/run.py [--data ../shared/data] [--out DIR]

Writes ``results/noise_floor.json``, ``results/noise_floor.md`` and ``results/<set>.png``
(atomically); about a minute on 2 shared cores.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt, sosfreqz

from ifl_hybrid.atomic_io import save_figure_atomic, write_json_atomic, write_text_atomic
from ifl_hybrid.data import Trajectory, load_trajectory
from ifl_hybrid.data.derivatives import default_ddq
from ifl_hybrid.errors import DataFormatError
from ifl_hybrid.provenance import run_metadata

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from real_sets import DATA_ROOT, RATE_HZ, SETS, training_files  # noqa: E402 - the studies folder's set definitions

JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
BASE_TOL = np.repeat([0.004, 0.02, 0.1], 7)
"""Unit tolerance per state component: q 0.004 rad (about 10 encoder counts), dq 0.02 rad/s, ddq 0.1 rad/s^2."""
TOL_SCALE = 3.0
"""The reported tolerance is TOL_SCALE x BASE_TOL: q 0.012 rad, dq 0.06 rad/s, ddq 0.3 rad/s^2 on every joint."""
SWEEP = (1.5, 2.0, 3.0, 4.0, 6.0, math.inf)
"""Tolerance scales of the sweep (inf: every nearest partner, whatever its state difference)."""
SEARCH_SAMPLES = 10
"""The partner of sample i in repetition n is searched in i + n P +- SEARCH_SAMPLES (P: the period in samples)."""
HP_HZ, HP_ORDER = 5.0, 4
"""Method B's high-pass: Butterworth of order 4 at 5 Hz (at the nominal 100 Hz), applied forward and
backward (sosfiltfilt: zero phase, gain 1/2 at 5 Hz)."""
WINDOW = 25
"""Method B's input: the centred 25-sample windows of q and dq (7 + 7 channels), plus an intercept."""
SQRT2 = math.sqrt(2.0)
SIN_NAME = re.compile(r"sin_XYZ_(\d+)(?:_(\d+))?s_")


def nominal_period_s(path: Path) -> float:
    """The total period Tt (s) encoded in a Valencia sinusoid file name (``sin_XYZ_12_5s_...``: 12.5 s)."""
    m = SIN_NAME.match(path.name)
    if not m:
        raise DataFormatError(f"{path}: not a sinusoid file name sin_XYZ_<Tt>s_...: no period to match repetitions")
    return float(m.group(1) + ("." + m.group(2) if m.group(2) else ""))


def period_samples(traj: Trajectory, nominal_s: float) -> int:
    """The repetition period in samples: the lag within 0.8-1.2 x nominal that best matches q with itself.

    The Valencia files are about 94.7 Hz, not 100: a 10 s motion repeats every ~947 rows.
    """
    q = traj.q - traj.q.mean(0)
    lags = np.arange(int(0.8 * nominal_s * traj.rate_hz), int(1.2 * nominal_s * traj.rate_hz) + 1)
    if len(traj) < 2 * lags[-1]:
        raise DataFormatError(f"{traj.source}: {len(traj)} rows hold fewer than two periods of {nominal_s} s")
    return int(lags[np.argmin([np.mean((q[lag:] - q[:-lag]) ** 2) for lag in lags])])


def state(traj: Trajectory) -> np.ndarray:
    """(T, 21): q, dq and ddq (default estimator) side by side."""
    t = traj.with_accelerations(default_ddq(traj.rate_hz))
    assert t.ddq is not None
    return np.hstack([t.q, t.dq, t.ddq])


def repetition_pairs(z: np.ndarray, period: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every sample's closest-state partner in each later repetition: (i, j, distance in BASE_TOL units).

    Distance: the largest over the 21 components of |z_j - z_i| / BASE_TOL (a pair is within
    tolerance scale s when its distance is <= s). Sorted by repetition offset, then i.
    """
    zs = z / BASE_TOL
    offsets = np.arange(-SEARCH_SAMPLES, SEARCH_SAMPLES + 1)
    out_i, out_j, out_d = [], [], []
    for n in range(1, len(z) // period + 1):
        i = np.arange(max(0, SEARCH_SAMPLES - n * period), len(z) - n * period - SEARCH_SAMPLES)
        if not len(i):
            continue
        cand = i[:, None] + n * period + offsets[None, :]
        dist = np.abs(zs[cand] - zs[i][:, None, :]).max(-1)
        k = dist.argmin(1)
        out_i.append(i)
        out_j.append(cand[np.arange(len(i)), k])
        out_d.append(dist[np.arange(len(i)), k])
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_d)


def _lag_corr(r: np.ndarray, i: np.ndarray, j: np.ndarray, lag: int) -> np.ndarray:
    """Per joint, the correlation of r[k] with r[m] over pairs m that are k's pair shifted by ``lag`` rows."""
    key = {(a, b): k for k, (a, b) in enumerate(zip(i.tolist(), j.tolist(), strict=True))}
    ks = [(k, key[(a + lag, b + lag)]) for k, (a, b) in enumerate(zip(i.tolist(), j.tolist(), strict=True))
          if (a + lag, b + lag) in key]
    if len(ks) < 10:
        return np.full(r.shape[1], np.nan)
    a, b = np.array(ks).T
    return np.array([np.corrcoef(r[a, c], r[b, c])[0, 1] for c in range(r.shape[1])])


def method_a(items: list[tuple[Trajectory, float]], scales: tuple[float, ...] = SWEEP,
             report_scale: float = TOL_SCALE) -> tuple[dict, dict]:
    """Repeated periods. ``items``: (trajectory, nominal period in s). Per scale: pairs, matched fraction,
    raw and mismatch-corrected MAE per joint (N m); at ``report_scale`` also the residual's autocorrelation.
    Also returns the matched samples per scale (a boolean (T,) per file)."""
    per_file, masks = [], {}
    for traj, nominal in items:
        z = state(traj)
        p = period_samples(traj, nominal)
        i, j, dist = repetition_pairs(z, p)
        per_file.append({"traj": traj, "z": z, "period": p, "i": i, "j": j, "dist": dist})
    out: dict = {"files": [{"file": Path(f["traj"].source).name, "rows": len(f["traj"]), "period_samples": f["period"],
                            "repetitions": round(len(f["traj"]) / f["period"], 2)} for f in per_file],
                 "sweep": []}
    for s in scales:
        raw, res, matched, rows, keep = [], [], 0, 0, []
        for f in per_file:
            ok = f["dist"] <= s
            i, j = f["i"][ok], f["j"][ok]
            d = f["traj"].tau[j] - f["traj"].tau[i]
            dz = f["z"][j] - f["z"][i]
            x = np.hstack([dz, np.ones((len(dz), 1))])
            fit = len(d) > 4 * x.shape[1]  # enough pairs to fit the 22 coefficients
            coef = np.linalg.lstsq(x, d, rcond=None)[0] if fit else np.zeros((x.shape[1], d.shape[1]))
            raw.append(d)
            res.append(d - x @ coef)
            m = np.zeros(len(f["traj"]), bool)
            m[i] = m[j] = True
            matched += int(m.sum())
            rows += len(f["traj"])
            keep.append((i, j, m))
        d_all, r_all = np.concatenate(raw), np.concatenate(res)
        masks[s] = [k[2] for k in keep]
        if not len(d_all):
            out["sweep"].append({"scale": s, "pairs": 0, "matched_fraction": 0.0})
            continue
        row = {"scale": s, "pairs": len(d_all), "matched_fraction": matched / rows,
               "raw_mae": dict(zip(JOINTS, np.abs(d_all).mean(0) / SQRT2, strict=True)),
               "mae": dict(zip(JOINTS, np.abs(r_all).mean(0) / SQRT2, strict=True)),
               "rms": dict(zip(JOINTS, np.sqrt((r_all ** 2).mean(0)) / SQRT2, strict=True)),
               "mad_over_rms": dict(zip(JOINTS, np.abs(r_all).mean(0) / np.sqrt((r_all ** 2).mean(0)), strict=True))}
        row["mean_mae"] = float(np.mean(list(row["mae"].values())))
        row["raw_mean_mae"] = float(np.mean(list(row["raw_mae"].values())))
        if s == report_scale:
            i_all = np.concatenate([k[0] + 10 ** 7 * n for n, k in enumerate(keep)])  # files apart
            j_all = np.concatenate([k[1] + 10 ** 7 * n for n, k in enumerate(keep)])
            rho = {lag: _lag_corr(r_all, i_all, j_all, lag) for lag in (1, 2)}
            row["lag1"] = dict(zip(JOINTS, rho[1], strict=True))
            row["lag2"] = dict(zip(JOINTS, rho[2], strict=True))
            out["reported"] = row
        out["sweep"].append(row)
    return out, masks


def highpass(x: np.ndarray, rate_hz: float) -> np.ndarray:
    """x (T, n) above HP_HZ: Butterworth order HP_HZ, forward and backward."""
    sos = butter(HP_ORDER, HP_HZ, btype="highpass", fs=rate_hz, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def highpass_white_lag1(rate_hz: float) -> float:
    """Lag-1 autocorrelation of white noise after ``highpass`` (power response |H|^4: forward and backward)."""
    sos = butter(HP_ORDER, HP_HZ, btype="highpass", fs=rate_hz, output="sos")
    w, h = sosfreqz(sos, worN=8192, fs=rate_hz)
    p = np.abs(h) ** 4
    return float(np.sum(p * np.cos(2 * np.pi * w / rate_hz)) / np.sum(p))


def windows(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(features (T - 24, 351), high-passed tau at the window centres (T - 24, 7))."""
    if len(traj) < 4 * WINDOW:
        raise DataFormatError(f"{traj.source}: {len(traj)} rows, too short for method B (at least {4 * WINDOW})")
    x = np.hstack([traj.q, traj.dq])
    h = WINDOW // 2
    c = np.arange(h, len(traj) - h)
    w = np.stack([x[c + k] for k in range(-h, h + 1)], axis=1).reshape(len(c), -1)
    return np.hstack([w, np.ones((len(c), 1))]), highpass(traj.tau, traj.rate_hz)[c]


def method_b(trajs: list[Trajectory]) -> dict:
    """Unpredictable high-frequency part: per file, the held-out residual (centres, 7), by two-fold CV over files."""
    if len(trajs) < 2:
        raise DataFormatError("method B needs at least two files (fit on one half, score on the other)")
    data = [windows(t) for t in trajs]
    halves = [list(range(0, len(trajs), 2)), list(range(1, len(trajs), 2))]
    resid: dict[int, np.ndarray] = {}
    for fit, score in ((0, 1), (1, 0)):
        x = np.vstack([data[k][0] for k in halves[fit]])
        y = np.vstack([data[k][1] for k in halves[fit]])
        coef = np.linalg.lstsq(x, y, rcond=None)[0]
        for k in halves[score]:
            resid[k] = data[k][1] - data[k][0] @ coef
    r = np.concatenate([resid[k] for k in range(len(trajs))])
    hp = np.concatenate([d[1] for d in data])
    lag1 = [np.corrcoef(r[1:, c], r[:-1, c])[0, 1] for c in range(r.shape[1])]
    return {"mae": dict(zip(JOINTS, np.abs(r).mean(0), strict=True)), "mean_mae": float(np.abs(r).mean()),
            "highpassed_tau_mae": dict(zip(JOINTS, np.abs(hp).mean(0), strict=True)),
            "lag1": dict(zip(JOINTS, lag1, strict=True)), "halves": [[Path(trajs[k].source).name for k in h]
                                                                     for h in halves],
            "residuals": resid}


def second_difference(trajs: list[Trajectory], lag1: dict | None = None, lag2: dict | None = None) -> dict:
    """mean |second difference of tau| / sqrt(6) (white Gaussian noise), and / sqrt(6 - 8 rho1 + 2 rho2)."""
    d2 = np.concatenate([np.diff(t.tau, 2, axis=0) for t in trajs])
    m = np.abs(d2).mean(0)
    out: dict = {"white_mae": dict(zip(JOINTS, m / math.sqrt(6), strict=True)),
                 "white_mean_mae": float(np.mean(m / math.sqrt(6)))}
    if lag1 is not None and lag2 is not None:
        f = np.array([6 - 8 * lag1[j] + 2 * lag2[j] for j in JOINTS])
        out["coloured_mae"] = dict(zip(JOINTS, m / np.sqrt(f), strict=True))
        out["coloured_mean_mae"] = float(np.mean(m / np.sqrt(f)))
    return out


def recurrence_a(trajs: list[Trajectory], scale: float = TOL_SCALE, min_sep_s: float = 2.0) -> dict:
    """Method A without a known period (Polydoros): every sample's closest-state partner in the same file at
    least ``min_sep_s`` later, within the tolerance, leaving out pairs at rest at both ends (|dq| < 0.02 rad/s
    on every joint: static friction makes the torque at rest depend on history); per-file linear mismatch
    correction and / sqrt(2) as in ``method_a``."""
    from scipy.spatial import cKDTree

    res, rest_pairs, matched, rows = [], 0, 0, 0
    for t in trajs:
        z = state(t)
        zs = z / BASE_TOL
        pr = cKDTree(zs / scale).query_pairs(1.0, p=np.inf, output_type="ndarray")
        pr = np.sort(pr, axis=1)
        pr = pr[pr[:, 1] - pr[:, 0] >= min_sep_s * t.rate_hz]
        rest = (np.abs(t.dq[pr[:, 0]]).max(1) < 0.02) & (np.abs(t.dq[pr[:, 1]]).max(1) < 0.02)
        rest_pairs += int(rest.sum())
        pr = pr[~rest]
        dist = np.abs(zs[pr[:, 1]] - zs[pr[:, 0]]).max(1)
        order = np.lexsort((dist, pr[:, 0]))  # by i, closest first: keep one partner per sample
        pr = pr[order][np.r_[True, np.diff(pr[order, 0]) != 0]] if len(pr) else pr
        m = np.zeros(len(t), bool)
        m[pr.ravel()] = True
        matched += int(m.sum())
        rows += len(t)
        d = t.tau[pr[:, 1]] - t.tau[pr[:, 0]]
        x = np.hstack([z[pr[:, 1]] - z[pr[:, 0]], np.ones((len(pr), 1))])
        if len(d) > 4 * x.shape[1]:
            res.append(d - x @ np.linalg.lstsq(x, d, rcond=None)[0])
    r = np.concatenate(res) if res else np.zeros((0, len(JOINTS)))
    out = {"tolerance_scale": scale, "min_separation_s": min_sep_s, "pairs": len(r),
           "pairs_at_rest_left_out": rest_pairs, "matched_fraction": matched / rows}
    if len(r):
        out["mae"] = dict(zip(JOINTS, np.abs(r).mean(0) / SQRT2, strict=True))
        out["mean_mae"] = float(np.abs(r).mean() / SQRT2)
    return out


def _mean(d: dict) -> float:
    return float(np.mean([d[j] for j in JOINTS]))


def run_set(name: str, data_root: Path) -> dict:
    files = training_files(name, data_root)
    trajs = [load_trajectory(p, rate_hz=RATE_HZ) for p in files]
    out: dict = {"files": [p.name for p in files], "test_files_excluded": list(SETS[name][2]),
                 "samples": sum(len(t) for t in trajs)}
    b = method_b(trajs)
    resid = b.pop("residuals")
    out["B"] = b
    lag1 = lag2 = None
    if name == "valencia":
        sin = [(t, nominal_period_s(p)) for p, t in zip(files, trajs, strict=True) if p.name.startswith("sin_")]
        a, masks = method_a(sin)
        h = WINDOW // 2
        idx = [k for k, p in enumerate(files) if p.name.startswith("sin_")]
        for row in a["sweep"]:  # B on the samples A matched at this scale: is the floor lower where A matches?
            r = np.concatenate([resid[k][m[h:len(m) - h]] for k, m in zip(idx, masks[row["scale"]], strict=True)])
            row["B_mae_on_matched"] = dict(zip(JOINTS, np.abs(r).mean(0), strict=True)) if len(r) else None
        sin_r = np.concatenate([resid[k] for k in idx])
        out["B"]["mae_sinusoid_files"] = dict(zip(JOINTS, np.abs(sin_r).mean(0), strict=True))
        out["A"] = a
        lag1, lag2 = a["reported"]["lag1"], a["reported"]["lag2"]
    else:
        out["A"] = None
        out["recurrence"] = recurrence_a(trajs)
    out["second_difference"] = second_difference(trajs, lag1, lag2)
    return out


def fmt_row(label: str, d: dict | None, digits: int = 3) -> str:
    if d is None:
        return f"| {label} |" + " - |" * (len(JOINTS) + 1)
    return f"| {label} | " + " | ".join(f"{d[j]:.{digits}f}" for j in JOINTS) + f" | **{_mean(d):.{digits}f}** |"


def markdown(doc: dict) -> str:
    head = "| | " + " | ".join(JOINTS) + " | 7-joint mean |\n|---|" + "---|" * (len(JOINTS) + 1)
    md = ["# The noise floor of the real torque recordings", "",
          f"Generated by `studies/noise_floor/run.py` (commit {doc['provenance'].get('git_commit')}). "
          f"MAE in N m per joint. Tolerance of A: {doc['tolerance']}; B: {doc['method_b']}.", ""]
    for name, res in doc["sets"].items():
        md += [f"## {name} ({len(res['files'])} training files, {res['samples']} samples; test files not read)", "",
               head]
        if res["A"]:
            a = res["A"]["reported"]
            md.append(fmt_row(f"A: repeated periods, tolerance x{TOL_SCALE:g}", a["mae"]))
        if res.get("recurrence", {}).get("mae"):
            md.append(fmt_row("A on recurring states (no period; see below)", res["recurrence"]["mae"]))
        md.append(fmt_row("B: above 5 Hz, unpredictable by a linear map of the windows", res["B"]["mae"]))
        if "mae_sinusoid_files" in res["B"]:
            md.append(fmt_row("B on the sinusoid files only", res["B"]["mae_sinusoid_files"]))
        md.append(fmt_row("high-passed tau (before the linear map)", res["B"]["highpassed_tau_mae"]))
        sd = res["second_difference"]
        md.append(fmt_row("second differences, white-noise assumption", sd["white_mae"]))
        if "coloured_mae" in sd:
            md.append(fmt_row("second differences, corrected for A's lag-1/lag-2 colour", sd["coloured_mae"]))
        if res["A"]:
            a = res["A"]["reported"]
            md.append(fmt_row("lag-1 autocorrelation of A's residual", a["lag1"], 2))
            md.append(fmt_row("lag-2 autocorrelation of A's residual", a["lag2"], 2))
        md.append(fmt_row("lag-1 autocorrelation of B's residual", res["B"]["lag1"], 2))
        md.append("")
        if res["A"]:
            md += ["Method A, tolerance sweep (scale x the unit tolerance; inf: every nearest partner). "
                   "raw: without the linear mismatch correction; B on matched: method B's residual MAE on the "
                   "samples A matched at that scale.", "",
                   "| scale | pairs | samples matched | A mean | A raw mean | B on matched, mean | "
                   + " | ".join(f"A {j}" for j in JOINTS) + " |", "|---|---|---|---|---|---|" + "---|" * len(JOINTS)]
            for r in res["A"]["sweep"]:
                if not r["pairs"]:
                    md.append(f"| {r['scale']:g} | 0 | 0 | | | |" + " |" * len(JOINTS))
                    continue
                bm = f"{_mean(r['B_mae_on_matched']):.4f}" if r["B_mae_on_matched"] else "-"
                md.append(f"| {r['scale']:g} | {r['pairs']} | {r['matched_fraction']:.3f} | {r['mean_mae']:.4f} | "
                          f"{r['raw_mean_mae']:.4f} | {bm} | "
                          + " | ".join(f"{r['mae'][j]:.3f}" for j in JOINTS) + " |")
            md += ["", "| file | rows | period (samples) | repetitions |", "|---|---|---|---|"]
            md += [f"| {f['file']} | {f['rows']} | {f['period_samples']} | {f['repetitions']} |"
                   for f in res["A"]["files"]]
            md.append("")
        if res.get("recurrence"):
            r = res["recurrence"]
            md += [f"No repeated period: states recurring within a file (within x{r['tolerance_scale']:g} tolerance, "
                   f"at least {r['min_separation_s']:g} s apart, one closest partner per sample): {r['pairs']} pairs "
                   f"while moving ({r['pairs_at_rest_left_out']} pairs at rest at both ends left out), "
                   f"{r['matched_fraction']:.3f} of the samples matched.", ""]
    md += [f"White noise through B's high-pass has lag-1 autocorrelation {doc['highpass_white_lag1']:.3f}.", ""]
    return "\n".join(md)


def plot(name: str, res: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    bars = []
    if res["A"]:
        bars.append(("A: repeated periods", res["A"]["reported"]["mae"]))
    elif res.get("recurrence", {}).get("mae"):
        bars.append(("A: recurring states (no period)", res["recurrence"]["mae"]))
    bars += [("B: unpredictable above 5 Hz", res["B"]["mae"]),
             ("second differences (white)", res["second_difference"]["white_mae"])]
    fig, ax = plt.subplots(figsize=(9, 4))
    x = np.arange(len(JOINTS))
    wd = 0.8 / len(bars)
    for k, (label, d) in enumerate(bars):
        ax.bar(x + (k - (len(bars) - 1) / 2) * wd, [d[j] for j in JOINTS], wd, label=f"{label} (mean {_mean(d):.3f})")
    ax.set_xticks(x, JOINTS)
    ax.set_ylabel("noise MAE (N m)")
    ax.set_title(f"{name}: noise floor of the measured torque, per joint")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90, colors=64)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA_ROOT, help="folder holding the two real sets")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    t0 = time.time()
    sets = {}
    for name in SETS:
        sets[name] = run_set(name, args.data)
        print(f"{name}: done ({time.time() - t0:.0f} s)", flush=True)
    tol = BASE_TOL * TOL_SCALE
    doc = {"provenance": run_metadata(), "rate_hz": RATE_HZ, "seconds": round(time.time() - t0, 1),
           "tolerance": f"|d q| <= {tol[0]:g} rad, |d dq| <= {tol[7]:g} rad/s, |d ddq| <= {tol[14]:g} rad/s^2 "
                        f"on every joint (ddq: {default_ddq(RATE_HZ)}), partner searched within +-{SEARCH_SAMPLES} "
                        "samples of each period shift",
           "conversion": "single-copy MAE = mean |tau_1 - tau_2| / sqrt(2), after removing a per-file linear map "
                         "of the state difference: exact for two independent Gaussian copies",
           "method_b": f"Butterworth high-pass order {HP_ORDER} at {HP_HZ:g} Hz forward and backward; least squares on "
                       f"the centred {WINDOW}-sample windows of q and dq plus an intercept, two-fold over files",
           "highpass_white_lag1": highpass_white_lag1(RATE_HZ), "sets": sets}
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "noise_floor.json", doc)
    write_text_atomic(args.out / "noise_floor.md", markdown(doc))
    for name, res in sets.items():
        plot(name, res, args.out / f"{name}.png")
    print(markdown(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
