"""Federated training: pure aggregation functions here; Flower glue in client_app / server_app.

Importing this package does not import Flower: the run-level names (``federated_config``,
``run_federated``, ``load_state``, ...) are loaded on first use.
"""

from typing import Any

from ifl_hybrid.config.federation import STRATEGIES
from ifl_hybrid.federated.fedcube import (
    PAPER_HIGH,
    PAPER_LOW,
    REFERENCE_CODE_HIGH,
    fedcube_weights,
    normalise_scores,
    overlap_scores,
)
from ifl_hybrid.federated.strategies import (
    Aggregate,
    ClientUpdate,
    aggregate,
    aggregation_weights,
    client_seed,
    sample_clients,
    segments_used,
    weighted_average,
)

_LAZY = {
    "federated_config": "ifl_hybrid.federated.runner",
    "run_federated": "ifl_hybrid.federated.runner",
    "run_federated_batch": "ifl_hybrid.federated.runner",
    "validate_config": "ifl_hybrid.federated.runner",
    "ServerState": "ifl_hybrid.federated.state",
    "load_state": "ifl_hybrid.federated.state",
    "LocalTask": "ifl_hybrid.federated.local",
    "train_round": "ifl_hybrid.federated.local",
    "make_credentials": "ifl_hybrid.federated.certificates",
}

__all__ = [
    "PAPER_HIGH",
    "PAPER_LOW",
    "REFERENCE_CODE_HIGH",
    "STRATEGIES",
    "Aggregate",
    "ClientUpdate",
    "aggregate",
    "aggregation_weights",
    "client_seed",
    "fedcube_weights",
    "normalise_scores",
    "overlap_scores",
    "sample_clients",
    "segments_used",
    "weighted_average",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module = importlib.import_module(_LAZY[name])
        return getattr(module, "validate" if name == "validate_config" else name)
    raise AttributeError(f"module 'ifl_hybrid.federated' has no attribute {name!r}")
