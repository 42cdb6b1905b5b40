"""The paper's client pools from dataset file names."""

from __future__ import annotations

import pytest

from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.sim.workspaces import PAPER_CENTRES


@pytest.fixture()
def folder(tmp_path):
    for a, b in PAPER_CENTRES:
        for m in ("random", "spiral", "square", "circle"):
            (tmp_path / f"{m}_p{a}_t{b}.csv").write_text("x\n")
    (tmp_path / "manifest.json").write_text("{}")
    return tmp_path


def test_all_o70_n70(folder):
    pool = build_pool("all", folder)
    assert len(pool) == 18
    names = [c.name for c in pool.clients]
    assert names[:5] == ["random_p15_t70_1", "random_p15_t70_2", "spiral_p15_t70_1", "spiral_p15_t70_2",
                         "spiral_p15_t70_3"]
    assert "random_p-15_t105" in names and "spiral_p90_t105" in names
    o70, n70 = build_pool("o70", folder), build_pool("n70", folder)
    assert len(o70) == 10 and len(n70) == 8
    assert {c.name for c in o70.clients} | {c.name for c in n70.clients} == set(names)
    assert all(c.name.split("_t")[1].startswith("70") for c in o70.clients)
    assert sorted(p.name for p in pool.test_files) == sorted(
        ["square_p15_t70.csv", "circle_p15_t70.csv", "square_p60_t70.csv", "circle_p60_t70.csv"])


def test_scalability_and_other_pools(folder):
    for k in (4, 6, 9):
        pool = build_pool(f"scal{k}", folder)
        assert len(pool) == k
        assert sum(len(c.pieces) for c in pool.clients) == 18
    assert len(build_pool("right", folder)) == 12
    sq = build_pool("task-square", folder)
    assert len(sq) == 6 and all(p.name.startswith("square") for p in sq.test_files)
    spot = build_pool("task-spot", folder)
    assert len(spot) == 12 and all(p.name.startswith("random") for p in spot.test_files)


def test_bad_pools(folder, tmp_path):
    with pytest.raises(ConfigError, match="unknown pool 'everything'"):
        build_pool("everything", folder)
    (folder / "spiral_p60_t70.csv").unlink()
    with pytest.raises(DataFormatError, match=r"missing spiral_p60_t70\.csv"):
        build_pool("all", folder)
    with pytest.raises(DataFormatError, match="dataset folder not found"):
        build_pool("all", tmp_path / "nope")
