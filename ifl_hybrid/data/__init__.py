"""Trajectory data: the Trajectory type, readers and writers of both file layouts."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ifl_hybrid.data.named_csv import read_named_csv, write_named_csv
from ifl_hybrid.data.paper_format import (
    N_COLUMNS,
    read_cube_sidecar,
    read_paper_file,
    read_text_file,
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

    A header with commas is a named-column CSV (any arm), unless its 21 columns are not
    named columns (``ang_left_s0 ...``: the paper's layout exported with commas); otherwise
    the file is in the paper's space-separated 21-column layout (Baxter), with or without a
    header row, whatever its suffix (both real Baxter sets are space separated under a
    ``.csv`` suffix). A binary file is refused naming it.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: no such file")
    first = read_text_file(p, first_line=True)
    if "," in first:
        fields = [f.strip() for f in first.split(",")]
        named = all(f == "time" or any(f.startswith(k + "_") for k in ("q", "dq", "ddq", "tau")) for f in fields)
        if not named and len(fields) == N_COLUMNS:  # the paper's 21 columns, exported with commas
            return read_paper_file(p, rate_hz=rate_hz, downsample=downsample, delimiter=",")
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
