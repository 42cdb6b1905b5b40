"""Atomic result files: every file and folder the package writes goes through ``atomic_path``,
so an interrupted run never leaves a half-written one and a reader sees the old or the new.

``atomic_path(target)`` yields a temporary path beside ``target`` (same folder, so the rename
never crosses file systems; a name unique to the process and the call:
``.<name>.<pid>.<n>.tmp``); the caller writes a file (or a folder) there. When the block ends
normally the temporary is fsynced (a folder: every file in it, then the folder), renamed onto
``target`` with ``os.replace`` and the folder holding it fsynced where the OS allows (POSIX), so
the new content survives a power cut once the block has returned. When the block raises, the
temporary is removed and ``target`` is untouched. A folder target is replaced by moving the old
folder aside (``.<name>.<pid>.<n>.old``) and deleting it after the rename, since no OS renames a
folder onto a non-empty one. ``atomic_open``, ``write_text_atomic``, ``write_bytes_atomic``,
``write_json_atomic`` and ``save_figure_atomic`` are its forms for the usual writes.

Every writer of the package goes through it (tests/test_atomic_write.py checks that). Below every
other module of the package (it imports nothing of ifl_hybrid), so the lowest layers use it too.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

_calls = itertools.count()
"""Numbers the temporary names within a process (threads writing the same target never share one)."""


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy arrays and scalars and paths."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _beside(target: Path, kind: str) -> Path:
    """A fresh name in ``target``'s folder: ``.<name>.<pid>.<n>.<kind>``."""
    return target.with_name(f".{target.name}.{os.getpid()}.{next(_calls)}.{kind}")


def _remove(path: Path) -> None:
    """Delete a file or folder if it is there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    """Flush a folder's entries (e.g. a rename into it) to disk, where the OS allows (not on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    """Flush to disk what was written at ``path``: the file, or every file and folder under the folder."""
    if not path.is_dir():
        _fsync_file(path)
        return
    for root, _dirs, files in os.walk(path):
        for f in files:
            _fsync_file(Path(root) / f)
        _fsync_dir(Path(root))


def _publish(tmp: Path, target: Path) -> None:
    """Rename the written ``tmp`` onto ``target`` (a folder over a folder: the old one moved aside first)."""
    if tmp.is_dir() and target.is_dir() and not target.is_symlink():
        old = _beside(target, "old")
        os.replace(target, old)
        try:
            os.replace(tmp, target)
        except BaseException:
            os.replace(old, target)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, target)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write a file or a folder at; on a normal exit it
    replaces ``path`` (module docstring), on an exception it is removed and ``path`` stays as it was.

    The parent folder is created if missing. Nothing exists at the yielded path yet.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _beside(target, "tmp")
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{tmp}: nothing was written for {target}")
        _fsync_tree(tmp)
        _publish(tmp, target)
    except BaseException:
        _remove(tmp)
        raise
    _fsync_dir(target.parent)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", *, perms: int | None = None) -> Iterator[IO[Any]]:
    """``open(path, mode)`` through ``atomic_path``: ``mode`` ``"w"`` (text) or ``"wb"``.

    ``perms`` (e.g. ``0o600`` for a private key): the temporary file is created with these
    permissions, so the content is never readable by others, not even for a moment.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes a whole file: mode 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 if perms is None else perms)
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
        if perms is not None:
            os.chmod(tmp, perms)  # whatever the umask


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes, mode: int | None = None) -> Path:
    """Write bytes to ``path`` atomically (``mode``: the file's permissions, see ``atomic_open``)."""
    with atomic_open(path, "wb", perms=mode) as fh:
        fh.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str, mode: int | None = None) -> Path:
    """Write text to ``path`` atomically.

    ``mode`` (e.g. ``0o600`` for a private key): the temporary file is created with these
    permissions, so the text is never readable by others, not even for a moment.
    """
    with atomic_open(path, "w", perms=mode) as fh:
        fh.write(text)
    return Path(path)


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write JSON (indented, numpy arrays and paths as ``json_default`` writes them) to ``path`` atomically."""
    return write_text_atomic(path, json.dumps(obj, indent=2, default=json_default) + "\n")


def save_figure_atomic(fig: Any, path: str | os.PathLike[str], dpi: float | None = None,
                       colors: int | None = None) -> Path:
    """Save a matplotlib figure as PNG atomically.

    ``colors``: quantise to a palette of that many colours (PIL, matplotlib's own dependency),
    which makes line plots several times smaller.
    """
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
        if colors is not None:
            from PIL import Image

            img = Image.open(tmp).convert("RGB").quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
            img.save(tmp, format="PNG", optimize=True)
    return Path(path)
