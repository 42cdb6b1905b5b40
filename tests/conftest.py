"""Shared fixtures: the real Baxter arms (nominal URDF) and the real recordings."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("FLWR_TELEMETRY_ENABLED", "0")
os.environ.setdefault("FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
if "IFL_HYBRID_DATA_CACHE" not in os.environ:  # the clients' prepared-data cache: one per test session
    import atexit
    import shutil
    import tempfile

    os.environ["IFL_HYBRID_DATA_CACHE"] = _CACHE = tempfile.mkdtemp(prefix="ifl-prepared-")
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("IFL_HYBRID_SHARED_DATA") or ROOT.parent / "shared" / "data")
"""The full real sets: ../shared/data beside the checkout (CI has it), or $IFL_HYBRID_SHARED_DATA."""
VALENCIA = SHARED_DATA / "baxter-real-valencia2023"
POLYDOROS = SHARED_DATA / "baxter-real-polydoros2016"
SLICES = ROOT / "tests" / "data"
"""The slices of both sets shipped with the tests (a few files, their first few hundred rows; see
tests/data/make_slices.py and each slice's README): what a clone of the project alone runs on."""
VALENCIA_SLICE = SLICES / "baxter-real-valencia2023-slice"
POLYDOROS_SLICE = SLICES / "baxter-real-polydoros2016-slice"
REQUIRE_SHARED = "IFL_HYBRID_REQUIRE_SHARED_DATA"
"""Set (to anything but empty) where the full sets must be there, as in CI: their absence then fails."""


def _full_set(folder: Path) -> Path:
    """``folder`` when it holds a full real set; otherwise the test is skipped, saying where it looked."""
    if folder.is_dir():
        return folder
    why = (f"needs the full real Baxter set at {folder} (../shared/data beside the checkout, or "
           f"$IFL_HYBRID_SHARED_DATA): not there")
    if os.environ.get(REQUIRE_SHARED):
        pytest.fail(f"{why}, and ${REQUIRE_SHARED} is set")
    pytest.skip(why)


@pytest.fixture(scope="session")
def left_arm():
    from ifl_hybrid.robot import load_arm

    return load_arm("baxter", side="left")


@pytest.fixture(scope="session")
def right_arm():
    from ifl_hybrid.robot import load_arm

    return load_arm("baxter", side="right")


@pytest.fixture(scope="session")
def valencia_full() -> Path:
    """The whole Valencia set (12 files): for figures measured on it, file counts and folds; skipped without it."""
    return _full_set(VALENCIA)


@pytest.fixture(scope="session")
def polydoros_full() -> Path:
    """The whole Polydoros set (10 files): for figures measured on it, file counts and folds; skipped without it."""
    return _full_set(POLYDOROS)


@pytest.fixture(scope="session")
def valencia_slice() -> Path:
    """The Valencia slice in tests/data (8 files, their first 300-500 rows): always there."""
    return VALENCIA_SLICE


@pytest.fixture(scope="session")
def polydoros_slice() -> Path:
    """The Polydoros slice in tests/data (2 files, their first 300 rows): always there."""
    return POLYDOROS_SLICE


@pytest.fixture(scope="session")
def valencia_dir() -> Path:
    """The whole Valencia set where it is there, else its slice: for checks that hold on any real rows
    but gain from more of them (e.g. a whole recording free of NaN)."""
    return VALENCIA if VALENCIA.is_dir() else VALENCIA_SLICE


@pytest.fixture(scope="session")
def plant(left_arm):
    """The as-built left arm (masses, centres of mass and inertias perturbed): the identification tests' plant."""
    from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path

    return left_arm.with_urdf(asbuilt_urdf_path("left"))


@pytest.fixture(scope="session")
def valencia_training(valencia_slice):
    """The first six Valencia training files by name (never the real-data studies' test files), from the
    slice (their first 500 rows), as trajectories at 100 Hz: for identities that hold on any data
    (federated equals centralised, statistics equal the fits)."""
    from ifl_hybrid.data import load_trajectory

    test = {"sin_XYZ_12s_T2_Tz_6T_r10_ang_vel_torq.csv", "sin_XYZ_15s_T2_5_Tz_6T_r18_ang_vel_torq.csv",
            "sin_XYZ_8s_T2_Tz_4T_r5_ang_vel_torq.csv"}
    files = sorted(p for p in valencia_slice.glob("*.csv") if p.name not in test)[:6]
    assert len(files) == 6
    return [load_trajectory(p, rate_hz=100.0) for p in files]


@pytest.fixture(scope="session")
def valencia_calibration(real_sets, left_arm, valencia_full):
    """The calibration figures of the whole Valencia training set (3 folds, 100 Hz): ``valencia_calibration(rows)``
    gives the folds of trajectories (each file's first ``rows`` rows; None: whole files) and their
    ``dataset_statistics``, computed once per ``rows``."""
    from ifl_hybrid.sim.calibration import dataset_statistics, load_for_calibration

    done: dict[int | None, tuple[list[list[Any]], dict[str, Any]]] = {}

    def figures(rows: int | None = None) -> tuple[list[list[Any]], dict[str, Any]]:
        if rows not in done:
            files = real_sets.training_files("valencia", valencia_full.parent)
            rate = real_sets.RATE_HZ
            folds = real_sets.make_folds(files, 3)
            trajs = [[load_for_calibration(p, rate, file_rate_hz=rate) for p in f] for f in folds]
            if rows is not None:
                trajs = [[t.slice(0, rows) for t in f] for f in trajs]
            done[rows] = trajs, dataset_statistics(left_arm, trajs)
        return done[rows]

    return figures


@pytest.fixture(scope="session")
def tiny_sim(tmp_path_factory) -> Path:
    """A reduced simulated left-arm dataset (all six workspaces, short trajectories), generated once per
    session, in a study cache as the quick profile's ``sim-left-quick-seed0-default`` (tiny_study_cache).
    Read-only: a test that needs a changed copy links or copies its files elsewhere."""
    from ifl_hybrid.sim import SimConfig, generate_dataset

    out = tmp_path_factory.mktemp("cache") / "sim-left-quick-seed0-default"
    cfg = SimConfig(seed=0, motion_params={"random": {"duration_s": 3.0}, "spiral": {"segment_s": 1.0},
                                           "square": {"duration_s": 2.0}, "circle": {"duration_s": 2.0}})
    generate_dataset(out, config=cfg, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_study_cache(tiny_sim) -> Path:
    """A study cache holding tiny_sim as the quick profile's ``sim-left-quick-seed0-default``: for
    tiny study runs."""
    return tiny_sim.parent


@pytest.fixture(scope="module")
def one_torch_thread():
    """Torch on one thread for the module (deterministic and fast for tiny models), restored after."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


class KnownMotion:
    """An analytic motion of Baxter's left arm: each joint a mean pose plus sines of 0.5, 2 and 7 Hz.

    ``q(t)`` rad, ``dq(t)`` rad/s, ``ddq(t)`` rad/s^2, ``tau(t)`` N m, each (T, 7) for times t (T,) s;
    ``hf`` adds ``hf * sin(2 pi 70 t)`` N m to every torque (above a 100 Hz model's Nyquist).
    """

    JOINTS = tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    MEAN = (0.0, -0.5, 0.0, 1.2, 0.0, 0.5, 0.0)
    SINES = ((0.5, 0.3), (2.0, 0.1), (7.0, 0.02))  # (Hz, rad)
    HF_HZ = 70.0

    def _sum(self, t, order):
        import numpy as np

        t = np.asarray(t, float)[:, None]
        out = 0.0
        for m, (f, a) in enumerate(self.SINES):
            w = 2 * np.pi * f
            phase = w * t + m + np.arange(7)[None, :]
            out = out + a * w ** order * (np.sin, np.cos, lambda x: -np.sin(x))[order](phase)
        return out

    def q(self, t):
        import numpy as np

        return self._sum(t, 0) + np.asarray(self.MEAN)[None, :]

    def dq(self, t):
        return self._sum(t, 1)

    def ddq(self, t):
        return self._sum(t, 2)

    def tau(self, t, hf=0.0):
        import numpy as np

        return 5.0 * self._sum(t, 0) + hf * np.sin(2 * np.pi * self.HF_HZ * np.asarray(t, float))[:, None]

    def stamps(self, rate_hz, seconds, jitter_s=0.0, seed=0):
        """Time stamps (T,) s: i / rate_hz plus uniform jitter in [-jitter_s, jitter_s]."""
        import numpy as np

        n = int(seconds * rate_hz)
        return np.arange(n) / rate_hz + np.random.default_rng(seed).uniform(-jitter_s, jitter_s, n)

    def write_csv(self, path, t, hf=0.0):
        """A named-column CSV (time, q_, dq_, tau_ columns; no ddq_) of the motion at stamps t."""
        import numpy as np

        header = ["time"] + [f"{k}_{j}" for k in ("q", "dq", "tau") for j in self.JOINTS]
        data = np.concatenate([np.asarray(t)[:, None], self.q(t), self.dq(t), self.tau(t, hf)], axis=1)
        np.savetxt(path, data, fmt="%.10g", delimiter=",", header=",".join(header), comments="")
        return path


@pytest.fixture(scope="session")
def known_motion() -> KnownMotion:
    return KnownMotion()


@pytest.fixture(scope="session")
def panda_spec():
    """The Panda of the installed example-robot-data as a RobotSpec (joints panda_joint1..7, tip panda_hand)."""
    from ifl_hybrid.robot import ArmDescription, RobotSpec

    joints = tuple(f"panda_joint{i}" for i in range(1, 8))
    urdf = ArmDescription("panda", "example-robot-data", "panda_description/urdf/panda.urdf", joints, "panda_hand",
                          "panda_link0").urdf_path()
    return RobotSpec(urdf=str(urdf), joints=joints, tip="panda_hand")


@pytest.fixture(scope="session")
def real_sets():
    """studies/real_sets.py (a script, not a package module): the real sets, their folds and held-out test files."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "studies" / "real_sets.py"
    spec = importlib.util.spec_from_file_location("real_sets", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod



@pytest.fixture
def server_identity():
    """Flower messages are built inside a ServerApp, which sets the process's task identity; a test that builds
    them outside one sets it too (and restores it)."""
    from flwr.supercore.task_identity import TaskIdentity

    saved = (TaskIdentity._task_id, TaskIdentity._run_id, TaskIdentity._node_id)
    TaskIdentity.task_id, TaskIdentity.run_id, TaskIdentity.node_id = 1, 1, 0
    yield
    TaskIdentity._task_id, TaskIdentity._run_id, TaskIdentity._node_id = saved
