"""An exact integer codec for secure aggregation: float arrays as integer limbs whose sums over the
clients, taken modulo 2^32 under masks, give back the exact sum of the clients' values.

Secure aggregation (SecAgg+, Flower's ``secaggplus_mod``) sums integer vectors modulo ``M = 2^32``
under pairwise masks that cancel in the sum, so the server learns the sum and nothing else.
Flower's client mod first *quantises* each float array: clip to ``+-c``, shift by ``c``, scale by
``T / 2c`` and round stochastically to an integer in ``[0, T]``. With its defaults (c = 8, T = 2^22) a
step is 3.8e-6: fine for a model update, too coarse for the identification's statistics (whose
entries span 1e-6 to 1e9: at T = 2^22 their identified parameters move by a median 2 %). This codec
makes the quantiser the identity instead:

- each value ``x`` is rounded to a multiple of ``2^-F`` (``F = fraction_bits``, 40 by default:
  2^-40 = 9.1e-13), ``v = rint(x 2^F)``, an integer;
- ``v`` is written in base ``2^B`` (``B = LIMB_BITS`` = 24) as ``L`` limbs (``limbs``, 4), each shifted
  to ``[-2^23, 2^23)``: ``v = sum_l (a_l + 2^23 [l < L-1]) 2^(B l)``, the top limb signed. A 24-bit
  integer is exact in float32 and in Flower's int32 quantiser;
- the client mod is configured with ``T = TARGET_RANGE = 2^24`` and ``c = CLIPPING_RANGE = 2^23``
  (``T / 2c = 1``), so it maps each limb ``a`` to the integer ``a + 2^23`` in ``[0, T]``, exactly
  (stochastic rounding of an integer is that integer);
- the server's unmasked sum of N clients is, per limb, ``sum_k (a_kl + 2^23)``: below ``N T``, so
  it does not wrap modulo ``2^32`` while ``N T < M``, i.e. N <= ``max_clients()`` = 255. ``decode``
  removes the shifts, propagates the carries in int64 and rebuilds the sum in float64 (exact until the
  final rounding to float64).

So the securely aggregated sum equals the exact sum of the clients' values rounded to ``2^-F``:
per value an absolute error of at most ``N 2^-(F+1)``, and a value above ``2^(F+1)`` is not rounded at
all (float64 holds no finer digits there). ``capacity(N)`` is the largest ``|x|`` each of N clients may
send so that the sum stays inside the ``B L - 1`` bits (2^55 / N by default: 3.6e16 / N); larger values,
NaN and infinities are refused naming the array, never wrapped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifl_hybrid.errors import ConfigError, DataFormatError

LIMB_BITS = 24
"""Bits per limb: a limb is exact in float32 (24-bit significand) and in Flower's int32 quantiser."""
TARGET_RANGE = 2**LIMB_BITS
"""T of Flower's SecAgg+ quantiser (``quantization_range``): the limbs' range after its shift."""
CLIPPING_RANGE = 2 ** (LIMB_BITS - 1)
"""c of Flower's SecAgg+ quantiser (``clipping_range``): T / 2c = 1, the quantiser is the identity on limbs."""
MODULUS = 2**32
"""M of Flower's SecAgg+ (``modulus_range``): the masks and the sums live modulo this."""


