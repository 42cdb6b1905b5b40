"""studies/table2_spatial/aggregation_weights.py: the seed-paired weight comparison, worked by hand on two
tiny fake runs (metrics.csv and result.json as the federated runner writes them)."""

from __future__ import annotations

import json
import runpy
from pathlib import Path
from types import SimpleNamespace

import pytest

from ifl_hybrid.errors import DataFormatError

SCRIPT = Path(__file__).resolve().parents[1] / "studies" / "table2_spatial" / "aggregation_weights.py"
agg = SimpleNamespace(**runpy.run_path(str(SCRIPT)))  # run_name is not __main__: defines, does not run
HEADER = "round,clients,weights,windows,train_loss,update_norms\n"


def _run(folder: Path, rows: list[str], mae: float) -> None:
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text(HEADER + "".join(r + "\n" for r in rows))
    (folder / "result.json").write_text(json.dumps({"test": {"mean_mae": mae}}))


def test_pair_figures_match_hand_worked_values(tmp_path):
    runs = tmp_path / "runs"
    # two rounds of clients a (100 windows), b (10), c (50): median size 50, so only b is "small"
    _run(runs / "x/fedavg/brnn/seed0", ["1,a;b,0.9;0.1,100;10,0.1,2;4", "2,b;c,0.2;0.8,10;50,0.1,1;3"], 2.0)
    _run(runs / "x/fedcubenq/brnn/seed0", ["1,a;b,0.5;0.5,100;10,0.1,2;6", "2,b;c,0.6;0.4,10;50,0.1,1;1"], 1.5)
    p = agg.compare_pair(runs, "x/fedavg/brnn", "x/fedcubenq/brnn")
    m = p["mean"]
    assert p["seeds"] == 1 and p["rounds"] == 2
    assert m["weight_l1"] == pytest.approx(((0.4 + 0.4) + (0.4 + 0.4)) / 2)
    assert m["small_share_a"] == pytest.approx((0.1 + 0.2) / 2) and m["small_share_b"] == pytest.approx((0.5 + 0.6) / 2)
    assert m["update_norm_a"] == pytest.approx((3 + 2) / 2) and m["update_norm_b"] == pytest.approx((4 + 1) / 2)
    assert m["ratio_b_a"] == pytest.approx(0.75) and p["corr_weight_l1_ratio"] is None  # one seed: no correlation
    assert "| x/fedcubenq/brnn vs x/fedavg/brnn | 1 x 2 | 0.800 |" in agg.report([p], "test")
    assert agg.compare_pair(runs, "x/fedavg/brnn", "x/nothing/brnn") is None
    _run(runs / "y/fedavg/brnn/seed0", ["1,a;c,0.5;0.5,100;50,0.1,1;1"], 1.0)  # other clients: not seed-paired
    with pytest.raises(DataFormatError, match="sampled different clients"):
        agg.compare_pair(runs, "x/fedavg/brnn", "y/fedavg/brnn")
