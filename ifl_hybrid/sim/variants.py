"""Plant variants of the simulated Baxter: which unmodelled effects and which measurement chain.

- ``default``: the calibrated plant (effects sized so that the identified prior's held-out
  residual on the simulated data lies within 0.5x-2x of the real arm's, docs/simulator.md), the
  real arm's logging chain (SEA effort, 14-bit encoder, filtered velocity, jitter).
- ``hard``: the same chain, every unmodelled effect stronger (friction and cables x 2, backlash
  on every joint, a stronger warm-up).
- ``legacy``: the first releases' plant and chain (no unmodelled effects, the controller's noisy
  measurement and its command logged), for comparison.

``plant_variant(name, side)`` returns the variant's ``PlantParams`` (the as-built arm of that
side with the variant's effects) and its ``LogChain``; the manifest records both.
"""

from __future__ import annotations

import numpy as np

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.sim.effects import Backlash, CableTorque, Effects, FrictionDrift, LoadFriction, Presliding
from ifl_hybrid.sim.plant import PlantParams, asbuilt_params
from ifl_hybrid.sim.sensing import LogChain

PLANTS = ("default", "hard", "legacy")
"""The plant variants, ``--plant`` of ``ifl-hybrid dataset generate``."""

BAXTER_LOG = LogChain(effort="sea", encoder_counts=16384, velocity_time_constant_s=0.015,
                      velocity_step=np.pi / 8000, effort_step=0.004, jitter_s=0.001)
"""The real arm's chain: grids and velocity lag measured on the Valencia recordings; jitter 1 ms (assumed)."""


# Calibrated per joint (docs/simulator.md, "Plant variants"): the identified prior's held-out MAE on the
# quick profile (seed 3, left arm) against the Valencia recordings' (studies/sim_calibration).
PRESLIDING_NM = (0.9, 3.0, 0.3, 0.6, 0.02, 0.08, 0.1)           # LuGre F_c per joint, N m (F_s = 1.4 F_c)
PRESLIDING_RAD = 1.5e-3                                         # presliding displacement F_c / sigma0, rad
LOAD_COEFFICIENT = (0.04, 0.06, 0.01, 0.03, 0.0, 0.02, 0.03)    # mu, N m per N m of |tau_sea|
CABLE_NM = (0.5, 1.0, 0.1, 0.3, 0.01, 0.06, 0.05)               # per harmonic (2, 3), N m
BACKLASH_RAD = (0.0, 0.0, 0.0, 0.0, 0.0, 4e-4, 4e-4)            # half-widths: w1, w2 only
WARMUP_GAIN, WARMUP_S = 0.3, 900.0                              # friction x (1 + 0.3 exp(-t / 900 s))


def effects(scale: float = 1.0, backlash: tuple[float, ...] = BACKLASH_RAD, warmup: float = WARMUP_GAIN) -> Effects:
    """The calibrated effects with every friction and cable amplitude x ``scale``; ``backlash`` half-widths
    (rad) and warm-up gain ``warmup`` as given."""
    fc = tuple(scale * c for c in PRESLIDING_NM)
    return Effects(
        presliding=Presliding(coulomb=fc, stiction=tuple(1.4 * c for c in fc),
                              stiffness=tuple(c / PRESLIDING_RAD for c in fc)),
        load_friction=LoadFriction(coefficient=tuple(scale * m for m in LOAD_COEFFICIENT)),
        backlash=Backlash(half_width=backlash),
        cables=CableTorque(amplitude=tuple(scale * a for a in CABLE_NM), seed=14),
        drift=FrictionDrift(gain=warmup, time_constant_s=WARMUP_S),
    )


def plant_variant(name: str, side: str, rate_hz: float = 2000.0) -> tuple[PlantParams, LogChain]:
    """The plant parameters and logging chain of variant ``name`` for the arm ``side``."""
    if name == "legacy":
        return asbuilt_params(side, rate_hz), LogChain()
    if name == "default":
        return asbuilt_params(side, rate_hz, effects()), BAXTER_LOG
    if name == "hard":
        return asbuilt_params(side, rate_hz, effects(2.0, (3e-4,) * 4 + (8e-4,) * 3, 0.6)), BAXTER_LOG
    raise ConfigError(f"unknown plant variant {name!r}; plants: {', '.join(PLANTS)}")


__all__ = ["BAXTER_LOG", "PLANTS", "effects", "plant_variant"]
