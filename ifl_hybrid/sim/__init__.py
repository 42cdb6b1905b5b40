"""Simulated Baxter datasets with the paper's protocol (section IV-A), on an as-built plant.

- ``workspaces``: the six spherical workspaces in each arm's base frame;
- ``motions``: random, spiral, square and circle paths in a workspace frame;
- ``ik``: position-only differential IK to joint paths within joint and velocity limits;
- ``asbuilt``: the as-built URDFs (perturbed inertias) in ``urdf/``;
- ``plant``: series-elastic joints, motor friction, the s1 spring, batched forward dynamics;
- ``effects``: the unmodelled effects (presliding and load-dependent friction, backlash, cables, warm-up);
- ``sensing``: the measurement chain (SEA effort, encoder, velocity estimate, jitter);
- ``variants``: the plant variants (``default`` calibrated, ``hard``, ``legacy``);
- ``controller``: joint tracking controller on noisy measurements, batched closed loop;
- ``generator``: profiles, files in the paper's layout, cube sidecars and the manifest;
- ``describe``: rows, rate, duration and cube of each file of a dataset folder;
- ``calibration``: per joint figures of a dataset (identified prior's held-out residual, its
  autocorrelation time, speed and torque ranges) and sim / real against the real recordings.

(``ifl-hybrid dataset generate|describe`` is ``ifl_hybrid/cli/dataset.py``.)

See docs/simulator.md for the protocol as implemented and its measured figures.
"""

from __future__ import annotations

from ifl_hybrid.sim.describe import describe_dataset
from ifl_hybrid.sim.generator import PROFILES, SimConfig, generate_dataset
from ifl_hybrid.sim.variants import PLANTS

__all__ = ["PLANTS", "PROFILES", "SimConfig", "describe_dataset", "generate_dataset"]
