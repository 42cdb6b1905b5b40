"""Joint accelerations from velocities: the estimators and their ``--ddq`` specs.

When a file has no accelerations, ddq (T, n) rad/s^2 is estimated from dq (T, n) rad/s
by a :class:`DdqEstimator`, written as a spec string (the ``--ddq`` syntax):

``savgol:ORDER:WINDOW_S``
    Savitzky-Golay derivative: a local polynomial of order ORDER (an integer >= 1) fitted
    over WINDOW_S seconds, rounded to an odd number of samples (round(WINDOW_S * rate),
    plus one when even), which must be at least ORDER + 2 samples; evaluated at each
    sample (``scipy.signal.savgol_filter`` with ``deriv=1``, ``mode="interp"`` at the
    ends). ``savgol:2:0.21`` at 100 Hz: a quadratic over 21 samples. Away from the ends a
    symmetric window gives the same derivative for orders 2k - 1 and 2k (2 is the slope of
    a straight-line fit, 4 the same as 3).
``spline:CUTOFF_HZ``
    The derivative of a cubic smoothing spline through dq
    (``scipy.interpolate.make_smoothing_spline``, which minimises
    ``sum (dq_i - f(t_i))^2 + lam * integral f''(t)^2 dt`` with t in seconds). CUTOFF_HZ
    is the frequency (Hz) at which the spline passes half the amplitude of a sinusoid in
    dq: on a uniform grid of spacing h the spline acts like the filter
    ``1 / (1 + lam h (2 pi f)^4)``, so ``lam = rate / (2 pi CUTOFF_HZ)^4`` (in s^3).
    It must lie below the Nyquist frequency rate / 2.
``central:CUTOFF_HZ``
    Central differences of dq (``numpy.gradient``, second-order one-sided at the ends),
    then a Butterworth low-pass of order 4 applied forward and backward
    (``scipy.signal.sosfiltfilt``): zero phase, gain 1/2 (-6 dB) at CUTOFF_HZ and a
    48 dB/octave roll-off above it; the central difference itself adds a gain of
    sin(2 pi f h) / (2 pi f h) (0.93 at a tenth of the rate). CUTOFF_HZ must lie below the
    Nyquist frequency.

CUTOFF_HZ means the same for both: the frequency at which dq's gain is 1/2.
:func:`default_ddq` gives the default per sample rate, chosen by the cross-validation of
``studies/ddq_selection`` (see its README and docs/prior.md, "Accelerations").

Irregular time stamps (a time column whose intervals vary) are resampled onto a uniform
grid at their median interval, differentiated there and interpolated back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ifl_hybrid.errors import ConfigError, DataFormatError

METHODS = ("savgol", "spline", "central")
SPEC_SYNTAX = "savgol:ORDER:WINDOW_S, spline:CUTOFF_HZ or central:CUTOFF_HZ"
BUTTER_ORDER = 4
"""Order of the Butterworth low-pass of ``central`` (applied twice: zero phase)."""
EDGE_PERIODS = 1.0
"""Ends of spline and central: dq is extended by its point reflection about each end over
EDGE_PERIODS / CUTOFF_HZ seconds (spline), and the central differences over twice that
(``sosfiltfilt``'s odd padding), so the end conditions act away from the data."""

SAVGOL_WINDOW_S = 0.08
"""Window (s) of the high-rate default ``savgol:3:0.08`` (kept from the simulated data)."""
SAVGOL_ORDER = 3
"""Polynomial order of the high-rate default."""
HIGH_RATE_HZ = 150.0
"""From this rate up :func:`default_ddq` gives the high-rate default."""
LOW_RATE_DEFAULT = "savgol:2:0.21"
"""Default below ``HIGH_RATE_HZ``: chosen on the real 100 Hz Baxter recordings."""
HIGH_RATE_DEFAULT = f"savgol:{SAVGOL_ORDER}:{SAVGOL_WINDOW_S:g}"
"""Default from ``HIGH_RATE_HZ`` up: chosen on the simulated 500 Hz dataset."""


def _num(x: float) -> str:
    """Shortest text that reads back as exactly ``x``."""
    s = format(x, "g")
    return s if float(s) == x else repr(float(x))


def savgol_window(rate_hz: float, window_s: float = SAVGOL_WINDOW_S, order: int = SAVGOL_ORDER) -> int:
    """Odd window length in samples for ``window_s`` seconds at ``rate_hz``, at least order + 2.

    (The estimator itself rejects a window under order + 2 samples; this helper widens it.)
    """
    w = max(_odd_samples(window_s, rate_hz), order + 2)
    return w + 1 if w % 2 == 0 else w


def _odd_samples(window_s: float, rate_hz: float) -> int:
    w = round(window_s * rate_hz)
    return w + 1 if w % 2 == 0 else w


@dataclass(frozen=True)
class DdqEstimator:
    """How ddq is estimated from dq (see the module docstring for each method).

    Attributes:
        method: ``"savgol"``, ``"spline"`` or ``"central"``.
        order: Savitzky-Golay polynomial order (savgol only), >= 1.
        window_s: Savitzky-Golay window in seconds (savgol only), > 0.
        cutoff_hz: frequency in Hz at which dq's gain is 1/2 (spline and central), > 0.
    """

    method: str
    order: int | None = None
    window_s: float | None = None
    cutoff_hz: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"--ddq: unknown method {self.method!r} (expected {SPEC_SYNTAX})")
        if self.method == "savgol":
            if self.cutoff_hz is not None:
                raise ConfigError(f"--ddq savgol: takes ORDER and WINDOW_S, not a cutoff ({SPEC_SYNTAX})")
            if not isinstance(self.order, int) or isinstance(self.order, bool) or self.order < 1:
                raise ConfigError(f"--ddq savgol: ORDER must be an integer >= 1, got {self.order!r}")
            _positive("savgol", "WINDOW_S", self.window_s)
            object.__setattr__(self, "window_s", float(self.window_s))  # type: ignore[arg-type]
        else:
            if self.order is not None or self.window_s is not None:
                raise ConfigError(f"--ddq {self.method}: takes only CUTOFF_HZ ({SPEC_SYNTAX})")
            _positive(self.method, "CUTOFF_HZ", self.cutoff_hz)
            object.__setattr__(self, "cutoff_hz", float(self.cutoff_hz))  # type: ignore[arg-type]

    def __str__(self) -> str:
        if self.method == "savgol":
            assert self.window_s is not None
            return f"savgol:{self.order}:{_num(self.window_s)}"
        assert self.cutoff_hz is not None
        return f"{self.method}:{_num(self.cutoff_hz)}"

    def to_dict(self) -> dict[str, Any]:
        """``{"method": ..., <its parameters>}`` (JSON-ready); :meth:`from_dict` reads it back."""
        if self.method == "savgol":
            return {"method": "savgol", "order": self.order, "window_s": self.window_s}
        return {"method": self.method, "cutoff_hz": self.cutoff_hz}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DdqEstimator:
        """The estimator a ``to_dict`` mapping describes (ConfigError when it describes none)."""
        if not isinstance(d, dict) or "method" not in d:
            raise ConfigError(f"--ddq: expected a mapping with a 'method' key, got {d!r}")
        extra = set(d) - {"method", "order", "window_s", "cutoff_hz"}
        if extra:
            raise ConfigError(f"--ddq: unknown key {sorted(extra)[0]!r} in {d!r}")
        w, c = d.get("window_s"), d.get("cutoff_hz")
        return cls(str(d["method"]), d.get("order"), None if w is None else float(w), None if c is None else float(c))

    def samples(self, rate_hz: float) -> int:
        """Savitzky-Golay window length in samples at ``rate_hz`` (savgol only)."""
        assert self.window_s is not None
        return _odd_samples(self.window_s, rate_hz)

    def check(self, rate_hz: float) -> None:
        """Raise ConfigError when this estimator cannot be used at ``rate_hz`` (Hz)."""
        if self.method == "savgol":
            assert self.order is not None
            w = self.samples(rate_hz)
            if w < self.order + 2:
                raise ConfigError(
                    f"--ddq {self}: the window is {w} samples at {rate_hz:g} Hz, shorter than "
                    f"ORDER + 2 = {self.order + 2} samples"
                )
        else:
            assert self.cutoff_hz is not None
            if self.cutoff_hz >= rate_hz / 2:
                raise ConfigError(
                    f"--ddq {self}: CUTOFF_HZ {self.cutoff_hz:g} is not below the Nyquist frequency "
                    f"{rate_hz / 2:g} Hz of {rate_hz:g} Hz data"
                )

    def min_rows(self, rate_hz: float) -> int:
        """Fewest rows the estimator accepts at ``rate_hz``."""
        if self.method == "savgol":
            return self.samples(rate_hz)
        return 5  # make_smoothing_spline needs 5 points; the same floor for central

    def estimate(
        self,
        dq: np.ndarray,
        rate_hz: float | None = None,
        time: np.ndarray | None = None,
        source: str = "<array>",
    ) -> np.ndarray:
        """Estimate ddq (T, n) rad/s^2 from dq (T, n) rad/s.

        The sampling interval comes from ``time`` (s, shape (T,)) when given, otherwise
        from ``rate_hz`` (Hz). Irregular time stamps are resampled onto a uniform grid at
        their median interval and the result interpolated back.

        Raises:
            DataFormatError: time not increasing, no time and no rate, too few rows (names ``source``).
            ConfigError: the estimator does not fit the rate (see :meth:`check`).
        """
        dq = np.asarray(dq, dtype=float)
        T = dq.shape[0]
        rate, t = sampling(rate_hz, time, source)
        self.check(rate)
        need = self.min_rows(rate)
        if T < need:  # noqa: SIM300 - T is the row count, not a constant
            raise DataFormatError(
                f"{source}: {T} rows is fewer than the {need}-sample derivative window at {rate:g} Hz (--ddq {self})"
            )
        if t is not None and np.ptp(np.diff(t)) > 1e-6 * (1.0 / rate):
            grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate)) + 1) / rate
            if len(grid) < need:
                raise DataFormatError(
                    f"{source}: {len(grid)} resampled rows is fewer than the {need}-sample derivative window "
                    f"at {rate:g} Hz (--ddq {self})"
                )
            dq_u = np.stack([np.interp(grid, t, dq[:, j]) for j in range(dq.shape[1])], axis=1)
            dd_u = self._uniform(dq_u, rate)
            return np.stack([np.interp(t, grid, dd_u[:, j]) for j in range(dq.shape[1])], axis=1)
        return self._uniform(dq, rate)

    def _uniform(self, dq: np.ndarray, rate: float) -> np.ndarray:
        """The derivative of uniformly sampled dq (T, n) at ``rate`` Hz."""
        # scipy imported here: scipy.signal costs 0.7 s at CLI start
        if self.method == "savgol":
            from scipy.signal import savgol_filter

            assert self.order is not None
            return np.asarray(savgol_filter(dq, self.samples(rate), self.order, deriv=1, delta=1.0 / rate,
                                            axis=0, mode="interp"))
        assert self.cutoff_hz is not None
        pad = min(math.ceil(EDGE_PERIODS * rate / self.cutoff_hz), dq.shape[0] - 1)
        if self.method == "spline":
            from scipy.interpolate import make_smoothing_spline

            ext = np.concatenate([2 * dq[:1] - dq[pad:0:-1], dq, 2 * dq[-1:] - dq[-2:-pad - 2:-1]])
            x = np.arange(ext.shape[0]) / rate
            lam = rate / (2 * math.pi * self.cutoff_hz) ** 4
            return np.asarray(make_smoothing_spline(x, ext, lam=lam, axis=0).derivative()(x)[pad:pad + dq.shape[0]])
        from scipy.signal import butter, sosfiltfilt

        sos = butter(BUTTER_ORDER, self.cutoff_hz / (rate / 2), output="sos")
        return np.asarray(sosfiltfilt(sos, np.gradient(dq, 1.0 / rate, axis=0, edge_order=2), axis=0,
                                      padlen=min(2 * pad, dq.shape[0] - 1)))


