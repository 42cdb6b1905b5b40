"""federated/records.py: the ArrayRecord <-> numpy conversion both Flower apps use."""

from __future__ import annotations

import numpy as np
from flwr.app import Array

from ifl_hybrid.federated.records import from_arrayrecord, to_arrayrecord


def test_round_trip_keeps_names_order_dtypes_shapes_and_bytes():
    rng = np.random.default_rng(0)
    arrays = {"w_hh": rng.normal(size=(3, 4)).astype(np.float32), "0/step": np.array(7.0),
              "count": np.arange(3, dtype=np.int64), "gram": rng.normal(size=(2, 3, 3))}
    record = to_arrayrecord(arrays)
    back = from_arrayrecord(record)
    assert list(back) == list(arrays)
    for k, v in arrays.items():
        assert back[k].dtype == v.dtype and back[k].shape == v.shape and np.array_equal(back[k], v)
        # the bytes the hand-written conversions sent: the client's Array(v), the server's contiguous copy
        assert record[k].data == Array(v).data
        if v.ndim:
            assert record[k].data == Array(np.ascontiguousarray(v)).data


def test_a_fortran_ordered_or_strided_array_is_sent_in_c_order():
    a = np.arange(12.0).reshape(3, 4)
    for view in (np.asfortranarray(a), a[:, ::2]):
        got = to_arrayrecord({"x": view})["x"]
        assert got.data == Array(np.ascontiguousarray(view)).data
        assert np.array_equal(from_arrayrecord(to_arrayrecord({"x": view}))["x"], view)
