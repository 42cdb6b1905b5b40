"""Shared fixtures: the real Baxter arms (nominal URDF) and the real recordings."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("FLWR_TELEMETRY_ENABLED", "0")
os.environ.setdefault("FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
VALENCIA = SHARED / "data" / "baxter-real-valencia2023"
POLYDOROS = SHARED / "data" / "baxter-real-polydoros2016"


@pytest.fixture(scope="session")
def left_arm():
    from ifl_hybrid.robot import load_arm

    return load_arm("baxter", side="left")


@pytest.fixture(scope="session")
def right_arm():
    from ifl_hybrid.robot import load_arm

    return load_arm("baxter", side="right")


@pytest.fixture(scope="session")
def valencia_dir() -> Path:
    if not VALENCIA.is_dir():
        pytest.fail(f"real Baxter data expected at {VALENCIA} (../shared/data beside the checkout)")
    return VALENCIA


@pytest.fixture(scope="session")
def polydoros_dir() -> Path:
    if not POLYDOROS.is_dir():
        pytest.fail(f"real Baxter data expected at {POLYDOROS} (../shared/data beside the checkout)")
    return POLYDOROS


@pytest.fixture(scope="module")
def one_torch_thread():
    """Torch on one thread for the module (deterministic and fast for tiny models), restored after."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