def _positive(method: str, name: str, value: float | None) -> None:
    if value is None or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"--ddq {method}: {name} must be a finite number > 0, got {value!r}")


def parse_ddq(text: str) -> DdqEstimator:
    """A :class:`DdqEstimator` from its spec, e.g. ``savgol:2:0.21``, ``spline:4``, ``central:5``.

    Raises:
        ConfigError: naming ``--ddq`` and what is wrong (unknown method, wrong number of
            fields, a value that is not a number or out of range).
    """
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"--ddq: empty spec (expected {SPEC_SYNTAX})")
    fields = [f.strip() for f in text.strip().split(":")]
    method, args = fields[0], fields[1:]
    if method not in METHODS:
        raise ConfigError(f"--ddq {text!r}: unknown method {method!r} (expected {SPEC_SYNTAX})")
    names = ("ORDER", "WINDOW_S") if method == "savgol" else ("CUTOFF_HZ",)
    if len(args) != len(names):
        raise ConfigError(f"--ddq {text!r}: {method} takes {':'.join(names)} ({len(names)} value"
                          f"{'s' if len(names) > 1 else ''}), got {len(args)}")
    values: list[float] = []
    for name, arg in zip(names, args, strict=True):
        try:
            values.append(int(arg) if name == "ORDER" else float(arg))
        except ValueError:
            kind = "an integer" if name == "ORDER" else "a number"
            raise ConfigError(f"--ddq {text!r}: {name} must be {kind}, got {arg!r}") from None
    if method == "savgol":
        return DdqEstimator("savgol", order=int(values[0]), window_s=values[1])
    return DdqEstimator(method, cutoff_hz=values[0])


