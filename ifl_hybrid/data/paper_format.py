"""The paper's published trajectory layout, and its bounding-cube sidecar.

A trajectory file is space separated text with one header row and 21 columns:
joint positions q (7, rad), joint velocities dq (7, rad/s) and commanded torques
tau (7, N m), each in Baxter's joint order s0 s1 e0 e1 w0 w1 w2. Header names
are not relied on (the two real Baxter sets name them differently).

The paper's raw files are 500 Hz and its models use 100 Hz (every 5th row); the
real Baxter recordings in ``shared/data`` are already at about 100 Hz. The rate
of a file is, in order: the ``rate_hz`` argument, the ``rate_hz`` of a
``manifest.json`` in the same folder (datasets written by this toolkit), or
``DEFAULT_RATE_HZ``. The manifest's ``arm`` (left/right) goes into
``Trajectory.meta["arm"]``: using such a file with the other arm is an error.

The cube sidecar ``<file>.cube`` holds the trajectory's axis-aligned bounding
cube of end-effector positions in the arm's base frame, in metres: two rows of
three numbers (min corner x y z, then max corner x y z); lines starting with
``#`` are comments.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import atomic_open, write_text_atomic
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import DataFormatError

PAPER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
N_COLUMNS = 3 * len(PAPER_JOINTS)
DEFAULT_RATE_HZ = 100.0
"""Rate assumed for a paper-layout file with no manifest and no explicit rate (both real sets)."""


def manifest_value(path: Path, key: str) -> object | None:
    """The value of ``key`` in a ``manifest.json`` beside ``path``, if there is one."""
    manifest = path.parent / "manifest.json"
    if not manifest.is_file():
        return None
    try:
        return json.loads(manifest.read_text()).get(key)
    except (json.JSONDecodeError, OSError, AttributeError) as exc:
        raise DataFormatError(f"{manifest}: cannot read manifest: {exc}") from exc


def manifest_rate(path: Path) -> float | None:
    """The ``rate_hz`` recorded in a ``manifest.json`` beside ``path``, if any."""
    rate = manifest_value(path, "rate_hz")
    return None if rate is None else float(rate)  # type: ignore[arg-type]


def read_text_file(path: Path, first_line: bool = False) -> str:
    """The text of a trajectory file (only its first line with ``first_line``); a binary (non UTF-8)
    file is a DataFormatError naming it."""
    try:
        if first_line:
            with open(path) as fh:
                return fh.readline()
        return path.read_text()
    except UnicodeDecodeError as exc:
        raise DataFormatError(f"{path}: not a text file (byte {exc.start} is not UTF-8 text); trajectory files are "
                              f"text: the paper layout or a named-column CSV (docs/data-formats.md)") from None


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def _parse_numeric(path: Path, lines: list[str], expected_cols: int, first_line: int = 2,
                   delimiter: str | None = None) -> np.ndarray:
    rows = []
    for i, line in enumerate(lines, start=first_line):  # line 1 is the header, when there is one
        if not line.strip():
            continue
        fields = line.split(delimiter)
        if len(fields) != expected_cols:
            raise DataFormatError(f"{path}: row {i} has {len(fields)} columns, expected {expected_cols}")
        rows.append(fields)
    if not rows:
        raise DataFormatError(f"{path}: no data rows after the header")
    try:
        data = np.array(rows, dtype=float)
    except ValueError as exc:
        raise DataFormatError(f"{path}: non-numeric value: {exc}") from exc
    return data


def read_paper_file(
    path: str | os.PathLike[str],
    rate_hz: float | None = None,
    downsample: int = 1,
    delimiter: str | None = None,
) -> Trajectory:
    """Read one trajectory in the paper's 21-column layout.

    A first row of 21 numbers is data (a file without header, read whole), any other
    first row the header.

    Args:
        path: the text file.
        rate_hz: sampling rate of the file's rows (see the module docstring for the default).
        downsample: keep every ``downsample``-th row (5 turns the paper's 500 Hz into 100 Hz).
        delimiter: the column separator (None: white space; "," for a comma-separated export).

    Raises:
        DataFormatError: missing or empty file, wrong column count, non-numeric or non-finite value.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: no such file")
    text = read_text_file(p)
    lines = text.splitlines()
    if not lines or not any(line.strip() for line in lines):
        raise DataFormatError(f"{p}: empty file (expected a header row and {N_COLUMNS} columns)")
    header = [h.strip() for h in lines[0].split(delimiter)]
    if len(header) != N_COLUMNS:
        raise DataFormatError(f"{p}: header has {len(header)} columns, expected {N_COLUMNS} (q, dq, tau x 7)")
    headerless = all(_is_number(h) for h in header)
    if headerless:
        header = [f"{kind}_{j}" for kind in ("q", "dq", "tau") for j in PAPER_JOINTS]
    data = _parse_numeric(p, lines if headerless else lines[1:], N_COLUMNS, 1 if headerless else 2, delimiter)
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataFormatError(f"{p}: non-finite value in column {col + 1} ({header[col]}) at row "
                              f"{row + (1 if headerless else 2)}")
    rate = rate_hz if rate_hz is not None else (manifest_rate(p) or DEFAULT_RATE_HZ)
    n = len(PAPER_JOINTS)
    traj = Trajectory(
        q=data[:, :n],
        dq=data[:, n : 2 * n],
        tau=data[:, 2 * n :],
        rate_hz=float(rate),
        joint_names=PAPER_JOINTS,
        source=str(p),
        meta={"arm": manifest_value(p, "arm")},
    )
    return traj.downsample(downsample)


def write_paper_file(path: str | os.PathLike[str], traj: Trajectory, header_prefix: str = "") -> Path:
    """Write a trajectory in the paper's layout (atomically: ``atomic_io.atomic_open``)."""
    if traj.n_joints != len(PAPER_JOINTS):
        raise DataFormatError(f"{traj.source}: the paper layout holds 7 joints, this trajectory has {traj.n_joints}")
    p = Path(path)
    names = [f"{header_prefix}{kind}_{j}" for kind in ("q", "dq", "tau") for j in PAPER_JOINTS]
    body = np.concatenate([traj.q, traj.dq, traj.tau], axis=1)
    with atomic_open(p) as fh:
        fh.write(" ".join(names) + "\n")
        np.savetxt(fh, body, fmt="%.9g", delimiter=" ")
    return p


def cube_sidecar_path(path: str | os.PathLike[str]) -> Path:
    """Where the cube sidecar of a trajectory file lies: ``<file>.cube``."""
    p = Path(path)
    return p.with_name(p.name + ".cube")


def write_cube_sidecar(path: str | os.PathLike[str], lo: np.ndarray, hi: np.ndarray, frame: str) -> Path:
    """Write the bounding cube (min corner, max corner; m, in ``frame``) beside a trajectory file."""
    side = cube_sidecar_path(path)
    lo, hi = np.asarray(lo, float).reshape(3), np.asarray(hi, float).reshape(3)
    text = (
        f"# bounding cube of the end-effector path, metres, frame {frame}\n"
        f"# row 1: min x y z; row 2: max x y z\n"
        f"{lo[0]:.9g} {lo[1]:.9g} {lo[2]:.9g}\n{hi[0]:.9g} {hi[1]:.9g} {hi[2]:.9g}\n"
    )
    write_text_atomic(side, text)
    return side


def read_cube_sidecar(path: str | os.PathLike[str]) -> np.ndarray:
    """The (2, 3) cube (min corner, max corner) of a trajectory file, from its sidecar."""
    side = cube_sidecar_path(path)
    if not side.is_file():
        raise DataFormatError(f"{side}: no cube sidecar for {path}")
    rows = [line.split() for line in side.read_text().splitlines() if line.strip() and not line.startswith("#")]
    try:
        cube = np.array(rows, dtype=float)
    except ValueError as exc:
        raise DataFormatError(f"{side}: non-numeric cube: {exc}") from exc
    if cube.shape != (2, 3):
        raise DataFormatError(f"{side}: a cube is 2 rows of 3 numbers, got shape {cube.shape}")
    return cube
