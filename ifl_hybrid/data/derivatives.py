"""Joint accelerations from velocities.

When a file has no accelerations, ddq is the Savitzky-Golay derivative of dq:
a local polynomial of order ``SAVGOL_ORDER`` fitted over ``SAVGOL_WINDOW_S``
seconds (an odd number of samples, at least order + 2), evaluated at each
sample (``scipy.signal.savgol_filter`` with ``deriv=1``, ``mode="interp"`` at the
ends). At 100 Hz the default window is 9 samples (90 ms): short enough to keep
the 250 ms dynamics the models see, long enough to reject the encoder noise of
the real Baxter recordings. At 500 Hz it is 41 samples.
"""

from __future__ import annotations

import numpy as np

from ifl_hybrid.errors import DataFormatError

SAVGOL_WINDOW_S = 0.08
"""Savitzky-Golay window length in seconds (rounded to an odd number of samples)."""
SAVGOL_ORDER = 3
"""Order of the local polynomial."""


def savgol_window(rate_hz: float, window_s: float = SAVGOL_WINDOW_S, order: int = SAVGOL_ORDER) -> int:
    """Odd window length in samples for a window of ``window_s`` seconds at ``rate_hz``."""
    w = int(round(window_s * rate_hz))
    w = max(w, order + 2)
    return w + 1 if w % 2 == 0 else w


def acceleration_from_velocity(
    dq: np.ndarray,
    rate_hz: float | None = None,
    time: np.ndarray | None = None,
    window_s: float = SAVGOL_WINDOW_S,
    order: int = SAVGOL_ORDER,
    source: str = "<array>",
) -> np.ndarray:
    """Savitzky-Golay derivative of dq (T, n) rad/s -> ddq (T, n) rad/s^2.

    The sampling interval comes from ``time`` (s, shape (T,)) when given, otherwise
    from ``rate_hz``. Irregular time stamps are resampled onto a uniform grid at
    their median interval for the filter and interpolated back.
    """
    dq = np.asarray(dq, dtype=float)
    T = dq.shape[0]
    if time is not None:
        t = np.asarray(time, dtype=float)
        dt_all = np.diff(t)
        if dt_all.size and np.any(dt_all <= 0):
            row = int(np.argmax(dt_all <= 0)) + 1
            raise DataFormatError(f"{source}: time does not increase at row {row} (t={t[row]!r} after {t[row-1]!r})")
        dt = float(np.median(dt_all)) if dt_all.size else 1.0
        rate = 1.0 / dt
    elif rate_hz is not None:
        rate = float(rate_hz)
        t = None
    else:
        raise DataFormatError(f"{source}: no time column and no sampling rate: give --rate")
    from scipy.signal import savgol_filter  # imported here: scipy.signal costs 0.7 s at CLI start

    window = savgol_window(rate, window_s, order)
    if T < window:
        raise DataFormatError(
            f"{source}: {T} rows is fewer than the {window}-sample derivative window at {rate:g} Hz"
        )
    if t is not None and np.ptp(np.diff(t)) > 1e-6 * (1.0 / rate):
        grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate)) + 1) / rate
        dq_u = np.stack([np.interp(grid, t, dq[:, j]) for j in range(dq.shape[1])], axis=1)
        dd_u = savgol_filter(dq_u, window, order, deriv=1, delta=1.0 / rate, axis=0, mode="interp")
        return np.stack([np.interp(t, grid, dd_u[:, j]) for j in range(dq.shape[1])], axis=1)
    return savgol_filter(dq, window, order, deriv=1, delta=1.0 / rate, axis=0, mode="interp")
