"""Federated training: pure aggregation functions here; Flower glue in client_app / server_app."""

from ifl_hybrid.federated.fedcube import (
    PAPER_HIGH,
    PAPER_LOW,
    REFERENCE_CODE_HIGH,
    fedcube_weights,
    normalise_scores,
    overlap_scores,
)

__all__ = [
    "PAPER_HIGH",
    "PAPER_LOW",
    "REFERENCE_CODE_HIGH",
    "fedcube_weights",
    "normalise_scores",
    "overlap_scores",
]
