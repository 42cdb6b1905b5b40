"""Trajectory data: the Trajectory type, readers and writers of both file layouts."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ifl_hybrid.data.named_csv import read_named_csv, write_named_csv
from ifl_hybrid.data.paper_format import (
    read_cube_sidecar,
    read_paper_file,
    write_cube_sidecar,
    write_paper_file,
)
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import DataFormatError

TRAJECTORY_SUFFIXES = (".csv", ".txt", ".dat")

__all__ = [
    "Trajectory",
    "expand_paths",
    "load_trajectory",
    "read_cube_sidecar",
    "read_named_csv",
    "read_paper_file",
    "write_cube_sidecar",
    "write_named_csv",
    "write_paper_file",
]


def load_trajectory(path: str | os.PathLike[str], rate_hz: float | None = None, downsample: int = 1) -> Trajectory:
    """Read a trajectory file in either layout.

    A header with commas is a named-column CSV (any arm); otherwise the file is in the
    paper's space-separated 21-column layout (Baxter), whatever its suffix (both real
    Baxter sets are space separated under a ``.csv`` suffix).
    """
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: no such file")
    with open(p) as fh:
        first = fh.readline()
    if "," in first:
        return read_named_csv(p, rate_hz=rate_hz).downsample(downsample)
    return read_paper_file(p, rate_hz=rate_hz, downsample=downsample)


def expand_paths(items: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Files and folders -> a sorted list of trajectory files (a folder gives its *.csv/*.txt/*.dat)."""
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.suffix in TRAJECTORY_SUFFIXES
                           and not f.name.startswith("."))
            if not found:
                raise DataFormatError(f"{p}: folder holds no trajectory files ({', '.join(TRAJECTORY_SUFFIXES)})")
            out.extend(found)
        elif p.is_file():
            out.append(p)
        else:
            raise DataFormatError(f"{p}: no such file or folder")
    return out