def as_ddq(estimator: DdqEstimator | str | None, rate_hz: float) -> DdqEstimator:
    """An estimator from an estimator, a spec or None (the default at ``rate_hz``)."""
    if estimator is None:
        return default_ddq(rate_hz)
    if isinstance(estimator, str):
        return parse_ddq(estimator)
    return estimator


def default_ddq(rate_hz: float) -> DdqEstimator:
    """The default estimator for data sampled at ``rate_hz`` Hz.

    - Below 150 Hz: ``savgol:2:0.21``, a quadratic over 0.21 s (21 samples at 100 Hz), chosen
      by leave-files-out cross-validation of the identified prior on the real 100 Hz Baxter
      recordings (the training files of Valencia 2023 and Polydoros 2016, never their test
      files; studies/ddq_selection): the lowest mean of the two sets' CV mean MAE (0.467 and
      0.746 N m, against 0.671 and 0.900 for ``savgol:3:0.08``).
    - From 150 Hz up: ``savgol:3:0.08``, a cubic over 0.08 s (41 samples at 500 Hz), the
      toolkit's earlier default, chosen on the simulated 500 Hz dataset.

    At very low rates the window widens to order + 2 samples, so the default always applies.
    """
    est = parse_ddq(HIGH_RATE_DEFAULT if rate_hz >= HIGH_RATE_HZ else LOW_RATE_DEFAULT)
    assert est.order is not None and est.window_s is not None
    if est.samples(rate_hz) < est.order + 2:
        est = DdqEstimator("savgol", est.order, (est.order + 2) / rate_hz)
    return est


