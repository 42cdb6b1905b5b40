"""A client's prepared trajectories on disk, shared by every process of the machine.

Preparing a file (read, accelerations, model rate, the prior's torque at every sample) costs
seconds per client at the paper's scale; the in-process cache (``local._prepared``) keeps it
within one process, but a simulation spreads the clients over several Ray actors (each would
prepare each client again) and every ``study run`` starts new ones. Here each prepared file is
kept as ``<key>.npz`` under ``$IFL_HYBRID_DATA_CACHE`` (default ``~/.cache/ifl_hybrid/prepared``;
``off``: no disk cache), the key a SHA-256 of:

- the file's name and content (SHA-256 of its bytes; computed once per process per path, size and mtime);
- the robot spec, with the content of a custom URDF, the ``[data]`` table, the prior's config
  and fitted parameters (``None``: no prior torque);
- the source of the modules that decide the preparation (``ifl_hybrid/data``, ``ifl_hybrid/prior``,
  ``robot.py``): a changed algorithm never reads an old entry.

An entry is written to a temporary name and renamed (``atomic_io.atomic_open``), so a reader never sees half of one; an
unreadable entry is prepared again and replaced. Entries are never evicted (about 80 MB per
paper-profile arm and prior): delete the folder to reclaim the space.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import atomic_open
from ifl_hybrid.data.windows import PreparedTrajectory

FORMAT = "ifl_hybrid.prepared/1"
ENV = "IFL_HYBRID_DATA_CACHE"


def cache_dir() -> Path | None:
    """The cache folder, or None when ``$IFL_HYBRID_DATA_CACHE`` is ``off``."""
    value = os.environ.get(ENV, "")
    if value.lower() == "off":
        return None
    return Path(value) if value else Path.home() / ".cache" / "ifl_hybrid" / "prepared"


@functools.lru_cache(maxsize=1024)
def _file_sha(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def content_hash(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes (memoised by path, size and modification time)."""
    st = os.stat(path)
    return _file_sha(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=1)
def _source_hash() -> str:
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for f in sorted([*(root / "data").glob("*.py"), *(root / "prior").glob("*.py"), root / "robot.py"]):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def entry_key(path: str | os.PathLike[str], settings: dict[str, Any]) -> str:
    """The cache key of ``path`` prepared with ``settings`` (robot, data, prior: JSON-ready)."""
    robot = settings.get("robot") or {}
    extra = {"urdf_sha": content_hash(robot["urdf"]) if robot.get("urdf") else None}
    text = json.dumps({"format": FORMAT, "file": content_hash(path), "name": Path(path).name, "settings": settings,
                       "source": _source_hash(), **extra}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _save(target: Path, t: PreparedTrajectory) -> None:
    arrays: dict[str, Any] = {"q": t.q, "dq": t.dq, "tau": t.tau, **({"prior": t.prior} if t.prior is not None else {})}
    meta = {"name": t.name, "rate_hz": t.rate_hz, "resampled_from_hz": t.resampled_from_hz,
            "antialias_hz": t.antialias_hz}
    with atomic_open(target, "wb") as fh:  # a name of this process's own: processes preparing one file never clash
        np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)


def _load(source: Path) -> PreparedTrajectory | None:
    try:
        with np.load(source, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            return PreparedTrajectory(meta["name"], z["q"], z["dq"], z["tau"], float(meta["rate_hz"]),
                                      z["prior"] if "prior" in z.files else None, meta["resampled_from_hz"],
                                      meta["antialias_hz"])
    except (OSError, KeyError, ValueError):
        return None


def prepared_files(paths: Sequence[str | os.PathLike[str]], settings: dict[str, Any],
                   prepare: Callable[[list[str]], list[PreparedTrajectory]]) -> list[PreparedTrajectory]:
    """The files prepared with ``settings``: from the cache where an entry exists, else by
    ``prepare(missing paths)`` (the caller's ``data.prepare_files``), then stored."""
    folder = cache_dir()
    if folder is None:
        return prepare([str(p) for p in paths])
    keys = [entry_key(p, settings) for p in paths]
    found = {k: _load(folder / f"{k}.npz") for k in keys if (folder / f"{k}.npz").is_file()}
    missing = [str(p) for p, k in zip(paths, keys, strict=True) if found.get(k) is None]
    made = dict(zip(missing, prepare(missing), strict=True)) if missing else {}
    out = []
    for p, k in zip(paths, keys, strict=True):
        t = found.get(k)
        if t is None:
            t = made[str(p)]
            _save(folder / f"{k}.npz", t)
        out.append(t)
    return out
