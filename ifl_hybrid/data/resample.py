"""Bringing a trajectory to another sampling rate (the model rate).

Two paths, chosen by ``every_kth(traj, rate_hz)``:

- **Every k-th row** (the paper's protocol, 500 Hz -> 100 Hz with k = 5): kept
  whenever it is exact. Without a time column the declared rate must be k times
  the new one (to 1e-6 relative). With a time column the kept rows' own stamps
  must stay within half a native sample interval of the new rate's uniform grid
  over the whole file (``DRIFT_TOLERANCE``): then row i*k is the native row
  nearest to grid time i / rate_hz, so nothing interpolation could give is lost.
  This is how jittered stamps count as an integer multiple: by what the stamps
  say, not by their median interval. A 200 Hz logger whose stamps jitter keeps
  every 2nd row; a clock really at 200.04 Hz drifts 0.2 ms per second against
  the 100 Hz grid and is resampled once the file is longer than about 12 s; a
  200 Hz file with dropped rows is resampled (the gap would shift every later row).

- **Anti-aliased resampling** otherwise (any rate, rational or not):

  1. stamps onto a uniform grid at the native median interval (cubic spline;
     skipped when the stamps are uniform already or there is no time column);
  2. when the new rate is below the native one, a zero-phase low-pass filter
     below the new Nyquist: Butterworth of order ``BUTTER_ORDER`` (4) with cutoff
     ``ANTIALIAS_FRACTION`` (0.8) x the new Nyquist, i.e. 40 Hz for a 100 Hz model
     rate, run forward and backward (``scipy.signal.sosfiltfilt``: no phase lag;
     magnitude ``1 / (1 + (f / fc)**8)`` for the analogue prototype, -6 dB at fc,
     -39 dB at 1.75 fc, more near the native Nyquist after the bilinear transform;
     odd padding at the ends, so the first and last few rows keep part of what lies
     above fc). 0.8 leaves a transition band between fc and the new Nyquist and keeps
     a robot arm's motion content (well under 20 Hz) untouched. When the new rate is
     above the native one nothing can alias and no filter runs;
  3. a cubic spline of the filtered rows, evaluated on the new uniform grid
     ``t0 + i / rate_hz`` (i = 0 .. while within the file).

  q, dq, tau and ddq (when present: computed at the native rate first, by
  ``Trajectory.with_accelerations``) go through the same filter and spline, so dq
  stays the derivative of q. The result's ``meta["time"]`` is the new grid (when the
  source had a time column), ``meta["resampled_from_hz"]`` the native rate and
  ``meta["antialias_hz"]`` the cutoff (None without a filter). Other per-row entries
  of ``meta`` are dropped.

Shapes: every array (T, n) in, (T', n) out, T' ~ T * rate_hz / native rate; times in s.

The module works on rows and stamps (``every_kth_rows``, ``resample_rows``) and knows no
``Trajectory``: ``Trajectory.resample`` (data/trajectory.py) picks the path and builds the result,
so the trajectory module imports this one and not the other way round.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from ifl_hybrid.errors import DataFormatError

BUTTER_ORDER = 4
"""Order of the Butterworth anti-aliasing filter (run twice: zero phase, effective order 8)."""
ANTIALIAS_FRACTION = 0.8
"""Cutoff of the anti-aliasing filter as a fraction of the new Nyquist frequency."""
DRIFT_TOLERANCE = 0.5
"""Every k-th row is kept when its stamps stay within this many native intervals of the new grid."""
RATE_TOLERANCE = 1e-6
"""Without a time column: relative tolerance of the declared rate ratio to an integer."""
UNIFORM_TOLERANCE = 1e-6
"""Stamps whose intervals differ by less than this fraction of the median are treated as uniform."""


def antialias_cutoff_hz(rate_hz: float) -> float:
    """Cutoff of the anti-aliasing filter for the new rate ``rate_hz``: 0.8 x its Nyquist, Hz."""
    return ANTIALIAS_FRACTION * rate_hz / 2


class Sampled(Protocol):
    """What ``every_kth`` reads of a trajectory: its rate (Hz), its ``meta`` (the time column) and its rows."""

    @property
    def rate_hz(self) -> float: ...  # noqa: D102

    @property
    def meta(self) -> Mapping[str, object]: ...  # noqa: D102

    def __len__(self) -> int: ...


def time_column(meta: Mapping[str, object], rows: int) -> np.ndarray | None:
    """``meta["time"]`` as float stamps (s) when it is one stamp per row of ``rows``, else None."""
    t = meta.get("time")
    return np.asarray(t, dtype=float) if isinstance(t, np.ndarray) and t.shape == (rows,) else None


def every_kth_rows(native_hz: float, time: np.ndarray | None, rate_hz: float) -> int | None:
    """The k for which keeping every k-th row of rows at ``native_hz`` (stamps ``time``, or None)
    gives ``rate_hz`` exactly, else None. See the module docstring.
    """
    ratio = native_hz / rate_hz
    k = round(ratio)
    if k < 1:
        return None
    if time is None or len(time) < 2:
        return k if abs(ratio - k) <= RATE_TOLERANCE * ratio else None
    kept = time[::k]
    grid = kept[0] + np.arange(len(kept)) / rate_hz
    return k if float(np.max(np.abs(kept - grid))) <= DRIFT_TOLERANCE / native_hz else None


def every_kth(traj: Sampled, rate_hz: float) -> int | None:
    """The k for which keeping every k-th row brings ``traj`` to ``rate_hz`` exactly, else None.

    See the module docstring.
    """
    return every_kth_rows(traj.rate_hz, time_column(traj.meta, len(traj)), rate_hz)


def _spline(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    from scipy.interpolate import CubicSpline

    return np.asarray(CubicSpline(x, y, axis=0)(at))


def resample_rows(block: np.ndarray, time: np.ndarray | None, native_hz: float, rate_hz: float,
                  source: str = "<array>") -> tuple[np.ndarray, np.ndarray, float | None]:
    """Rows ``block`` (T, m) sampled at ``native_hz`` (stamps ``time`` (T,), or None: uniform from 0)
    brought to ``rate_hz`` by anti-aliased resampling (the module docstring's second path).

    Returns ``(rows (T', m), grid (T',) s, the filter's cutoff in Hz or None)``. Raises
    DataFormatError (naming ``source``) when there are too few rows for the spline or the filter.
    """
    native = float(native_hz)
    t = time if time is not None else np.arange(len(block)) / native
    if len(block) < 4:
        raise DataFormatError(f"{source}: {len(block)} rows are too few to resample from {native:g} Hz")
    dt = 1.0 / native
    if time is not None and np.ptp(np.diff(time)) > UNIFORM_TOLERANCE * dt:
        u = t[0] + np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1) * dt
        block = _spline(t, block, u)
    else:
        u = t[0] + np.arange(len(block)) * dt
    cutoff = None
    if rate_hz < native:
        from scipy.signal import butter, sosfiltfilt

        cutoff = antialias_cutoff_hz(rate_hz)
        sos = butter(BUTTER_ORDER, cutoff, fs=native, output="sos")
        pad = 3 * (2 * len(sos) + 1)  # sosfiltfilt's default odd padding
        if len(u) <= pad:
            raise DataFormatError(f"{source}: {len(u)} rows at {native:g} Hz are too few for the "
                                  f"anti-aliasing filter (more than {pad} needed)")
        block = sosfiltfilt(sos, block, axis=0)
    grid = t[0] + np.arange(int(np.floor((u[-1] - u[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    return _spline(u, block, grid), grid, cutoff

