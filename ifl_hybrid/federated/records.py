"""Flower ArrayRecord <-> numpy arrays: the one conversion the ServerApp and the ClientApp use.

Every message's arrays (global and trained weights, Adam state, least-squares and linear-stage
statistics) cross as an ArrayRecord of ``flwr.app.Array`` (``np.save`` bytes), keyed by name, in
the dict's order. Each array keeps its dtype and shape (a 0-d array, e.g. Adam's step count, stays
0-d) and is sent in C order (a Fortran-ordered or strided view is copied first), so a record's bytes
depend on the values alone.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from flwr.app import Array, ArrayRecord

CONTROL_KEY = "control"
"""The ArrayRecord of a drift-corrected round (``federation.drift-correction``): c - c_i in a train message,
the client's control variate c_i in its reply."""

def to_arrayrecord(arrays: Mapping[str, np.ndarray]) -> ArrayRecord:
    """Numpy arrays (name -> array, any dtype and shape) as a Flower ArrayRecord, in the mapping's order."""
    return ArrayRecord(array_dict={k: Array(np.asarray(v, order="C")) for k, v in arrays.items()})


def from_arrayrecord(record: ArrayRecord) -> dict[str, np.ndarray]:
    """A Flower ArrayRecord as numpy arrays (name -> array), in the record's order."""
    return {k: a.numpy() for k, a in record.items()}
