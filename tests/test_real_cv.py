"""The real-data CV folds (studies/real_sets.py, used by studies/real_cv and studies/ddq_selection): never a
held-out test file, every training file once."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "real_sets.py"


def _load():
    spec = importlib.util.spec_from_file_location("real_sets", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


cv = _load()


def test_make_folds_round_robin_on_sorted_names():
    files = [Path(f"f{i}.csv") for i in (3, 0, 5, 1, 4, 2)]
    folds = cv.make_folds(files, 3)
    assert [[p.name for p in f] for f in folds] == [["f0.csv", "f3.csv"], ["f1.csv", "f4.csv"], ["f2.csv", "f5.csv"]]


@pytest.mark.parametrize("name", list(cv.SETS))
def test_folds_exclude_test_files_and_cover_training_files_once(name, valencia_full, polydoros_full):
    folder, k, test = cv.SETS[name]
    data_root = valencia_full.parent  # the full sets (../shared/data, cv.DATA_ROOT, unless $IFL_HYBRID_SHARED_DATA)
    assert polydoros_full.parent == data_root
    root = data_root / folder
    folds = cv.set_folds(name, data_root)
    assert len(folds) == k
    names = [p.name for f in folds for p in f]
    assert not set(names) & set(test)
    on_disk = sorted(p.name for p in root.glob("*.csv"))
    assert set(test) <= set(on_disk)
    assert sorted(names) == sorted(set(on_disk) - set(test))  # each training file in exactly one fold
    assert len(names) == len(set(names))
    sizes = {len(f) for f in folds}
    assert max(sizes) - min(sizes) <= 1
