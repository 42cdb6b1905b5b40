"""Axis-aligned bounding cubes of end-effector paths (the paper's workspace descriptor).

A cube is its min corner and max corner, each (x, y, z) in metres in the arm's
base frame. Overlap follows the paper's equation 3: the intersection of A and B
has corners max(A_lo, B_lo) and min(A_hi, B_hi), and is empty unless it has
positive extent on all three axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ifl_hybrid.errors import InvalidCubeError


@dataclass(frozen=True)
class BoundingCube:
    """An axis-aligned box: ``lo`` and ``hi`` corners, shape (3,), m."""

    lo: np.ndarray
    hi: np.ndarray
    label: str = "cube"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", np.asarray(self.lo, dtype=float).reshape(3))
        object.__setattr__(self, "hi", np.asarray(self.hi, dtype=float).reshape(3))

    @classmethod
    def from_positions(cls, p: np.ndarray, label: str = "cube") -> BoundingCube:
        """The smallest axis-aligned box holding positions p, shape (T, 3), m."""
        pts = np.asarray(p, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            raise InvalidCubeError(f"{label}: positions must have shape (T, 3) with T >= 1, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise InvalidCubeError(f"{label}: positions hold non-finite values")
        return cls(pts.min(axis=0), pts.max(axis=0), label)

    @classmethod
    def from_array(cls, a: np.ndarray, label: str = "cube") -> BoundingCube:
        """From a (2, 3) array (min corner row, max corner row)."""
        arr = np.asarray(a, dtype=float)
        if arr.shape != (2, 3):
            raise InvalidCubeError(f"{label}: a cube is a (2, 3) array (min, max), got shape {arr.shape}")
        return cls(arr[0], arr[1], label)

    def as_array(self) -> np.ndarray:
        """(2, 3): min corner, max corner."""
        return np.stack([self.lo, self.hi])

    @property
    def extent(self) -> np.ndarray:
        """Side lengths (3,), m."""
        return self.hi - self.lo

    @property
    def volume(self) -> float:
        """Volume in m^3 (0 for a degenerate or inverted box)."""
        e = self.extent
        return float(np.prod(e)) if np.all(e > 0) else 0.0

    def validate(self) -> BoundingCube:
        """Raise InvalidCubeError unless finite with min < max on every axis."""
        if not (np.all(np.isfinite(self.lo)) and np.all(np.isfinite(self.hi))):
            raise InvalidCubeError(f"{self.label}: cube corners are not finite")
        axes = [ax for ax, e in zip("xyz", self.extent, strict=True) if not e > 0]
        if axes:
            raise InvalidCubeError(
                f"{self.label}: cube has zero or negative extent on axis {', '.join(axes)} "
                f"(min {self.lo.tolist()}, max {self.hi.tolist()})"
            )
        return self

    def intersection_volume(self, other: BoundingCube) -> float:
        """Volume of the overlap box (eq. 3), m^3; 0 unless they overlap on all three axes."""
        lo = np.maximum(self.lo, other.lo)
        hi = np.minimum(self.hi, other.hi)
        e = hi - lo
        return float(np.prod(e)) if np.all(e > 0) else 0.0
