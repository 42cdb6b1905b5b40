"""A study's figures from its saved runs: table, box plots, ANOVA, claims, markdown report.

Everything here reads ``result.json`` files only, so ``ifl-hybrid study report`` rebuilds
the report without running anything. Written into STUDY/results/PROFILE/:

- ``results.csv`` / ``results.json``: per variant, mean and std over seeds of the mean
  MAE (N m), every joint's MAE and the pooled r^2 (the paper's eq. 6), beside the paper's;
- ``boxplot_mae.png`` / ``boxplot_r2.png``: per-seed values, one panel per first name part
  (the pool), like the paper's Fig. 3; tracking studies get ``boxplot_tracking.png``;
- ``anova.json``: one-way ANOVA (``scipy.stats.f_oneway``) between the two variants of each
  ``[[anova]]`` entry: F(1, n_a + n_b - 2) and p; beside it (``paired``) the seed-paired tests
  (``paired``: paired t, Wilcoxon signed-rank, mean per-seed ratio a/b with its 95 % interval);
- ``claims.json``: each ``[[claims]]`` entry with its numbers and verdict;
- ``learning_curve_<pool>_<model>.png``: the federated variants' global validation and test MAE
  against the round (each seed, and their mean), to tell a converged variant from an unconverged one;
- the regime table: windows per client, local steps per round, steps along the global path and
  passes per sample of every variant (``federated/regime.py``) beside the paper's;
- ``report.md``: all of it with the paper's figures beside ours and the provenance.

Claims (``{model}`` in a name expands to every model kind of the study):

- ``less``: mean MAE of ``a`` below ``b``; verdict ``holds`` when the ANOVA p < 0.05,
  ``same direction, not significant`` when lower but p >= 0.05, else ``does not hold``;
  ``verdict_paired``: the same with the paired t-test's p (with ``paired``: the paired figures);
  ``expect``: the paper's relative reduction (b - a) / b, printed beside ours;
- ``order``: the ``variants`` in increasing mean MAE;
- ``close``: |a - b| / b <= ``within``;
- ``stable``: (max - min) / min of the ``variants``' mean MAE <= ``within``.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import save_figure_atomic, write_json_atomic, write_text_atomic
from ifl_hybrid.federated.regime import PAPER_REGIME, REGIME_LABELS, plot_learning_curves
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.studies.execute import load_results
from ifl_hybrid.studies.spec import Study

SIGNIFICANCE = 0.05


def _stats(values: list[float]) -> dict[str, float | int | None]:
    a = np.asarray(values, float)
    if a.size == 0:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n": int(a.size)}


def summarise(study: Study, results: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """By variant: per-seed values and their mean/std (learning variants) or tracking figures."""
    out: dict[str, dict[str, Any]] = {}
    for v in study.variants:
        rows = results.get(v.name, [])
        if v.method == "tracking":
            ctrls: dict[str, list[float]] = {}
            for r in rows:
                for name, m in r["tracking"].items():
                    ctrls.setdefault(name, []).append(float(m["ee_rms_mm"]))
            out[v.name] = {"method": v.method, "seeds": [r["seed"] for r in rows],
                           "ee_rms_mm": {k: {"values": x, **_stats(x)} for k, x in ctrls.items()}}
            continue
        mae = [float(r["test"]["mean_mae"]) for r in rows]
        r2 = [float(r["test"]["r2_pooled"]) for r in rows]
        joints = list(rows[0]["test"]["mae"]) if rows else []
        prior = [float(r["prior_test"]["mean_mae"]) for r in rows if r.get("prior_test")]
        prior_names = sorted({str(r["prior_test"].get("name")) for r in rows if r.get("prior_test")})
        out[v.name] = {
            "method": v.method, "model": v.model, "pool": v.pool, "seeds": [r["seed"] for r in rows],
            "mae": {"values": mae, **_stats(mae)}, "r2": {"values": r2, **_stats(r2)},
            "joint_mae": {j: _stats([float(r["test"]["mae"][j]) for r in rows]) for j in joints},
            "prior_mae": _stats(prior), "prior_name": ", ".join(prior_names), "paper": study.paper.get(v.name, {}),
            "regime": {k: _stats([float(r["regime"][k]) for r in rows if r.get("regime")])["mean"]
                       for k in REGIME_LABELS},
            "round_s": _stats([float(r["median_round_s"]) for r in rows if r.get("median_round_s")])["mean"],
            "curves": [r["learning_curve"] for r in rows if r.get("learning_curve")],
        }
    return out


def anova(summary: dict[str, dict[str, Any]], a: str, b: str) -> dict[str, Any]:
    """One-way ANOVA of the per-seed mean MAE of variants a and b."""
    from scipy.stats import f_oneway

    xa, xb = summary[a]["mae"]["values"], summary[b]["mae"]["values"]
    res: dict[str, Any] = {"a": a, "b": b, "n_a": len(xa), "n_b": len(xb), "df": [1, len(xa) + len(xb) - 2]}
    if len(xa) < 2 or len(xb) < 2 or (np.ptp(xa) == 0 and np.ptp(xb) == 0):
        return res | {"F": None, "p": None, "df": None, "note": "needs >= 2 seeds per variant and some spread"}
    f, p = f_oneway(xa, xb)
    return res | {"F": float(f), "p": float(p), "paired": paired(summary, a, b)}


def paired(summary: dict[str, dict[str, Any]], a: str, b: str) -> dict[str, Any]:
    """Seed-paired tests of the per-seed mean MAE of ``a`` against ``b`` (the same seed: the same sampling
    schedule and initial weights): paired t (``scipy.stats.ttest_rel``, df n - 1), Wilcoxon signed-rank
    (``scipy.stats.wilcoxon``, two-sided; exact for small n without ties), and the per-seed ratio a / b:
    its mean and 95 % interval (mean +- t_{0.975, n-1} sd / sqrt(n))."""
    from scipy import stats

    ia = dict(zip(summary[a]["seeds"], summary[a]["mae"]["values"], strict=True))
    ib = dict(zip(summary[b]["seeds"], summary[b]["mae"]["values"], strict=True))
    seeds = sorted(set(ia) & set(ib))
    xa, xb = np.array([ia[k] for k in seeds], float), np.array([ib[k] for k in seeds], float)
    out: dict[str, Any] = {"seeds": seeds, "n": len(seeds)}
    if len(seeds) < 2:
        return out | {"note": "needs >= 2 seeds run by both variants"}
    ratio = xa / xb
    half = float(stats.t.ppf(0.975, len(seeds) - 1) * ratio.std(ddof=1) / math.sqrt(len(seeds)))
    out |= {"ratio_mean": float(ratio.mean()), "ratio_ci95": [float(ratio.mean()) - half, float(ratio.mean()) + half],
            "mean_difference": float((xa - xb).mean())}
    d = xa - xb
    if np.all(d == 0):
        return out | {"t": None, "p_t": None, "W": None, "p_wilcoxon": None, "note": "identical per-seed values"}
    t = stats.ttest_rel(xa, xb)
    w = stats.wilcoxon(xa, xb)
    return out | {"t": float(t.statistic), "df": len(seeds) - 1, "p_t": float(t.pvalue), "W": float(w.statistic),
                  "p_wilcoxon": float(w.pvalue)}


def _models(study: Study) -> list[str]:
    return list(dict.fromkeys(v.model for v in study.variants if v.method != "tracking"))


def _kinds(study: Study, spec: dict[str, Any]) -> list[str]:
    """The model kinds an anova or claim entry expands over: every kind when it names ``{model}``, else once."""
    return _models(study) if any("{model}" in str(x) for x in spec.values()) else ["-"]


def _expand(names: list[str], model: str) -> list[str]:
    return [n.replace("{model}", model) for n in names]


def _mean(summary: dict[str, dict[str, Any]], name: str) -> float | None:
    s = summary.get(name)
    return None if s is None or "mae" not in s else s["mae"]["mean"]


def judge(claim: dict[str, Any], summary: dict[str, dict[str, Any]], model: str) -> dict[str, Any]:
    """A claim's numbers and verdict for one model kind."""
    kind = str(claim.get("kind", "less"))
    out: dict[str, Any] = {"text": claim.get("text", ""), "kind": kind, "model": model}
    if kind in ("less", "close"):
        a, b = _expand([str(claim["a"]), str(claim["b"])], model)
        ma, mb = _mean(summary, a), _mean(summary, b)
        out |= {"a": a, "b": b, "mae_a": ma, "mae_b": mb}
        if ma is None or mb is None:
            return out | {"verdict": "no results"}
        rel = (mb - ma) / mb
        if kind == "less":
            test = anova(summary, a, b)
            pair = test.get("paired") or paired(summary, a, b)
            out |= {"reduction": rel, "expected_reduction": claim.get("expect"), "F": test.get("F"), "p": test.get("p"),
                    "paired": pair, "verdict_paired": _verdict(ma, mb, pair.get("p_t"))}
            return out | {"verdict": _verdict(ma, mb, test.get("p"))}
        within = float(claim.get("within", 0.2))
        return out | {"relative_gap": -rel, "within": within,
                      "verdict": "holds" if abs(rel) <= within else "does not hold"}
    names = _expand([str(n) for n in claim["variants"]], model)
    means = [_mean(summary, n) for n in names]
    out |= {"variants": names, "mae": means}
    if any(m is None for m in means):
        return out | {"verdict": "no results"}
    ms = [float(m) for m in means]  # type: ignore[arg-type]
    if kind == "order":
        return out | {"verdict": "holds" if all(x < y for x, y in itertools.pairwise(ms)) else "does not hold"}
    within = float(claim.get("within", 0.2))
    spread = (max(ms) - min(ms)) / min(ms)
    return out | {"spread": spread, "within": within, "verdict": "holds" if spread <= within else "does not hold"}


