"""Studies: study.toml resolution, a small study run end to end (real training, real Flower
simulation, real tracking loop), resume, and the report's statistics against hand-worked figures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.studies import build_report, load_results, load_study
from ifl_hybrid.studies.report import anova, judge, summarise

STUDY = """
title = "tiny"
[dataset]
kind = "sim"
arm = "left"
seed = 0
[defaults]
hidden = 4
batch-size = 256
clients-per-round = 3
threads = 1
client-cpus = 1
validate = false
local-epochs = 1
[profiles.quick]
seeds = 2
rounds = 2
central-epochs = 1
eval-every = 1
[profiles.paper]
seeds = 30
rounds = 500
[matrix]
name = "{pool}/{method}/{model}"
pool = ["o70"]
method = ["centralised", "fedavg", "fedcubenq"]
model = ["hybrid"]
[[variants]]
name = "track/square"
method = "tracking"
motion = "square"
duration = 1.0
models = ["o70/centralised/hybrid", "o70/fedcubenq/hybrid"]
[paper]
"o70/fedavg/hybrid" = { mae = 0.355, r2 = 0.993 }
[[anova]]
a = "o70/fedavg/{model}"
b = "o70/fedcubenq/{model}"
[[claims]]
text = "cube below avg"
kind = "less"
a = "o70/fedcubenq/{model}"
b = "o70/fedavg/{model}"
"""


def _write(folder: Path, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "study.toml").write_text(text)
    return folder


def test_variant_labels_come_from_the_config_it_runs(tmp_path):
    """A variant's model and pool written as dotted keys or tables (the documented forms) label its results
    as what it trains: before, only the flat keys were read ("model.kind" = "brnn" was labelled hybrid/all,
    and a [defaults.model] table labelled "{'kind': 'brnn'}")."""
    text = '[dataset]\nkind = "sim"\n[profiles.quick]\nseeds = 1\n[defaults]\nhidden = 4\n'
    dotted = text + ('[[variants]]\nname = "dotted"\nmethod = "fedavg"\n'
                     '"model.kind" = "brnn"\n"federation.pool" = "n70"\n')
    s = load_study(_write(tmp_path / "d", dotted))
    v = s.variant("dotted")
    assert (v.model, v.pool) == ("brnn", "n70") and v.config.model.kind == "brnn"
    table = text.replace("[defaults]\n", "[defaults.model]\nkind = \"brnn\"\n[defaults]\n", 1)
    t = load_study(_write(tmp_path / "t", table + '[[variants]]\nname = "tabled"\nmethod = "fedavg"\n'))
    assert t.variant("tabled").model == "brnn" and t.variant("tabled").pool == "all"
    assert load_study(_write(tmp_path / "s", STUDY)).variant("o70/fedavg/hybrid").pool == "o70"   # flat keys too


def test_variants_resolve_with_precedence_and_bad_keys_are_named(tmp_path):
    s = load_study(_write(tmp_path / "s", STUDY), "quick")
    assert [v.name for v in s.variants] == ["o70/centralised/hybrid", "o70/fedavg/hybrid", "o70/fedcubenq/hybrid",
                                            "track/square"]
    fed = s.variant("o70/fedavg/hybrid")
    assert fed.settings["strategy"] == "fedavg" and fed.settings["rounds"] == 2 and fed.settings["hidden"] == 4
    assert s.seeds == 2 and load_study(tmp_path / "s", "paper").variant("o70/fedavg/hybrid").settings["rounds"] == 500
    assert load_study(tmp_path / "s", "quick", seeds=5).seeds == 5
    bad = _write(tmp_path / "bad", STUDY.replace("hidden = 4", "hiden = 4"))
    with pytest.raises(ConfigError, match=r"bad/study.toml: variant 'o70/centralised/hybrid': unknown key 'hiden'"):
        load_study(bad)
    with pytest.raises(ConfigError, match="unknown method 'fedsgd'"):
        load_study(_write(tmp_path / "m", STUDY.replace('"fedcubenq"]', '"fedsgd"]')))
    with pytest.raises(ConfigError, match="tracks model 'nope'"):
        load_study(_write(tmp_path / "t", STUDY.replace('"o70/fedcubenq/hybrid"]', '"nope"]')))
    sweep = STUDY + """
