"""The exact limb codec of secure aggregation, through Flower's own SecAgg+ quantiser and modular sums."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from flwr.common.secure_aggregation.quantization import quantize
from hypothesis import given, settings
from hypothesis import strategies as st

from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.federated.secure_codec import CLIPPING_RANGE, MODULUS, TARGET_RANGE, LimbCodec

FAST = settings(max_examples=60, deadline=None, database=None)


def secure_sum(codec: LimbCodec, arrays: list[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """What the server of SecAgg+ obtains: each client's limbs through Flower's quantiser, masked by
    random pairwise-cancelling masks modulo 2^32, summed modulo 2^32 (the masks cancel)."""
    n = len(arrays)
    quantised = [np.stack(quantize(list(codec.encode(a, n)), CLIPPING_RANGE, TARGET_RANGE)).astype(np.int64)
                 for a in arrays]
    masks = [rng.integers(0, MODULUS, size=quantised[0].shape) for _ in range(n - 1)]
    masks.append((-np.sum(masks, axis=0)) % MODULUS if masks else np.zeros_like(quantised[0]))
    return np.sum([(q + m) % MODULUS for q, m in zip(quantised, masks, strict=True)], axis=0) % MODULUS


def exact_rounded_sum(codec: LimbCodec, arrays: list[np.ndarray]) -> np.ndarray:
    """The exact sum of the values rounded to 2^-F, in rational arithmetic, then to float64."""
    scale = 2**codec.fraction_bits
    out = []
    for i in range(arrays[0].size):
        total = sum(Fraction(int(np.rint(np.ldexp(float(a.ravel()[i]), codec.fraction_bits)))) for a in arrays)
        out.append(float(total / scale))
    return np.array(out)


values = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)


@FAST
@given(st.lists(st.lists(values, min_size=5, max_size=5), min_size=1, max_size=12), st.integers(0, 2**32 - 1))
def test_secure_sum_is_the_exact_sum_of_the_rounded_values(rows, seed):
    codec = LimbCodec()
    arrays = [np.array(r) for r in rows]
    got = codec.decode(secure_sum(codec, arrays, np.random.default_rng(seed)), len(arrays))
    # exact: the rational sum's float64 rounding, bit for bit
    np.testing.assert_array_equal(got, exact_rounded_sum(codec, arrays))
    # and within the rounding of N values to 2^-41 each (plus float64's own rounding) of the plain sum
    plain = np.sum(arrays, axis=0)
    bound = len(arrays) * 2.0 ** -(codec.fraction_bits + 1) + 4 * np.finfo(float).eps * np.sum(np.abs(arrays), axis=0)
    assert np.all(np.abs(got - plain) <= bound)


def test_limbs_are_exact_in_float32_and_the_quantiser_is_the_identity():
    codec = LimbCodec()
    rng = np.random.default_rng(1)
    x = rng.normal(size=400) * 10.0 ** rng.uniform(-10, 10, size=400)
    limbs = codec.encode(x, 18)
    assert limbs.shape == (4, 400) and limbs.dtype == np.float32
    assert limbs.min() >= -CLIPPING_RANGE and limbs.max() < CLIPPING_RANGE
    q = np.stack(quantize(list(limbs), CLIPPING_RANGE, TARGET_RANGE))
    np.testing.assert_array_equal(q, limbs.astype(np.int64) + CLIPPING_RANGE)  # no stochastic rounding left
    # one client: its own values back, rounded to 2^-40
    back = codec.decode(q.astype(np.int64) % MODULUS, 1)
    np.testing.assert_array_equal(back, np.ldexp(np.rint(np.ldexp(x, 40)), -40))


def test_the_most_clients_and_the_capacity_at_the_edge():
    codec = LimbCodec()
    n = codec.max_clients()
    assert n == 255 and n * TARGET_RANGE < MODULUS <= (n + 1) * TARGET_RANGE
    edge = np.full(3, codec.capacity(n))
    edge[1] *= -1
    edge[2] = 0.0
    arrays = [edge] * n
    got = codec.decode(secure_sum(codec, arrays, np.random.default_rng(2)), n)
    np.testing.assert_array_equal(got, exact_rounded_sum(codec, arrays))


def test_bad_input_is_refused_naming_the_array():
    codec = LimbCodec()
    with pytest.raises(DataFormatError, match=r"gram holds nan at flat index 2"):
        codec.encode(np.array([1.0, 2.0, np.nan]), 4, "gram")
    with pytest.raises(DataFormatError, match=r"moment holds inf"):
        codec.encode(np.array([np.inf]), 4, "moment")
    with pytest.raises(ConfigError, match=r"energy holds .* above the codec's capacity"):
        codec.encode(np.array([0.0, codec.capacity(4) * 1.01]), 4, "energy")
    with pytest.raises(ConfigError, match=r"256 clients would wrap modulo 2\^32"):
        codec.encode(np.zeros(2), 256)
    with pytest.raises(ConfigError, match="number of clients"):
        codec.capacity(0)
    with pytest.raises(DataFormatError, match=r"integers in \[0, 2\^32\)"):
        codec.decode(np.full((4, 2), -1), 3)
    with pytest.raises(DataFormatError, match="expected"):
        codec.decode(np.zeros((3, 2)), 3)
    with pytest.raises(ConfigError, match="limbs must be"):
        LimbCodec(limbs=1)
