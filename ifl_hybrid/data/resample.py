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
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ifl_hybrid.errors import DataFormatError

if TYPE_CHECKING:
    from ifl_hybrid.data.trajectory import Trajectory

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


def _time(traj: Trajectory) -> np.ndarray | None:
    t = traj.meta.get("time")
    return np.asarray(t, dtype=float) if isinstance(t, np.ndarray) and t.shape == (len(traj),) else None


def every_kth(traj: Trajectory, rate_hz: float) -> int | None:
    """The k for which keeping every k-th row brings ``traj`` to ``rate_hz`` exactly, else None.

    See the module docstring.
    """
    ratio = traj.rate_hz / rate_hz
    k = round(ratio)
    if k < 1:
        return None
    time = _time(traj)
    if time is None or len(time) < 2:
        return k if abs(ratio - k) <= RATE_TOLERANCE * ratio else None
    kept = time[::k]
    grid = kept[0] + np.arange(len(kept)) / rate_hz
    return k if float(np.max(np.abs(kept - grid))) <= DRIFT_TOLERANCE / traj.rate_hz else None


def _spline(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    from scipy.interpolate import CubicSpline

    return np.asarray(CubicSpline(x, y, axis=0)(at))


def resample(traj: Trajectory, rate_hz: float) -> Trajectory:
    """``traj`` at ``rate_hz`` (Hz): every k-th row when exact, else anti-aliased resampling (module docstring).

    Raises DataFormatError (naming the source) when the rate is not > 0 or the file is too short
    for the filter.
    """
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise DataFormatError(f"{traj.source}: resampling rate must be > 0 Hz, got {rate_hz}")
    k = every_kth(traj, rate_hz)
    if k is not None:
        return traj.downsample(k)
    native = float(traj.rate_hz)
    time = _time(traj)
    t = time if time is not None else np.arange(len(traj)) / native
    if len(traj) < 4:
        raise DataFormatError(f"{traj.source}: {len(traj)} rows are too few to resample from {native:g} Hz")
    names = ("q", "dq", "tau") + (("ddq",) if traj.ddq is not None else ())
    block = np.concatenate([getattr(traj, k) for k in names], axis=1)  # (T, n * len(names))
    dt = 1.0 / native
    if time is not None and np.ptp(np.diff(time)) > UNIFORM_TOLERANCE * dt:
        u = t[0] + np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1) * dt
        block = _spline(t, block, u)
    else:
        u = t[0] + np.arange(len(traj)) * dt
    cutoff = None
    if rate_hz < native:
        from scipy.signal import butter, sosfiltfilt

        cutoff = antialias_cutoff_hz(rate_hz)
        sos = butter(BUTTER_ORDER, cutoff, fs=native, output="sos")
        pad = 3 * (2 * len(sos) + 1)  # sosfiltfilt's default odd padding
        if len(u) <= pad:
            raise DataFormatError(f"{traj.source}: {len(u)} rows at {native:g} Hz are too few for the "
                                  f"anti-aliasing filter (more than {pad} needed)")
        block = sosfiltfilt(sos, block, axis=0)
    grid = t[0] + np.arange(int(np.floor((u[-1] - u[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    block = _spline(u, block, grid)
    n = traj.n_joints
    parts = {key: np.ascontiguousarray(block[:, i * n:(i + 1) * n]) for i, key in enumerate(names)}
    meta = {key: v for key, v in traj.meta.items() if not (isinstance(v, np.ndarray) and v.shape[:1] == (len(traj),))}
    meta |= {"time": grid if time is not None else traj.meta.get("time"), "resampled_from_hz": native,
             "antialias_hz": cutoff}
    return replace(traj, q=parts["q"], dq=parts["dq"], tau=parts["tau"], ddq=parts.get("ddq"),
                   rate_hz=float(rate_hz), meta=meta)