def _verdict(ma: float, mb: float, p: float | None) -> str:
    """``less``: does not hold unless a < b; holds when also p < SIGNIFICANCE."""
    if ma >= mb:
        return "does not hold"
    return "holds" if p is not None and p < SIGNIFICANCE else "same direction, not significant"


def _fmt(s: dict[str, Any] | None, digits: int = 3) -> str:
    if not s or s.get("mean") is None:
        return "-"
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}" if s.get("n", 0) > 1 else f"{s['mean']:.{digits}f}"


def _num(x: Any, digits: int = 3) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def boxplots(study: Study, summary: dict[str, dict[str, Any]]) -> list[Path]:
    """Per-seed MAE and r^2 box plots, one panel per pool (first name part); tracking: EE RMS per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    learn = [v for v in study.variants if v.method != "tracking" and summary[v.name]["mae"]["n"]]
    for key, label in (("mae", "mean MAE over joints, N m"), ("r2", "pooled r$^2$ (eq. 6)")):
        if not learn:
            break
        panels = list(dict.fromkeys(v.name.split("/")[0] for v in learn))
        models = list(dict.fromkeys(v.model for v in learn))
        fig, axes = plt.subplots(len(models), len(panels), figsize=(max(4.0, 3.0 * len(panels)), 3.4 * len(models)),
                                 squeeze=False)
        for row, model in enumerate(models):
            for ax, panel in zip(axes[row], panels, strict=True):
                vs = [v for v in learn if v.name.split("/")[0] == panel and v.model == model]
                if not vs:
                    ax.set_visible(False)
                    continue
                ax.boxplot([summary[v.name][key]["values"] for v in vs], showmeans=True)
                names = ["/".join(p for p in v.name.split("/")[1:] if p != model) or v.name for v in vs]
                ax.set_xticks(range(1, len(vs) + 1), names, rotation=45, ha="right", fontsize=8)
                ax.set_title(f"{panel}, {model}", fontsize=9)
                ax.grid(axis="y", alpha=0.3)
            axes[row][0].set_ylabel(label, fontsize=8)
        fig.suptitle(f"{study.title} ({study.profile}, {study.seeds} seeds)", fontsize=10)
        fig.tight_layout()
        paths.append(save_figure_atomic(fig, study.results / f"boxplot_{key}.png", dpi=110))
        plt.close(fig)
    for v in study.variants:
        if v.method != "tracking" or not summary[v.name]["seeds"]:
            continue
        ctrls = summary[v.name]["ee_rms_mm"]
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.boxplot([c["values"] for c in ctrls.values()], showmeans=True)
        ax.set_xticks(range(1, len(ctrls) + 1), list(ctrls), rotation=30, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("end-effector RMS tracking error, mm")
        ax.set_title(f"{v.name} ({study.profile}, {len(summary[v.name]['seeds'])} seeds)", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        paths.append(save_figure_atomic(fig, study.results / f"boxplot_tracking_{v.name.replace('/', '_')}.png",
                                        dpi=110))
        plt.close(fig)
    return paths


def learning_curves(study: Study, summary: dict[str, dict[str, Any]]) -> list[Path]:
    """``learning_curve_<pool>_<model>.png``: each federated variant's global validation and test MAE
    against the round (its seeds thin, their mean thick), one plot per pool (first name part) and model."""
    groups: dict[tuple[str, str], dict[str, list[Any]]] = {}
    for v in study.variants:
        if v.federated and summary[v.name].get("curves"):
            groups.setdefault((v.name.split("/")[0], v.model), {})[v.name] = summary[v.name]["curves"]
    return [plot_learning_curves(study.results / f"learning_curve_{pool}_{model}.png", curves,
                                 f"{study.title}: {pool}, {model} ({study.profile})")
            for (pool, model), curves in groups.items()]


def _regime_lines(study: Study, summary: dict[str, dict[str, Any]]) -> list[str]:
    rows = [v for v in study.variants if v.method != "tracking" and summary[v.name].get("regime", {}).get(
        "global_steps") is not None]
    if not rows:
        return []
    head = " | ".join(REGIME_LABELS.values())
    lines = ["", "## Regime (optimizer steps at the run's batch; mean over seeds)", "",
             f"| variant | {head} | s per round |", "|---|" + "---|" * (len(REGIME_LABELS) + 1),
             "| **paper** (500 rounds, 4 of 18 clients, 10 epochs, batch 1,024) | "
             + " | ".join(f"{PAPER_REGIME[k]:,.0f}" for k in REGIME_LABELS) + " | - |"]
    for v in rows:
        g = summary[v.name]["regime"]
        lines.append(f"| {v.name} | " + " | ".join(f"{g[k]:,.0f}" if g.get(k) is not None else "-"
                                                  for k in REGIME_LABELS)
                     + f" | {_num(summary[v.name].get('round_s'), 2)} |")
    return lines


def _csv(study: Study, summary: dict[str, dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    joints: list[str] = next((list(s["joint_mae"]) for s in summary.values() if s.get("joint_mae")), [])
    w.writerow(["variant", "method", "model", "pool", "n", "mae_mean", "mae_std", "r2_mean", "r2_std",
                "paper_mae", "paper_r2", "prior_mae", *(f"mae_{j}" for j in joints)])
    for v in study.variants:
        s = summary[v.name]
        if v.method == "tracking":
            continue
        w.writerow([v.name, v.method, v.model, v.pool, s["mae"]["n"], s["mae"]["mean"], s["mae"]["std"],
                    s["r2"]["mean"], s["r2"]["std"], s["paper"].get("mae"), s["paper"].get("r2"),
                    s["prior_mae"]["mean"], *(s["joint_mae"].get(j, {}).get("mean") for j in joints)])
    return buf.getvalue()


def build_report(study: Study) -> Path:
    """Write every output from the saved runs; returns the report's path. The provenance is taken
    before the first output is written: rebuilding a committed report rewrites tracked files, which
    must not mark the report's own commit dirty."""
    meta = run_metadata()
    results = load_results(study)
    summary = summarise(study, results)
    tests = [anova(summary, a, b) for spec in study.anova for m in _kinds(study, spec)
             for a, b in [_expand([str(spec["a"]), str(spec["b"])], m)] if a in summary and b in summary]
    claims = [judge(c, summary, m) for c in study.claims for m in _kinds(study, c)]
    res = study.results
    write_json_atomic(res / "results.json", {"variants": summary, "profile": study.profile, "seeds": study.seeds})
    write_text_atomic(res / "results.csv", _csv(study, summary))
    write_json_atomic(res / "anova.json", tests)
    write_json_atomic(res / "claims.json", claims)
    plots = boxplots(study, summary) + learning_curves(study, summary)
    return write_text_atomic(res / "report.md", _markdown(study, results, summary, tests, claims, plots, meta))


