"""What a dataset folder holds: per trajectory file its rows, rate, duration and cube."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ifl_hybrid.data import load_trajectory, read_cube_sidecar
from ifl_hybrid.data.paper_format import cube_sidecar_path
from ifl_hybrid.errors import DataFormatError


def describe_dataset(folder: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Per trajectory file of a dataset folder: rows, rate, duration and cube (min, max corners, m)."""
    root = Path(folder)
    if not root.is_dir():
        raise DataFormatError(f"{root}: no such dataset folder")
    files = sorted(f for f in root.glob("*.csv") if not f.name.startswith("."))
    if not files:
        raise DataFormatError(f"{root}: folder holds no trajectory files (*.csv)")
    rows = []
    for f in files:
        traj = load_trajectory(f)
        cube = read_cube_sidecar(f) if cube_sidecar_path(f).is_file() else None
        rows.append({"file": f.name, "rows": len(traj), "rate_hz": traj.rate_hz, "duration_s": traj.duration_s,
                     "cube_min": None if cube is None else cube[0].tolist(),
                     "cube_max": None if cube is None else cube[1].tolist()})
    return rows