@dataclass(frozen=True)
class LimbCodec:
    """Float arrays as ``limbs`` integer limbs of LIMB_BITS bits, values rounded to ``2^-fraction_bits``."""

    fraction_bits: int = 40
    limbs: int = 4

    def __post_init__(self) -> None:
        for name in ("fraction_bits", "limbs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(f"secure codec: {name} must be an integer, got {v!r}")
        if not 0 <= self.fraction_bits <= 60:
            raise ConfigError(f"secure codec: fraction_bits must be in 0..60, got {self.fraction_bits}")
        if not 2 <= self.limbs <= 8:
            raise ConfigError(f"secure codec: limbs must be in 2..8, got {self.limbs}")

    @staticmethod
    def max_clients() -> int:
        """The most clients whose limb sums stay below the modulus (N T < M): 255."""
        return (MODULUS - 1) // TARGET_RANGE

    def capacity(self, clients: int) -> float:
        """The largest |x| each of ``clients`` may send: their sum keeps within the limbs' signed range."""
        self._check_clients(clients)
        return float(2.0 ** (LIMB_BITS * self.limbs - 1 - self.fraction_bits) / clients)

    def _check_clients(self, clients: int) -> None:
        if isinstance(clients, bool) or not isinstance(clients, int | np.integer) or clients < 1:
            raise ConfigError(f"secure aggregation: the number of clients must be an integer >= 1, got {clients!r}")
        if clients > self.max_clients():
            raise ConfigError(f"secure aggregation: the limb sums of {clients} clients would wrap modulo 2^32 "
                              f"(each limb spans 2^{LIMB_BITS}; at most {self.max_clients()} clients)")

    def encode(self, x: np.ndarray, clients: int, name: str = "array") -> np.ndarray:
        """The limbs of ``x`` (any shape), shape (limbs, x.size), float32 integers in [-2^23, 2^23).

        ``clients``: how many will be summed (the capacity depends on it). DataFormatError naming ``name``
        and the first bad index for NaN or an infinity; ConfigError for a value above ``capacity``."""
        flat = np.asarray(x, dtype=np.float64).ravel()
        bad = np.flatnonzero(~np.isfinite(flat))
        if len(bad):
            raise DataFormatError(f"secure aggregation: {name} holds {flat[bad[0]]} at flat index {int(bad[0])}; "
                                  "only finite values can be summed")
        limit = self.capacity(clients)
        big = np.flatnonzero(np.abs(flat) > limit)
        if len(big):
            raise ConfigError(f"secure aggregation: {name} holds {flat[big[0]]:.6g} at flat index {int(big[0])}, "
                              f"above the codec's capacity {limit:.6g} for {clients} clients "
                              f"({self.limbs} limbs, 2^-{self.fraction_bits} resolution); use more limbs")
        v = np.rint(np.ldexp(flat, self.fraction_bits))  # an integer-valued float64, exact
        out = np.empty((self.limbs, flat.size), dtype=np.float32)
        half = float(CLIPPING_RANGE)
        for limb in range(self.limbs):
            digits = np.floor(np.ldexp(v, -LIMB_BITS * limb))  # floor(v / 2^(B l)): exact (power-of-two scaling)
            if limb < self.limbs - 1:
                out[limb] = np.mod(digits, TARGET_RANGE) - half  # [0, 2^B) shifted to [-2^23, 2^23)
            else:
                out[limb] = digits  # the signed top limb, |.| < 2^23 within the capacity
        return out

    def decode(self, sums: np.ndarray, clients: int, shape: tuple[int, ...] | None = None) -> np.ndarray:
        """The sum of ``clients`` clients' values from the server's unmasked limb sums, float64.

        ``sums``: per limb, the sum modulo 2^32 of the quantised limbs ``a + 2^23`` (what SecAgg+ returns;
        integers in [0, 2^32)), shape (limbs, size); ``shape``: the values' shape (default (size,))."""
        self._check_clients(clients)
        s = np.asarray(sums)
        if s.ndim != 2 or s.shape[0] != self.limbs:
            raise DataFormatError(f"secure aggregation: limb sums of shape {s.shape}, expected ({self.limbs}, size)")
        if not np.all(np.isfinite(s)) or np.any(s != np.round(s)) or s.min(initial=0) < 0 or \
                s.max(initial=0) >= MODULUS:
            raise DataFormatError("secure aggregation: limb sums must be integers in [0, 2^32)")
        # A lower limb's digit is a + 2^23 in [0, 2^B): its sum is the SecAgg sum itself; the top limb is
        # signed: remove the quantiser's shift of each client.
        digits = s.astype(np.int64)
        digits[-1] -= clients * CLIPPING_RANGE
        mask = TARGET_RANGE - 1
        for limb in range(self.limbs - 1):  # each lower digit back to [0, 2^B), its carry upward
            digits[limb + 1] += digits[limb] >> LIMB_BITS
            digits[limb] &= mask
        total = digits[-1].astype(np.float64)
        for limb in range(self.limbs - 2, -1, -1):  # Horner: exact while below 2^53, no cancellation after
            total = total * TARGET_RANGE + digits[limb]
        out = np.ldexp(total, -self.fraction_bits)
        return out.reshape(shape) if shape is not None else out