def _markdown(study: Study, results: dict[str, list[dict[str, Any]]], summary: dict[str, dict[str, Any]],
              tests: list[dict[str, Any]], claims: list[dict[str, Any]], plots: list[Path],
              meta: dict[str, Any]) -> str:
    commits = sorted({r["provenance"]["git_commit"] for rows in results.values() for r in rows
                      if r.get("provenance", {}).get("git_commit")})
    n_runs = sum(len(s["seeds"]) for s in summary.values())
    devices = sorted({r.get("device", "cpu") for rows in results.values() for r in rows})
    lines = [f"# {study.title}: {study.profile} profile", "",
             f"Generated by `ifl-hybrid study report {study.folder}` from {n_runs} saved runs "
             f"({study.seeds} seeds per variant). Runs made at commit(s) {', '.join(commits) or '-'}; "
             f"report built at {meta['git_commit']} ({meta['created']}). Device(s): {', '.join(devices) or '-'} "
             f"on {meta['platform']}.", ""]
    ds = study.dataset
    lines += [f"Dataset: {ds.get('kind', 'sim')}"
              + (f", {ds.get('path')}" if ds.get("path") else
                 f" (simulated, {study.data_profile} profile, seed {ds.get('seed', 0)})"),
              ""]
    learn = [v for v in study.variants if v.method != "tracking"]
    if learn:
        lines += ["## Results (test set; mean ± std over seeds)", "",
                  "| variant | seeds | MAE N m | paper MAE | r^2 | paper r^2 | its prior | prior MAE |",
                  "|---|---|---|---|---|---|---|---|"]
        for v in learn:
            s = summary[v.name]
            lines.append(f"| {v.name} | {s['mae']['n']} | {_fmt(s['mae'])} | {_num(s['paper'].get('mae'))} | "
                         f"{_fmt(s['r2'])} | {_num(s['paper'].get('r2'))} | {s.get('prior_name') or '-'} | "
                         f"{_fmt(s['prior_mae'])} |")
        joints: list[str] = next((list(summary[v.name]["joint_mae"]) for v in learn if summary[v.name]["joint_mae"]),
                                 [])
        if joints:
            lines += ["", "MAE per joint, N m (mean over seeds):", "",
                      "| variant | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints)]
            for v in learn:
                jm = summary[v.name]["joint_mae"]
                lines.append(f"| {v.name} | " + " | ".join(_num(jm.get(j, {}).get("mean")) for j in joints) + " |")
    lines += _regime_lines(study, summary)
    for v in study.variants:
        if v.method != "tracking" or not summary[v.name]["seeds"]:
            continue
        lines += ["", f"## Tracking: {v.name} (end-effector RMS error, mm, mean ± std over seeds)", "",
                  "| controller | EE RMS mm |", "|---|---|"]
        for name, st in summary[v.name]["ee_rms_mm"].items():
            lines.append(f"| {name} | {_fmt(st, 4)} |")
    if tests:
        lines += ["", "## One-way ANOVA (per-seed mean MAE)", "", "| a | b | F | df | p |", "|---|---|---|---|---|"]
        for t in tests:
            p = "-" if t.get("p") is None else f"{t['p']:.3g}"
            df = "-" if t.get("df") is None else f"({t['df'][0]}, {t['df'][1]})"
            lines.append(f"| {t['a']} | {t['b']} | {_num(t.get('F'))} | {df} | {p} |")
        pairs = [t for t in tests if (t.get("paired") or {}).get("ratio_mean") is not None]
        if pairs:
            lines += ["", "## Seed-paired tests (the same seed: the same client schedule and initial weights)", "",
                      "| a | b | seeds | mean ratio a/b [95 % CI] | paired t (df) | p (t) | Wilcoxon W | p (W) |",
                      "|---|---|---|---|---|---|---|---|"]
            for t in pairs:
                q = t["paired"]
                lo, hi = q["ratio_ci95"]
                lines.append(f"| {t['a']} | {t['b']} | {q['n']} | {q['ratio_mean']:.3f} [{lo:.3f}, {hi:.3f}] | "
                             f"{_num(q.get('t'))} ({q.get('df', '-')}) | {_p(q.get('p_t'))} | {_num(q.get('W'), 1)} | "
                             f"{_p(q.get('p_wilcoxon'))} |")
    if claims:
        lines += ["", "## The paper's claims on these runs", "", "| claim | model | numbers | verdict |",
                  "|---|---|---|---|"]
        for c in claims:
            lines.append(f"| {c['text']} | {c['model']} | {_claim_numbers(c)} | **{c['verdict']}** |")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    lines += ["", "## Settings", "", "```", *_settings_lines(study), "```", ""]
    return "\n".join(lines)


def _claim_numbers(c: dict[str, Any]) -> str:
    if c["verdict"] == "no results":
        return "-"
    if c["kind"] == "less":
        exp = c.get("expected_reduction")
        p = c.get("p")
        return (f"{_num(c.get('mae_a'))} vs {_num(c.get('mae_b'))} N m, "
                f"reduction {_num(100 * (c.get('reduction') or 0), 1)} %"
                + (f" (paper {100 * exp:.0f} %)" if exp is not None else "")
                + (f", ANOVA p = {p:.3g}" if p is not None else "")
                + _paired_numbers(c.get("paired") or {}, c.get("verdict_paired")))
    if c["kind"] == "close":
        return (f"{_num(c.get('mae_a'))} vs {_num(c.get('mae_b'))} N m, "
                f"gap {_num(100 * (c.get('relative_gap') or 0), 1)} % (within {100 * c['within']:.0f} %)")
    means = ", ".join(f"{n} {_num(m)}" for n, m in zip(c["variants"], c["mae"], strict=True))
    if c["kind"] == "stable":
        return f"{means}; spread {_num(100 * (c.get('spread') or 0), 1)} % (within {100 * c['within']:.0f} %)"
    return means


def _p(p: float | None) -> str:
    return "-" if p is None else f"{p:.3g}"


def _paired_numbers(q: dict[str, Any], verdict: str | None) -> str:
    if q.get("ratio_mean") is None:
        return ""
    lo, hi = q["ratio_ci95"]
    return (f"; paired over {q['n']} seeds: ratio {q['ratio_mean']:.3f} [{lo:.3f}, {hi:.3f}], t-test p = "
            f"{_p(q.get('p_t'))}, Wilcoxon p = {_p(q.get('p_wilcoxon'))} (paired verdict: {verdict})")


def _settings_lines(study: Study) -> list[str]:
    first = {k: v for k, v in study.variants[0].settings.items()}
    common = {k: v for k, v in first.items() if all(v2.settings.get(k) == v for v2 in study.variants)}
    out = [f"profile {study.profile}, seeds 0..{study.seeds - 1}"]
    out += [f"{k.replace('_', '-')} = {v}" for k, v in sorted(common.items())]
    return out
