"""Named-column CSV trajectories for any arm.

Comma separated, one header row. Columns: ``time`` (s, optional), and for every
joint ``q_<joint>`` (rad), ``dq_<joint>`` (rad/s), optional ``ddq_<joint>``
(rad/s^2) and ``tau_<joint>`` (N m), joint names as in the URDF. Joints are
taken in the order of their ``q_`` columns. Accelerations, when absent, are left
None and estimated on use by ``Trajectory.with_accelerations`` (the default of
:func:`ifl_hybrid.data.derivatives.default_ddq` or a chosen ``--ddq`` estimator),
from the time column (kept in ``meta["time"]``) when present, otherwise the declared rate.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import atomic_open
from ifl_hybrid.data.trajectory import Trajectory
from ifl_hybrid.errors import DataFormatError

KINDS = ("q", "dq", "ddq", "tau")


def _split_column(name: str) -> tuple[str, str] | None:
    for kind in ("ddq", "dq", "tau", "q"):  # longest prefix first: ddq_ before dq_ before q_
        if name.startswith(kind + "_") and len(name) > len(kind) + 1:
            return kind, name[len(kind) + 1 :]
    return None


def read_named_csv(path: str | os.PathLike[str], rate_hz: float | None = None) -> Trajectory:
    """Read a named-column CSV trajectory (see the module docstring).

    Raises:
        DataFormatError: empty file, unknown or missing column, non-numeric or non-finite
            value (names the column and row), time not increasing, no rate.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: no such file")
    from ifl_hybrid.data.paper_format import read_text_file

    lines = [ln for ln in read_text_file(p).splitlines() if ln.strip()]
    if not lines:
        raise DataFormatError(f"{p}: empty file (expected a header row of named columns)")
    header = [h.strip() for h in lines[0].split(",")]
    cols: dict[str, dict[str, int]] = {k: {} for k in KINDS}
    time_col = None
    joints: list[str] = []
    for i, h in enumerate(header):
        if h == "time":
            time_col = i
            continue
        parsed = _split_column(h)
        if parsed is None:
            raise DataFormatError(
                f"{p}: unknown column {h!r} (expected time, q_<joint>, dq_<joint>, ddq_<joint>, tau_<joint>)")
        kind, joint = parsed
        if joint in cols[kind]:
            raise DataFormatError(f"{p}: column {h!r} appears twice")
        cols[kind][joint] = i
        if kind == "q":
            joints.append(joint)
    if not joints:
        raise DataFormatError(f"{p}: no q_<joint> columns in the header")
    for kind in ("dq", "tau"):
        for j in joints:
            if j not in cols[kind]:
                raise DataFormatError(f"{p}: missing column {kind}_{j}")
    for kind in KINDS:
        extra = set(cols[kind]) - set(joints)
        if extra:
            raise DataFormatError(f"{p}: column {kind}_{sorted(extra)[0]} has no matching q_{sorted(extra)[0]}")
    has_ddq = bool(cols["ddq"])
    if has_ddq and set(cols["ddq"]) != set(joints):
        missing = sorted(set(joints) - set(cols["ddq"]))
        raise DataFormatError(f"{p}: ddq given for some joints only; missing column ddq_{missing[0]}")
    if len(lines) < 2:
        raise DataFormatError(f"{p}: no data rows after the header")
    rows = []
    for r, line in enumerate(lines[1:], start=2):
        fields = line.split(",")
        if len(fields) != len(header):
            raise DataFormatError(f"{p}: row {r} has {len(fields)} columns, expected {len(header)}")
        rows.append(fields)
    try:
        data = np.array(rows, dtype=float)
    except ValueError as exc:
        raise DataFormatError(f"{p}: non-numeric value: {exc}") from exc
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataFormatError(f"{p}: non-finite value in column {header[col]} at row {row + 2}")

    def block(kind: str) -> np.ndarray:
        return data[:, [cols[kind][j] for j in joints]]

    time = data[:, time_col] if time_col is not None else None
    if time is not None:
        dt = np.diff(time)
        if np.any(dt <= 0):
            row = int(np.argmax(dt <= 0)) + 1
            raise DataFormatError(
                f"{p}: time goes backwards or repeats at row {row + 2} (t={time[row]:g} after {time[row - 1]:g})"
            )
        rate = 1.0 / float(np.median(dt)) if dt.size else (rate_hz or 1.0)
    elif rate_hz is not None:
        rate = float(rate_hz)
    else:
        raise DataFormatError(f"{p}: no time column: declare the sampling rate (rate_hz / --rate)")
    return Trajectory(
        q=block("q"), dq=block("dq"), tau=block("tau"), ddq=block("ddq") if has_ddq else None, rate_hz=rate,
        joint_names=tuple(joints), source=str(p), meta={"time": time},
    )


def write_named_csv(path: str | os.PathLike[str], traj: Trajectory, include_ddq: bool = True) -> Path:
    """Write a trajectory as a named-column CSV with a time column (atomically: ``atomic_io.atomic_open``)."""
    p = Path(path)
    names = ["time"]
    blocks = [np.arange(len(traj))[:, None] / traj.rate_hz]
    kinds = [("q", traj.q), ("dq", traj.dq)]
    if include_ddq and traj.ddq is not None:
        kinds.append(("ddq", traj.ddq))
    kinds.append(("tau", traj.tau))
    for kind, arr in kinds:
        names += [f"{kind}_{j}" for j in traj.joint_names]
        blocks.append(arr)
    with atomic_open(p) as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, np.concatenate(blocks, axis=1), fmt="%.9g", delimiter=",")
    return p
