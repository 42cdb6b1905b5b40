"""Compiling generated C (CasADi's and the GRU kernel's) into one shared library with the system compiler."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from ifl_hybrid.errors import ConfigError


def compile_c(sources: list[tuple[Path, tuple[str, ...]]], library: Path, compiler: str = "gcc") -> list[str]:
    """Compile generated C (each source with its flags) into one shared library with the system compiler,
    in the library's folder; returns the commands it ran (relative names)."""
    if shutil.which(compiler) is None:
        raise ConfigError(f"export --format c: no C compiler {compiler!r} on PATH (the .c and .h are written)")
    d = library.parent
    cmds = [[compiler, *flags, "-fPIC", "-c", src.name, "-o", f"{src.stem}.o"] for src, flags in sources]
    cmds.append([compiler, "-shared", "-o", library.name, *(f"{src.stem}.o" for src, _ in sources), "-lm"])
    for cmd in cmds:
        res = subprocess.run(cmd, cwd=d, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            raise ConfigError(f"{d}: {' '.join(cmd)} failed ({res.stderr.strip()[:500]})")
    for src, _ in sources:
        (d / f"{src.stem}.o").unlink()
    return [" ".join(c) for c in cmds]


__all__ = ["compile_c"]