[profiles.sweep]
data-profile = "quick"
seeds = 1
variants = []
[profiles.sweep.matrix]
name = "{pool}/fedprox-mu{mu}/{model}"
pool = ["o70"]
method = ["fedprox"]
mu = [0, 0.01]
model = ["brnn"]
"""
    swept = load_study(_write(tmp_path / "sw", sweep), "sweep")  # a profile's own matrix replaces the study's
    assert [(v.name, v.settings["mu"], v.settings["strategy"]) for v in swept.variants] == [
        ("o70/fedprox-mu0/brnn", 0, "fedprox"), ("o70/fedprox-mu0.01/brnn", 0.01, "fedprox")]
    assert len(load_study(tmp_path / "sw", "quick").variants) == 4
    # extends: a profile starts from another's table (sub-tables included) and replaces what it sets
    short = load_study(_write(tmp_path / "ex", sweep + '[profiles.short]\nextends = "sweep"\nrounds = 3\n'), "short")
    assert [v.name for v in short.variants] == [v.name for v in swept.variants] and short.seeds == 1
    assert {v.settings["rounds"] for v in short.variants} == {3}
    assert all("rounds" not in v.settings for v in load_study(tmp_path / "ex", "sweep").variants)
    with pytest.raises(ConfigError, match=r"unknown profile 'nope' \(extended by 'short'\)"):
        load_study(_write(tmp_path / "ex2", sweep + '[profiles.short]\nextends = "nope"\n'), "short")
    loop = sweep + '[profiles.a]\nextends = "b"\n[profiles.b]\nextends = "a"\n'
    with pytest.raises(ConfigError, match=r"profiles extend each other in a loop: a -> b -> a"):
        load_study(_write(tmp_path / "ex3", loop), "a")
    with pytest.raises(ConfigError, match=r"unknown profile 'huge'; .* has: quick, paper"):
        load_study(tmp_path / "s", "huge")
    with pytest.raises(ConfigError, match="not a study folder"):
        load_study(tmp_path)
    # [dataset] plant: a plant variant of the simulator, and part of the cached dataset's name
    hard = load_study(_write(tmp_path / "h", STUDY.replace('seed = 0', 'seed = 0\nplant = "hard"')))
    assert hard.dataset["plant"] == "hard"
    with pytest.raises(ConfigError, match=r"p/study.toml: \[dataset\] plant must be one of default, hard, legacy"):
        load_study(_write(tmp_path / "p", STUDY.replace('seed = 0', 'seed = 0\nplant = "soft"')))


def _fake_runs(study, values: dict[str, list[float]]) -> None:
    """result.json files holding given per-seed mean MAEs (the report reads nothing else)."""
    for name, maes in values.items():
        v = study.variant(name)
        for seed, m in enumerate(maes):
            d = study.run_dir(v, seed)
            d.mkdir(parents=True, exist_ok=True)
            test = {"mean_mae": m, "r2_pooled": 1 - m / 10, "mae": {"s0": m, "s1": m}}
            (d / "result.json").write_text(json.dumps({"seed": seed, "test": test, "prior_test": None,
                                                       "provenance": {"git_commit": "abc"}}))


def test_anova_and_claims_match_hand_worked_figures(tmp_path):
    study = load_study(_write(tmp_path / "s", STUDY.replace("seeds = 2", "seeds = 3")), "quick")
    a, b = [0.50, 0.52, 0.54], [0.40, 0.41, 0.45]
    _fake_runs(study, {"o70/fedavg/hybrid": a, "o70/fedcubenq/hybrid": b})
    summary = summarise(study, load_results(study))
    # one-way ANOVA by hand: grand mean, between and within sums of squares, df (1, 4)
    ma, mb, g = np.mean(a), np.mean(b), np.mean(a + b)
    ssb = 3 * (ma - g) ** 2 + 3 * (mb - g) ** 2
    ssw = sum((x - ma) ** 2 for x in a) + sum((x - mb) ** 2 for x in b)
    f_hand = (ssb / 1) / (ssw / 4)
    t = anova(summary, "o70/fedavg/hybrid", "o70/fedcubenq/hybrid")
    assert t["df"] == [1, 4] and t["F"] == pytest.approx(f_hand, rel=1e-12) and 0 < t["p"] < 0.05
    none = anova(summary, "o70/fedavg/hybrid", "o70/centralised/hybrid")  # no runs of the second: no test
    assert none["F"] is None and none["p"] is None and none["df"] is None and none["n_b"] == 0
    assert summary["o70/fedavg/hybrid"]["mae"]["std"] == pytest.approx(np.std(a, ddof=1))
    c = judge(study.claims[0], summary, "hybrid")
    assert c["verdict"] == "holds" and c["reduction"] == pytest.approx((ma - mb) / ma)
    flipped = judge({"kind": "less", "a": "o70/fedavg/{model}", "b": "o70/fedcubenq/{model}"}, summary, "hybrid")
    assert flipped["verdict"] == "does not hold"
    out = build_report(study)
    text = out.read_text()
    assert "| o70/fedavg/hybrid | 3 | 0.520 ± 0.020 | 0.355 |" in text and "**holds**" in text
    assert (study.results / "boxplot_mae.png").stat().st_size > 1000


def test_report_takes_its_provenance_before_writing_its_outputs(tmp_path, monkeypatch):
    """Rebuilding a committed report rewrites tracked files: the commit it records must be read before
    the first of them is written, or a clean checkout reports itself dirty."""
    import ifl_hybrid.studies.report as report

    study = load_study(_write(tmp_path / "s", STUDY), "quick")
    _fake_runs(study, {"o70/fedavg/hybrid": [0.5, 0.52], "o70/fedcubenq/hybrid": [0.4, 0.41]})
    seen: list[list[str]] = []
    real = report.run_metadata

    def spy() -> dict:
        seen.append(sorted(p.name for p in study.results.iterdir() if p.is_file()))
        return {**real(), "git_commit": "c0ffee"}

    monkeypatch.setattr(report, "run_metadata", spy)
    build_report(study)
    assert seen == [[]]  # called once, before results.json, anova.json, ... report.md existed
    assert "report built at c0ffee (" in (study.results / "report.md").read_text()


def test_paired_tests_and_ratio_interval_match_hand_worked_figures(tmp_path):
    study = load_study(_write(tmp_path / "s", STUDY.replace("seeds = 2", "seeds = 5")), "quick")
    a = [0.50, 0.52, 0.54, 0.47, 0.61]
    b = [0.40, 0.41, 0.45, 0.44, 0.50]
    _fake_runs(study, {"o70/fedavg/hybrid": a, "o70/fedcubenq/hybrid": b[:4]})  # seed 4 missing for b
    summary = summarise(study, load_results(study))
    from ifl_hybrid.studies.report import paired

    q = paired(summary, "o70/fedavg/hybrid", "o70/fedcubenq/hybrid")
    assert q["seeds"] == [0, 1, 2, 3] and q["n"] == 4  # paired by seed: seed 4 has no partner
    d = np.array(a[:4]) - np.array(b[:4])  # paired t by hand: mean difference over its standard error
    t_hand = d.mean() / (d.std(ddof=1) / 2)
    assert q["t"] == pytest.approx(t_hand, rel=1e-12) and q["df"] == 3
    from scipy.stats import t as student

    assert q["p_t"] == pytest.approx(2 * student.sf(abs(t_hand), 3), rel=1e-9)
    # Wilcoxon by hand: differences 0.10, 0.11, 0.09, 0.03 all positive -> W = min(R+, R-) = 0, exact
    # two-sided p = 2 / 2^4 (only the all-positive and all-negative sign patterns reach W = 0)
    assert q["W"] == 0 and q["p_wilcoxon"] == pytest.approx(2 / 16)
    r = np.array(a[:4]) / np.array(b[:4])  # ratio interval: mean +- t(0.975, 3) sd / sqrt(4), t = 3.182446
    half = 3.182446305284263 * r.std(ddof=1) / 2
    assert q["ratio_mean"] == pytest.approx(r.mean()) and q["ratio_ci95"] == pytest.approx([r.mean() - half,
                                                                                           r.mean() + half])
    c = judge(study.claims[0], summary, "hybrid")
    assert c["paired"]["n"] == 4 and c["verdict_paired"] == "holds"  # p_t = 0.02 < 0.05
    build_report(study)
    text = (study.results / "report.md").read_text()
    assert "## Seed-paired tests" in text and f"{r.mean():.3f} [{r.mean() - half:.3f}" in text
    assert json.loads((study.results / "anova.json").read_text())[0]["paired"]["n"] == 4


def summary_rows(study, name: str, seed: int = 0) -> list[dict]:
    from ifl_hybrid.federated.state import load_state

    return load_state(study.run_dir(study.variant(name), seed)).rows


@pytest.mark.slow
def test_small_study_runs_resumes_and_reports(tiny_study_cache, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("IFL_HYBRID_STUDY_CACHE", str(tiny_study_cache))
    folder = _write(tmp_path / "tiny", STUDY)
    assert main(["study", "run", str(folder)]) == 0
    study = load_study(folder)
    results = load_results(study)
    assert all(len(results[v.name]) == 2 for v in study.variants)
    fed = results["o70/fedavg/hybrid"][0]
    assert fed["rounds"] == 2 and fed["test"]["mean_mae"] > 0 and fed["provenance"]["git_commit"]
    # the federated figures are the run's own summary (nothing recomputed differently)
    summary = json.loads((study.run_dir(study.variant("o70/fedavg/hybrid"), 0) / "summary.json").read_text())
    assert summary["test"]["mean_mae"] == fed["test"]["mean_mae"]
    # different seeds give different models
    assert results["o70/fedavg/hybrid"][0]["test"]["mean_mae"] != results["o70/fedavg/hybrid"][1]["test"]["mean_mae"]
    track = results["track/square"][0]["tracking"]
    assert list(track) == ["pd", "prior", "o70/centralised/hybrid", "o70/fedcubenq/hybrid", "plant"]
    assert track["plant"]["ee_rms_mm"] < track["pd"]["ee_rms_mm"]
    report = (study.results / "report.md").read_text()
    assert "o70/fedcubenq/hybrid" in report and "One-way ANOVA" in report and "cube below avg" in report
    assert (study.results / "boxplot_tracking_track_square.png").is_file()
    # regime and convergence: per run in result.json, in the report beside the paper's
    assert fed["regime"]["global_steps"] == pytest.approx(sum(np.mean([np.ceil(w / 256) for w in r["windows"]])
                                                              for r in summary_rows(study, "o70/fedavg/hybrid")))
    assert [p["round"] for p in fed["learning_curve"]] == [1, 2] and fed["learning_curve"][1]["global_val_mae"] > 0
    assert "## Regime" in report and "| **paper** (500 rounds" in report and "62,500" in report
    assert (study.results / "learning_curve_o70_hybrid.png").stat().st_size > 1000
    assert (study.run_dir(study.variant("o70/fedavg/hybrid"), 0) / "learning_curve.png").is_file()
    capsys.readouterr()
    # a second run does nothing; a removed result is run again (and only that one)
    assert main(["study", "run", str(folder)]) == 0
    assert "8 already done, 0 to run" in capsys.readouterr().out
    gone = study.run_dir(study.variant("o70/fedcubenq/hybrid"), 1)
    before = json.loads((gone / "result.json").read_text())["test"]["mean_mae"]
    shutil.rmtree(gone)
    assert main(["study", "run", str(folder), "--only", "o70/fed*"]) == 0
    out = capsys.readouterr().out
    assert "3 already done, 1 to run" in out
    assert json.loads((gone / "result.json").read_text())["test"]["mean_mae"] == before  # seeded: same figure
    assert main(["study", "report", str(folder)]) == 0
