"""The one interface every torque model meets (analytic priors, identified priors, the learned models'
references): joint states to joint torques. A module of its own, below data and prior, so that the
data layer can take a prior as an argument without importing the prior package."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class TorqueModel(Protocol):
    """Anything that maps joint states to joint torques, shapes (T, n) -> (T, n), N m."""

    name: str

    def torque(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Joint torque, N m, from q, dq, ddq (rad, rad/s, rad/s^2)."""
        ...
