"""Fault injection for tests and measurements: the server tells a client to misbehave.

``faults = "CLIENT:ROUND:KIND[=VALUE],..."`` (FederatedConfig key, ``--faults``): CLIENT is a
pool name or index, ROUND a round number or ``*`` (every round it is sampled in). The server
puts the client's fault into its round task (``LocalTask.fault``); the client applies it
(``apply_fault``, called by ``local.train_round`` after training). Kinds:

| kind | the client |
|---|---|
| ``crash`` | dies: ``os._exit(1)`` in its process (in simulation the Ray actor dies) |
| ``error`` | raises (Flower sends the server an error reply) |
| ``delay=S`` | sleeps S s before replying (a straggler; past ``round-timeout`` it is a dropout) |
| ``nan`` | sends NaN in its first array |
| ``shape`` | sends its first array with its last row missing |
| ``names`` | sends its first array under another name |
| ``dtype`` | sends float64 arrays |
| ``scale=S`` | poisons: sends ``w_global + S (w - w_global)`` (default S = -5) |
| ``noise=S`` | poisons: adds N(0, S^2) to every weight (default S = 1) |
| ``windows=Q`` | lies about its training windows (default 10^9) |
| ``forged-cube`` | sends a 2 cm cube 3 m in front of the arm (outside its reach) |
| ``forged-cube=X,Y,Z,E`` | sends the cube of side E m at corner (X, Y, Z) m (written with ``;``: ``forged-cube=0.5;0.5;0.5;0.01``) |
"""  # noqa: E501 - rows of a markdown table cannot be wrapped

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ifl_hybrid.config.federation import Fault


def fault_for(faults: Sequence[Fault], name: str, index: int, server_round: int) -> str:
    """The fault spec (``kind[=value]``) client ``name`` / ``index`` has in ``server_round``, or ""."""
    return next((f.spec() for f in faults if f.matches(name, index, server_round)), "")


def apply_fault(spec: str, arrays: dict[str, np.ndarray], windows: int, cube: np.ndarray,
                global_arrays: dict[str, np.ndarray], seed: int = 0) -> tuple[dict[str, np.ndarray], Any, np.ndarray]:
    """Client side: (arrays, windows, cube) as the fault ``spec`` makes the client send them
    (or the crash, error or delay itself)."""
    if not spec:
        return arrays, windows, cube
    kind, _, value = spec.partition("=")
    nums = [float(v) for v in value.split(";")] if value else []
    first = next(iter(arrays))
    out = dict(arrays)
    if kind == "crash":
        os._exit(1)
    if kind == "error":
        raise RuntimeError("injected fault: error")
    if kind == "delay":
        time.sleep(nums[0])
    elif kind == "nan":
        a = out[first].copy()
        a.flat[0] = np.nan
        out[first] = a
    elif kind == "shape":
        out[first] = out[first][:-1]
    elif kind == "names":
        out[first + ".forged"] = out.pop(first)
    elif kind == "dtype":
        out = {k: v.astype(np.float64) for k, v in out.items()}
    elif kind == "scale":
        out = {k: (global_arrays[k] + nums[0] * (v - global_arrays[k])).astype(v.dtype) for k, v in out.items()}
    elif kind == "noise":
        rng = np.random.default_rng(seed)
        out = {k: (v + rng.normal(0.0, nums[0], v.shape)).astype(v.dtype) for k, v in out.items()}
    elif kind == "windows":
        windows = int(nums[0])
    elif kind == "forged-cube":
        lo = np.array(nums[:3])
        cube = np.stack([lo, lo + nums[3]])
    return out, windows, cube
