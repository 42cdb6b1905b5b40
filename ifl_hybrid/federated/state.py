"""The server's checkpoint: written atomically after every round, enough to resume exactly.

``RUN/state.npz`` holds the global arrays after round ``round`` (``w/<name>``, float32 as
sent), the server momentum's velocity (``v/<name>``, float64; only with server-momentum or server-lr),
with drift correction SCAFFOLD's control variates (the round's c, ``c/<name>``, and each client's last
c_i, ``ci/<j>/<name>`` for the j-th name of meta's ``client_controls``; float32 as sent) and ``meta``: a
JSON string with the round, the resolved config's fingerprint and
the per-round metric rows so far. Nothing else is needed to resume: client sampling,
client seeds and online-learning segment counts derive from (seed, round). The file is
written to a temporary name, fsynced and renamed (``atomic_io.write_bytes_atomic``), so an interrupted
run leaves the previous round's state, never a half-written one. ``RUN/metrics.csv`` is rewritten from the rows
after every round the same way.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ifl_hybrid.atomic_io import json_default, write_bytes_atomic, write_text_atomic
from ifl_hybrid.errors import DataFormatError

STATE_FILE = "state.npz"
METRICS_FILE = "metrics.csv"
FORMAT = "ifl_hybrid.federated.state/1"
METRIC_COLUMNS = ("round", "clients", "weights", "windows", "train_loss", "val_mean_mae", "global_val_mae",
                  "global_val_clients", "client_train_s",
                  "client_busy_s", "client_train_busy_s", "round_s", "overhead_s", "overhead_fraction",
                  "overhead_train_fraction",
                  "server_s", "segments", "test_mean_mae", "valid", "skipped", "rejected", "rejected_kinds",
                  "update_norms", "dp_noise_std")
"""Per-round CSV columns: clients/weights/windows/segments are ';'-joined per client (pool order);
train_loss and val_mean_mae (N m; each client's own model after training) are means weighted by the
aggregation weights; global_val_mae (N m): the new global model on every client's validation block,
weighted by their validation windows, every val-every rounds (global_val_clients: replies/asked); seconds:
client_train_s = sum of the clients' train_local times; client_busy_s / client_train_busy_s = time
at least one client was in its handler / in training (union of intervals, one clock per machine);
round_s = wall time from sending the round's messages to the aggregated weights; overhead_s =
round_s - client_busy_s (Flower's and Ray's share: messages, serialisation, dispatch, polling),
overhead_fraction = overhead_s / round_s; overhead_train_fraction = (round_s - client_train_busy_s) /
round_s (also counts the clients' own data loading); server_s = evaluation and checkpoint after it;
valid = replies that passed the checks, skipped = 1 when fewer than min-replies did (the previous
global model kept), rejected = ``client:kind`` per rejected reply, rejected_kinds = ``kind=count``,
update_norms = ||w_c - w_global||_2 per aggregated client, dp_noise_std = the DP noise's std in each
client's reply (z C; privacy.py)."""


def fingerprint(config: Mapping[str, Any]) -> str:
    """SHA-256 of the config keys that decide the weights (JSON, sorted keys)."""
    return hashlib.sha256(json.dumps(dict(config), sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class ServerState:
    """Global arrays after ``round`` (0: the initial model) and the metric rows of rounds 1 .. round."""

    round: int
    arrays: dict[str, np.ndarray]
    fingerprint: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    velocity: dict[str, np.ndarray] = field(default_factory=dict)
    """The server momentum's velocity after ``round`` (``strategies.server_step``; empty without momentum)."""
    control: dict[str, np.ndarray] = field(default_factory=dict)
    """SCAFFOLD's c after ``round``: the weighted mean of the round's clients' control variates, by parameter
    name (``strategies.mean_control``; empty without drift correction, or before the first round)."""
    client_controls: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    """Each client's last control variate c_i (its mean gradient of the last round it trained), by client name."""


def save_state(run_dir: str | os.PathLike[str], state: ServerState) -> Path:
    """Write RUN/state.npz atomically."""
    root = Path(run_dir)
    root.mkdir(parents=True, exist_ok=True)
    meta = {"format": FORMAT, "round": int(state.round), "fingerprint": state.fingerprint, "rows": state.rows,
            "keys": list(state.arrays), "velocity_keys": list(state.velocity), "control_keys": list(state.control),
            "client_controls": [[name, list(c)] for name, c in state.client_controls.items()]}
    buf = io.BytesIO()
    payload: dict[str, Any] = {f"w/{k}": np.asarray(v) for k, v in state.arrays.items()}
    payload |= {f"v/{k}": np.asarray(v, np.float64) for k, v in state.velocity.items()}
    payload |= {f"c/{k}": np.asarray(v, np.float32) for k, v in state.control.items()}
    payload |= {f"ci/{j}/{k}": np.asarray(v, np.float32) for j, c in enumerate(state.client_controls.values())
                for k, v in c.items()}
    np.savez(buf, meta=np.array(json.dumps(meta, default=json_default)), **payload)
    return write_bytes_atomic(root / STATE_FILE, buf.getvalue())


def load_state(run_dir: str | os.PathLike[str]) -> ServerState:
    """Read RUN/state.npz (DataFormatError naming the file when absent or not a state)."""
    path = Path(run_dir) / STATE_FILE
    if not path.is_file():
        raise DataFormatError(f"{path}: no server state to resume from (the run never finished a round?)")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[f"w/{k}"] for k in meta["keys"]}
            velocity = {k: z[f"v/{k}"] for k in meta.get("velocity_keys", [])}
            control = {k: z[f"c/{k}"] for k in meta.get("control_keys", [])}
            clients = {str(name): {k: z[f"ci/{j}/{k}"] for k in keys}
                       for j, (name, keys) in enumerate(meta.get("client_controls", []))}
    except (OSError, KeyError, ValueError) as exc:
        raise DataFormatError(f"{path}: not a readable server state ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise DataFormatError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    return ServerState(int(meta["round"]), arrays, str(meta["fingerprint"]), list(meta["rows"]), velocity, control,
                       clients)


def write_metrics_csv(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]]) -> Path:
    """The per-round rows as CSV (METRIC_COLUMNS), atomically."""
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=list(METRIC_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(r.get(k)) for k in METRIC_COLUMNS})
    return write_text_atomic(path, out.getvalue())


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list | tuple):
        return ";".join(str(_cell(x)) for x in v)
    return v
