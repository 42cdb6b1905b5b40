"""Provenance of every run: package version, git commit, interpreter, time.

Every command that writes results writes, beside them, the resolved config with
``run_metadata()`` (package version, git commit, Python, platform, time). The result
files themselves are written atomically by ``ifl_hybrid.atomic_io``.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
from pathlib import Path
from typing import Any


def package_version() -> str:
    """The installed ifl_hybrid version (or the source tree's when not installed)."""
    try:
        from importlib.metadata import version

        return version("ifl_hybrid")
    except Exception:  # not installed: running from a source tree
        from ifl_hybrid import __version__

        return __version__


def git_commit() -> str | None:
    """The commit of the source tree the package runs from, with ``+dirty`` when it has changes."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return os.environ.get("IFL_HYBRID_GIT_COMMIT")
    return sha + ("+dirty" if dirty else "") if sha else None


def run_metadata() -> dict[str, Any]:
    """Version, commit, interpreter and time of this run."""
    return {
        "package": "ifl_hybrid",
        "version": package_version(),
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
