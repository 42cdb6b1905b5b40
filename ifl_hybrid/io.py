"""Atomic result files: every writer goes through a temporary name and a rename, so an
interrupted run never leaves a half-written file.

The lowest layer of the package (it imports nothing of ifl_hybrid): data, federated state,
checkpoints, reports and the commands all write through it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy arrays and scalars and paths."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write JSON to ``path`` through a temporary file and a rename."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=json_default) + "\n")
    os.replace(tmp, p)
    return p


def write_text_atomic(path: str | os.PathLike[str], text: str, mode: int | None = None) -> Path:
    """Write text to ``path`` through a temporary file and a rename.

    ``mode`` (e.g. ``0o600`` for a private key): the temporary file is created with these
    permissions, so the text is never readable by others, not even for a moment.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    if mode is None:
        tmp.write_text(text)
    else:
        tmp.unlink(missing_ok=True)
        with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode), "w") as f:
            f.write(text)
        os.chmod(tmp, mode)  # whatever the umask
    os.replace(tmp, p)
    return p


def save_figure_atomic(fig: Any, path: str | os.PathLike[str], dpi: float | None = None,
                       colors: int | None = None) -> Path:
    """Save a matplotlib figure as PNG through a temporary file and a rename.

    ``colors``: quantise to a palette of that many colours (PIL, matplotlib's own dependency),
    which makes line plots several times smaller.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp.png")
    fig.savefig(tmp, dpi=dpi)
    if colors is not None:
        from PIL import Image

        img = Image.open(tmp).convert("RGB").quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
        img.save(tmp, optimize=True)
    os.replace(tmp, p)
    return p