def acceleration_from_velocity(
    dq: np.ndarray,
    rate_hz: float | None = None,
    time: np.ndarray | None = None,
    window_s: float | None = None,
    order: int | None = None,
    source: str = "<array>",
    estimator: DdqEstimator | str | None = None,
) -> np.ndarray:
    """Estimate ddq (T, n) rad/s^2 from dq (T, n) rad/s (see :meth:`DdqEstimator.estimate`).

    The estimator is ``estimator`` when given; otherwise a Savitzky-Golay one when
    ``window_s`` (s) or ``order`` is given (the other from the high-rate default);
    otherwise :func:`default_ddq` at the rate of ``time`` or ``rate_hz``.
    """
    if estimator is None and (window_s is not None or order is not None):
        estimator = DdqEstimator("savgol", SAVGOL_ORDER if order is None else order,
                                 SAVGOL_WINDOW_S if window_s is None else window_s)
    if estimator is None:
        estimator = default_ddq(sampling(rate_hz, time, source)[0])
    elif isinstance(estimator, str):
        estimator = parse_ddq(estimator)
    return estimator.estimate(dq, rate_hz, time, source)


def sampling(rate_hz: float | None, time: np.ndarray | None,
             source: str = "<array>") -> tuple[float, np.ndarray | None]:
    """(rate in Hz, time stamps or None): the median rate of ``time`` (s, (T,)) when given, else ``rate_hz``.

    Raises:
        DataFormatError: time not increasing, or neither time nor rate (names ``source``).
    """
    if time is not None:
        t = np.asarray(time, dtype=float)
        dt = np.diff(t)
        if dt.size and np.any(dt <= 0):
            row = int(np.argmax(dt <= 0)) + 1
            raise DataFormatError(f"{source}: time does not increase at row {row} (t={t[row]!r} after {t[row-1]!r})")
        return (1.0 / float(np.median(dt)) if dt.size else 1.0), t
    if rate_hz is not None:
        return float(rate_hz), None
    raise DataFormatError(f"{source}: no time column and no sampling rate: give --rate")
