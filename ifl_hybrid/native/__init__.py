"""Native CPU kernels, compiled on first use and cached: the fused GRU recurrence of the BRNN.

``bigru()`` returns the ``torch.ops.ifl_hybrid_native`` namespace with ``bigru_forward``
and ``bigru_backward`` (C++ source: ``bigru_source.BIGRU_CPP``), or None when they cannot
be had: no C++ compiler, a failed build (logged as a warning with the compiler's message),
or ``IFL_HYBRID_NATIVE=0`` in the environment (advised on CPUs without AVX2, where the
kernels are slower than torch's MKL code). The callers then run the same recurrence as
torch operations (slower; the same results to float32 rounding).

The library is built with the system's ``g++`` (or ``$CXX``) against the installed torch's
headers and libraries, for this CPU (``-march=native``), into ``$IFL_HYBRID_NATIVE_CACHE``
(default ``~/.cache/ifl_hybrid/native``) under a name that hashes the source, the flags, the
torch and Python versions and the CPU's model and flags, so another torch or another CPU
builds its own copy. The build compiles in a temporary folder and links to a temporary name
that is renamed onto the library (``atomic_io.atomic_path``), so processes that start together (a
Flower simulation's clients) never load a half-written library; a build takes about 10 s here.
``python -m ifl_hybrid.native`` builds it now (``make setup`` does).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch

from ifl_hybrid.atomic_io import atomic_path
from ifl_hybrid.native.bigru_source import BIGRU_CPP

log = logging.getLogger(__name__)

ARCH = os.environ.get("IFL_HYBRID_NATIVE_ARCH", "native")
"""The -march the kernels are built for: this CPU, unless ``$IFL_HYBRID_NATIVE_ARCH`` says another
(e.g. x86-64-v3 for AVX2 only: how the kernels run on CPUs without AVX-512)."""
COMPILE_FLAGS = ["-O3", f"-march={ARCH}", "-ffast-math", "-fno-finite-math-only", "-mrecip=vec-div", "-fopenmp",
                 "-fPIC", "-std=c++20"]
"""-fopenmp: at::parallel_for is a header template whose ``#pragma omp parallel`` needs it; the
library links torch's own libgomp (never a second OpenMP runtime). -ffast-math (reassociation,
vectorised floor, reciprocal division) but -fno-finite-math-only, so that a NaN reaching the
kernels comes out as NaN; only when compiling, not when linking, where it would link
crtfastmath.o and flush denormals in the whole process."""

BUILD_TIMEOUT_S = 600
"""A compile or link step that takes longer is given up (about 10 s here)."""

_lock = threading.Lock()
_state: dict[str, Any] = {}
_enabled = [True]


def cache_dir() -> Path:
    """Where built libraries are kept: ``$IFL_HYBRID_NATIVE_CACHE`` or ``~/.cache/ifl_hybrid/native``."""
    return Path(os.environ.get("IFL_HYBRID_NATIVE_CACHE") or Path.home() / ".cache" / "ifl_hybrid" / "native")


def _cpu_signature() -> str:
    try:
        info = Path("/proc/cpuinfo").read_text().splitlines()
        wanted = [ln for ln in info if ln.startswith(("model name", "flags"))][:2]
        return "\n".join(wanted)
    except OSError:
        return platform.processor()


def _build_commands(src: Path, obj: Path, lib: Path) -> list[list[str]]:
    from torch.utils import cpp_extension

    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if cxx is None:
        raise RuntimeError("no C++ compiler (g++ or c++) on PATH")
    abi = int(torch.compiled_with_cxx11_abi())
    inc = [f"-I{p}" for p in cpp_extension.include_paths()]
    libdir = cpp_extension.library_paths()[0]
    compile_cmd = [cxx, *COMPILE_FLAGS, f"-D_GLIBCXX_USE_CXX11_ABI={abi}", *inc, "-c", str(src), "-o", str(obj)]
    gomp = Path(libdir) / "libgomp.so.1"  # torch's OpenMP runtime (pip wheels bundle it)
    omp = [str(gomp)] if gomp.exists() else ["-fopenmp"]
    link_cmd = [cxx, "-shared", str(obj), f"-L{libdir}", "-lc10", "-ltorch_cpu", *omp, f"-Wl,-rpath,{libdir}",
                "-o", str(lib)]
    return [compile_cmd, link_cmd]


def library_path() -> Path:
    """Where this source, torch and CPU's library is (or would be) cached."""
    key = hashlib.sha256()
    for part in (BIGRU_CPP.encode(), " ".join(COMPILE_FLAGS).encode(), torch.__version__.encode(),
                 _cpu_signature().encode(), platform.python_version().encode()):
        key.update(part)
        key.update(b"\0")
    return cache_dir() / f"bigru-{key.hexdigest()[:16]}.so"


def build(lib: Path) -> Path:
    """Compile and link bigru.cpp into ``lib`` (atomically); raises RuntimeError naming the failing step."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp, atomic_path(lib) as tmp_lib:
        src, obj = Path(tmp) / "bigru.cpp", Path(tmp) / "bigru.o"
        src.write_text(BIGRU_CPP)
        for cmd in _build_commands(src, obj, tmp_lib):
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
            except subprocess.TimeoutExpired as exc:
                raise RuntimeError(f"building bigru.cpp failed: {cmd[0]} ran over {BUILD_TIMEOUT_S} s") from exc
            if proc.returncode != 0:
                raise RuntimeError(f"building bigru.cpp failed ({cmd[0]} exit {proc.returncode}):\n"
                                   f"{proc.stderr[-4000:]}")
    return lib


def bigru() -> Any | None:
    """The loaded ``torch.ops.ifl_hybrid_native`` ops, building them first if needed; None if unavailable."""
    if not _enabled[0]:
        return None
    with _lock:
        if "ops" in _state:
            return _state["ops"]
        ops = None
        if os.environ.get("IFL_HYBRID_NATIVE", "1") != "0":
            try:
                lib = library_path()
                if not lib.exists():
                    log.info("building the native GRU kernels into %s", lib)
                    build(lib)
                torch.ops.load_library(str(lib))
                ops = torch.ops.ifl_hybrid_native
            except (OSError, RuntimeError) as exc:
                log.warning("native GRU kernels unavailable, using the torch version: %s", exc)
        _state["ops"] = ops
        return ops


@contextlib.contextmanager
def disabled() -> Iterator[None]:
    """Within this block ``bigru()`` returns None: the torch-operations version runs (tests, comparisons)."""
    prev, _enabled[0] = _enabled[0], False
    try:
        yield
    finally:
        _enabled[0] = prev


def main() -> int:
    """``python -m ifl_hybrid.native``: build the kernels now (``make setup`` does) and say where they are."""
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    ops = bigru()
    print(f"native GRU kernels: {library_path()}" if ops is not None else
          "native GRU kernels unavailable: training uses torch operations")
    return 0
