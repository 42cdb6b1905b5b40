"""The two real Baxter sets of ../shared/data as the real-data scripts use them: folder, number of
cross-validation folds, and the held-out test files that no script may read (the same test files
as studies/real_valencia and studies/real_polydoros)."""

from __future__ import annotations

from pathlib import Path

from ifl_hybrid.data import expand_paths

DATA_ROOT = Path(__file__).resolve().parents[2] / "shared" / "data"
RATE_HZ = 100.0
SETS = {  # name: (folder under the data root, number of folds, held-out test files: never read)
    "valencia": ("baxter-real-valencia2023", 3, (
        "sin_XYZ_12s_T2_Tz_6T_r10_ang_vel_torq.csv",
        "sin_XYZ_15s_T2_5_Tz_6T_r18_ang_vel_torq.csv",
        "sin_XYZ_8s_T2_Tz_4T_r5_ang_vel_torq.csv",
    )),
    "polydoros": ("baxter-real-polydoros2016", 4, ("pickplace_09.csv", "pickplace_10.csv")),
}


def training_files(name: str, data_root: Path = DATA_ROOT) -> list[Path]:
    """The set's files less its held-out test files, sorted by name."""
    folder, _, test = SETS[name]
    files = sorted((p for p in expand_paths([data_root / folder]) if p.name not in test), key=lambda p: p.name)
    assert not {p.name for p in files} & set(test)
    return files


def make_folds(files: list[Path], k: int) -> list[list[Path]]:
    """``k`` folds of the sorted files, file i in fold i mod k."""
    files = sorted(files, key=lambda p: p.name)
    return [files[i::k] for i in range(k)]


def set_folds(name: str, data_root: Path = DATA_ROOT) -> list[list[Path]]:
    """The folds of set ``name`` (its training files only)."""
    return make_folds(training_files(name, data_root), SETS[name][1])


def cv_splits(name: str, data_root: Path = DATA_ROOT) -> list[tuple[list[Path], list[Path]]]:
    """(training files, held-out fold) for each leave-files-out fold of ``set_folds``, in fold order."""
    folds = set_folds(name, data_root)
    return [([f for j, other in enumerate(folds) if j != k for f in other], fold) for k, fold in enumerate(folds)]


def link_fleet(root: Path, train: list[Path], test: list[Path]) -> Path:
    """``root`` as a ``federate`` fleet folder: train/ and test/ holding links to the ``train`` and ``test`` files."""
    for sub, group in (("train", train), ("test", test)):
        (root / sub).mkdir(parents=True, exist_ok=True)
        for f in group:
            link = root / sub / f.name
            if not link.exists():
                link.symlink_to(f.resolve())
    return root
