"""Simulated Baxter dataset (ifl_hybrid.sim): real Pinocchio and yourdfpy, no mocks."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main as cli_main
from ifl_hybrid.data import load_trajectory, read_cube_sidecar
from ifl_hybrid.errors import ConfigError, DataFormatError
from ifl_hybrid.robot import Arm, load_arm
from ifl_hybrid.sim import PROFILES, SimConfig, describe_dataset, generate_dataset
from ifl_hybrid.sim import motions as M
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path, is_valid_inertia, make_asbuilt_urdf, perturb_inertia, sha256
from ifl_hybrid.sim.controller import Noise
from ifl_hybrid.sim.generator import RECORD_HZ, pack_lanes, pieces, plan, simulate
from ifl_hybrid.sim.ik import IKConfig, free_last_joint, rest_posture
from ifl_hybrid.sim.plant import PlantParams, SEAPlant
from ifl_hybrid.sim.workspaces import PAPER_CENTRES, R_CENTRE, R_WORKSPACE, Workspace, paper_workspaces


@pytest.fixture(scope="module")
def quick_left(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The whole quick profile of the left arm (24 trajectories), generated once."""
    out = tmp_path_factory.mktemp("quick_left")
    return generate_dataset(out, side="left", profile="quick", seed=3, progress=False)


# ---------------------------------------------------------------- workspaces
def test_workspace_centres_radius_and_labels() -> None:
    ws = paper_workspaces("left")
    assert [(w.first, w.second) for w in ws] == [tuple(map(float, c)) for c in PAPER_CENTRES]
    assert [w.label for w in ws] == ["p-15_t105", "p15_t70", "p15_t140", "p60_t70", "p60_t140", "p90_t105"]
    for w in ws:
        assert np.linalg.norm(w.centre) == pytest.approx(R_CENTRE)
        assert w.r_w == R_WORKSPACE
    # (15, 70): azimuth 15 deg from base x, polar 70 deg from +z
    c = ws[1].centre
    assert np.degrees(np.arctan2(c[1], c[0])) == pytest.approx(15.0)
    assert np.degrees(np.arccos(c[2] / R_CENTRE)) == pytest.approx(70.0)
    # the right arm's workspaces are the mirror images (y -> -y in the base frame)
    for wl, wr in zip(ws, paper_workspaces("right"), strict=True):
        assert np.allclose(wr.centre, wl.centre * [1, -1, 1])
        assert wr.label == wl.label


def test_right_arm_mirror_is_physical() -> None:
    """Mirrored joint angles of the right arm put its tip at the mirror image of the left tip."""
    L, R = load_arm("baxter", side="left"), load_arm("baxter", side="right")
    q = np.random.default_rng(0).uniform(L.q_lower, L.q_upper, size=(5, 7))
    mirror = np.array([-1, 1, -1, 1, -1, 1, -1.0])
    assert np.allclose(R.fk(q * mirror), L.fk(q) * [1, -1, 1], atol=1e-9)


# ---------------------------------------------------------------- motions
@pytest.mark.parametrize("motion", M.MOTIONS)
def test_paths_stay_inside_the_sphere(motion: str) -> None:
    params = PROFILES["quick"][motion]
    path = M.make_path(motion, R_WORKSPACE, params, 100.0, np.random.default_rng(1))
    r = np.linalg.norm(path.p, axis=1)
    assert r.max() <= R_WORKSPACE + 1e-12
    assert np.allclose(path.v[[0, -1]], 0.0, atol=1e-2)       # at rest at both ends
    assert np.all(np.diff(path.t) > 0)


def test_random_path_hops_at_varied_speeds() -> None:
    # the Hermite move: end points, end velocities and zero end accelerations, by finite differences
    p0, v0, p1, v1, T = np.array([0.0, 0, 0]), np.array([0.1, 0, 0]), np.array([0.05, 0.02, 0]), np.zeros(3), 0.4
    s = np.linspace(0, 1, 4001)
    x = M.hermite5(p0, v0, p1, v1, T, s)
    dt = T / 4000
    v, a = np.gradient(x, dt, axis=0), np.gradient(np.gradient(x, dt, axis=0), dt, axis=0)
    assert np.allclose(x[[0, -1]], [p0, p1]) and np.allclose(v[[0, -1]], [v0, v1], atol=1e-4)
    assert np.allclose(a[[2, -3]], 0.0, atol=0.02)
    path = M.random_path(R_WORKSPACE, 60.0, 100.0, np.random.default_rng(4))
    speed = np.linalg.norm(path.v, axis=1)
    assert np.percentile(speed, 99) > 0.55 and np.percentile(speed, 50) < 0.4   # fast and slow stretches
    meta: dict = path.meta
    assert meta["stops"] > 0 and meta["shrink"] > 0.8
    with pytest.raises(ConfigError, match="speed_m_s"):
        M.random_path(R_WORKSPACE, 5.0, 100.0, np.random.default_rng(0), speed_m_s=(0.6, 0.2))


def test_spiral_matches_the_paper_by_hand() -> None:
    # phi_s = 8 pi f t (polar), theta_s = 1.6 pi t (azimuth), r_s = r_w - 0.08 f t
    assert np.allclose(M.spiral_point(0.0, 0.05, 0.18), [0, 0, 0.18])
    # f = 0.05, t = 1.25: phi = pi/2, theta = 2 pi, r = 0.18 - 0.005 = 0.175 -> (0.175, 0, 0)
    assert np.allclose(M.spiral_point(1.25, 0.05, 0.18), [0.175, 0, 0], atol=1e-12)
    # f = 0.05, t = 0.625: phi = pi/4, theta = pi, r = 0.1775 -> (-r/sqrt2, 0, r/sqrt2)
    r = 0.1775
    assert np.allclose(M.spiral_point(0.625, 0.05, 0.18), [-r / np.sqrt(2), 0, r / np.sqrt(2)], atol=1e-12)
    # f = 0.025, t = 0.3125: phi = pi/16, theta = pi/2, r = 0.1794 -> (0, r sin(pi/16), r cos(pi/16))
    r = 0.18 - 0.08 * 0.025 * 0.3125
    assert np.allclose(M.spiral_point(0.3125, 0.025, 0.18), [0, r * np.sin(np.pi / 16), r * np.cos(np.pi / 16)],
                       atol=1e-12)
    # in the sampled path, after the 1 s ramp the formula time is t - 0.5 s
    path = M.spiral(0.18, segment_s=3.0, rate_hz=100.0)
    k = 250                                                     # t = 2.5 s, tau = 2.0 s in segment 1
    assert np.allclose(path.p[k], M.spiral_point(2.0, 0.025, 0.18), atol=1e-12)
    seg: list[dict[str, float]] = path.meta["segments"]  # type: ignore[assignment]
    assert [s["f_s"] for s in seg] == [0.025, 0.033, 0.05]
    # three equal segments and equal joins: cutting the file in three equal parts gives one f_s each
    T = path.duration
    for i, s in enumerate(seg):
        assert i * T / 3 - 1e-9 <= s["start_s"] and s["end_s"] <= (i + 1) * T / 3 + 1e-9


def test_circle_and_square_geometry() -> None:
    c = M.circle(0.18, 6.0, 100.0)
    k = 200                                                     # t = 2 s -> tau = 1.5 s
    assert np.allclose(c.p[k], [0.18 * np.sin(1.5 * np.pi), 0.18 * np.cos(1.5 * np.pi), 0], atol=1e-12)
    sq = M.square(6.0, 1000.0)
    side_s = 0.2 / 0.27
    corners = sq.p[np.round(np.arange(0, 5) * side_s * 1000).astype(int)]
    assert np.allclose(np.abs(corners[:, :2]), 0.1, atol=1e-6)
    lengths = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    assert np.allclose(lengths, 0.2, atol=1e-6)
    speed = np.linalg.norm(np.diff(sq.p, axis=0), axis=1).sum() / sq.duration
    assert speed == pytest.approx(0.27, rel=1e-3)


# ---------------------------------------------------------------- IK
def test_ik_reaches_paths_within_limits(left_arm: Arm) -> None:
    cfg = SimConfig(workspaces=("p60_t70", "p15_t140"))
    planned = plan(cfg, left_arm)
    assert any(p.motion == "random" and p.t_real[-1] > p.path.duration + 0.5 for p in planned)  # retimed
    for p in planned:
        t = np.arange(0, p.joint.duration, 1 / 500)
        q, dq, _ = p.joint.sample(t)
        tip = left_arm.fk(q[::5])
        want = p.workspace.to_base(np.array([np.interp(t[::5], p.t_real, p.path.p[:, i]) for i in range(3)]).T)
        assert np.linalg.norm(tip - want, axis=1).max() < 1e-3, p.name
        assert np.all(q >= left_arm.q_lower) and np.all(q <= left_arm.q_upper), p.name
        assert np.all(np.abs(dq) <= left_arm.v_max * (1 + 1e-6)), p.name
        assert p.workspace.contains(tip, tol=1e-3).all(), p.name
    assert free_last_joint(left_arm)


def test_retime_slows_only_where_too_fast(left_arm: Arm) -> None:
    from ifl_hybrid.sim.ik import retime

    t = np.arange(0, 8.0, 0.02)
    speed = np.where((t > 4) & (t < 5), 3.0, 0.5)                  # s0's limit is 1.5 rad/s
    q = np.zeros((len(t), left_arm.n))
    q[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    real = retime(left_arm, t, q, IKConfig())
    dq = np.gradient(q[:, 0], real)
    assert np.all(np.diff(real) > 0)
    assert np.abs(dq).max() <= 0.9 * left_arm.v_max[0] + 1e-9
    early = t < 3.0                                                 # far from the fast stretch: untouched
    np.testing.assert_allclose(real[early], t[early], atol=1e-12)
    assert real[-1] - t[-1] > 0.5                                   # the fast second took longer


def test_ik_refuses_what_it_cannot_follow(left_arm: Arm) -> None:
    with pytest.raises(ConfigError, match="out of reach"):
        rest_posture(left_arm, np.array([2.0, 0.0, 0.0]), 0.18)
    strict = SimConfig(workspaces=("p15_t70",), motions=("circle",), ik=IKConfig(tolerance=1e-9))
    with pytest.raises(ConfigError, match=r"circle in workspace p15_t70"):
        plan(strict, left_arm)


# ---------------------------------------------------------------- as-built URDF
def test_asbuilt_urdfs_differ_but_are_valid(tmp_path: Path) -> None:
    import yourdfpy

    nominal = load_arm("baxter", side="left")
    load = dict(build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False,
                load_collision_meshes=False)
    nom = yourdfpy.URDF.load(str(nominal.urdf_path), **load)
    for side in ("left", "right"):
        path = asbuilt_urdf_path(side)
        assert path.name == f"baxter_asbuilt_{side}.urdf"
        built = yourdfpy.URDF.load(str(path), **load)
        changed = 0
        for name, link in built.link_map.items():
            if link.inertial is None:
                continue
            ref = nom.link_map[name].inertial
            if ref.mass < 0.05:                                 # placeholders: left as they were
                assert np.allclose(link.inertial.inertia, ref.inertia) and link.inertial.mass == ref.mass
                continue
            assert is_valid_inertia(link.inertial.inertia), name
            if not np.isclose(link.inertial.mass, ref.mass):
                changed += 1
                assert name.startswith(side)
                assert 0.87 < link.inertial.mass / ref.mass < 1.13
        assert changed == 9
        # the committed file is what the generator makes, to the last bits LAPACK's eigh leaves free
        fresh = tmp_path / f"{side}.urdf"
        make_asbuilt_urdf(side, fresh)
        assert_same_inertials(fresh, path)
    a_l = nominal.with_urdf(asbuilt_urdf_path("left"))
    q = np.random.default_rng(2).uniform(nominal.q_lower, nominal.q_upper, size=(20, 7))
    diff = np.abs(a_l.gravity(q) - nominal.gravity(q))
    assert 0.05 < diff[:, 1].mean() < 5.0                       # s1: noticeably, not wildly, different
    assert np.allclose(a_l.fk(q), nominal.fk(q))                # kinematics untouched
    rng = np.random.default_rng(0)
    for _ in range(200):                                        # thin rods and discs stay valid too
        Rq, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = np.array([1.0, 1.0, rng.uniform(0.01, 2.0)])
        assert is_valid_inertia(perturb_inertia(Rq @ np.diag(lam) @ Rq.T, rng))
    assert not is_valid_inertia(np.diag([1.0, 1.0, 2.5]))       # violates the triangle inequality


def test_asbuilt_urdf_cache_fallback(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Installed without the repository's urdf/ folder, the same file is generated into a cache."""
    from ifl_hybrid.sim import asbuilt

    committed = asbuilt_urdf_path("left")
    monkeypatch.setattr(asbuilt, "REPO_URDF_DIR", tmp_path / "no-such-folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    path = asbuilt.asbuilt_urdf_path("left")
    assert path.is_relative_to(tmp_path / "cache")
    assert_same_inertials(path, committed)


ASBUILT_RTOL = 1e-12
"""How far a regenerated as-built URDF's inertial values may lie from the committed file's, relative to
the largest entry of each quantity (mass, centre of mass, inertia tensor) of a link. The generator's
eigendecomposition (numpy's LAPACK through OpenBLAS) rounds differently on each CPU kernel: measured
on one Xeon, the SkylakeX (AVX-512) and Haswell (AVX2, ``OPENBLAS_CORETYPE=Haswell``) kernels' files
differ by at most 2.9e-15 of that scale (4.7e-17 kg m^2) on both arms, and their bytes differ
(sha256 55c07edd... vs 6c240bb9... for the left arm), so the files are compared by value, not by hash."""


def assert_same_inertials(a: Path, b: Path) -> None:
    """Two URDFs hold the same links with the same inertial values (to ``ASBUILT_RTOL``) and the same
    everything else (the text outside the ``<inertial>`` elements identical)."""
    import re

    import yourdfpy

    load = dict(build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False,
                load_collision_meshes=False)
    ua, ub = (yourdfpy.URDF.load(str(p), **load) for p in (a, b))
    assert ua.link_map.keys() == ub.link_map.keys()
    for name, link in ua.link_map.items():
        ia, ib = link.inertial, ub.link_map[name].inertial
        assert (ia is None) == (ib is None), name
        if ia is None:
            continue
        for what, x, y in (("mass", ia.mass, ib.mass), ("origin", ia.origin, ib.origin),
                           ("inertia", ia.inertia, ib.inertia)):
            x, y = np.asarray(x, float), np.asarray(y, float)
            scale = max(float(np.abs(x).max()), 1e-300)
            assert np.abs(x - y).max() <= ASBUILT_RTOL * scale, f"{name} {what}: {x} vs {y}"
    outside = [re.sub(r"<inertial>.*?</inertial>", "", p.read_text(), flags=re.S) for p in (a, b)]
    assert outside[0] == outside[1]


# ---------------------------------------------------------------- plant
def test_plant_static_pose_and_energy(left_arm: Arm) -> None:
    arm = left_arm.with_urdf(asbuilt_urdf_path("left"))
    q0 = np.array([[0.2, -0.6, 0.3, 1.4, 0.2, 0.6, 0.0]])
    # holding torque = spring torque at the static state: nothing moves
    plant = SEAPlant(arm, PlantParams())
    S = plant.static_state(q0)
    hold = plant.K * (S[2] - S[0])
    for _ in range(1000):
        plant.step(S, hold)
    assert np.abs(S[0] - q0).max() < 1e-6 and np.abs(S[1]).max() < 1e-5
    # no command, no losses, no s1 spring: the arm falls and the energy is conserved (symplectic Euler)
    lossless = PlantParams(spring_damping=(0.0,) * 7, coulomb=(0.0,) * 7, stiction=(0.0,) * 7,
                           viscous=(0.0,) * 7, link_damping=(0.0,) * 7, s1_spring_k=0.0, rate_hz=4000.0)
    plant = SEAPlant(arm, lossless)
    S = plant.static_state(q0)
    S[2] = S[0]                                                 # springs relaxed: gravity is not held
    E0 = plant.energy(S)[0]
    energies = []
    for _ in range(2000):                                       # 0.5 s
        plant.step(S, np.zeros((1, 7)))
        energies.append(plant.energy(S)[0])
    assert np.ptp(energies) < 0.005 * abs(E0) + 0.05
    assert S[0, 0, 1] > q0[0, 1] + 0.01                         # s1 falls (positive s1 lowers the arm)
    # with friction and damping (and zero command) the energy only decreases
    plant = SEAPlant(arm, PlantParams(s1_spring_k=0.0))
    S = plant.static_state(q0)
    S[2] = S[0]
    E = [plant.energy(S)[0]]
    for _ in range(10):
        for _ in range(200):
            plant.step(S, np.zeros((1, 7)))
        E.append(plant.energy(S)[0])
    assert np.all(np.diff(E) < 1e-6) and E[-1] < E[0]


def test_pack_lanes() -> None:
    lanes = pack_lanes([10.0, 3.0, 3.0, 4.0, 7.0, 2.0])
    assert sorted(i for lane in lanes for i in lane) == list(range(6))
    assert all(sum([10.0, 3.0, 3.0, 4.0, 7.0, 2.0][i] for i in lane) <= 10.0 + 1e-6 for lane in lanes)
    assert len(lanes) == 3


# ---------------------------------------------------------------- one workspace, files, seeds
def test_reduced_generation_files_and_reproducibility(tmp_path: Path) -> None:
    cfg = SimConfig(side="right", seed=11, workspaces=("p15_t70",), motions=("square", "circle"))
    m1 = generate_dataset(tmp_path / "a", config=cfg, progress=False)
    m2 = generate_dataset(tmp_path / "b", config=cfg, progress=False)
    info = json.loads(m1.read_text())
    assert json.loads(m2.read_text())["files"] == info["files"]
    assert info["arm"] == "right" and info["seed"] == 11 and info["rate_hz"] == RECORD_HZ == 100
    assert info["config"]["asbuilt_urdf"]["sha256"] == sha256(asbuilt_urdf_path("right"))
    for f in info["files"]:
        a, b = tmp_path / "a" / f["file"], tmp_path / "b" / f["file"]
        assert a.read_bytes() == b.read_bytes()                 # same seed -> identical files
        traj = load_trajectory(a)
        assert traj.rate_hz == RECORD_HZ and traj.q.shape[1] == 7 and len(traj) == f["rows"]
        assert len(a.read_text().splitlines()[1].split()) == 21
        assert f["rms_tracking_error_mm"] < 10.0  # default plant: friction the feedforward does not know
        assert np.all(np.abs(traj.tau) <= np.array([50] * 4 + [15] * 3) + 1e-9)
        cube = read_cube_sidecar(a)
        assert np.all(cube[0] < cube[1])
    assert {f["file"] for f in info["files"]} == {"square_p15_t70.csv", "circle_p15_t70.csv"}
    other = generate_dataset(tmp_path / "c", config=SimConfig(side="right", seed=12, workspaces=("p15_t70",),
                                                               motions=("square",)), progress=False)
    assert (other.parent / "square_p15_t70.csv").read_bytes() != (tmp_path / "a" / "square_p15_t70.csv").read_bytes()


def test_bad_input_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="profile"):
        generate_dataset(tmp_path / "x", profile="huge", progress=False)
    with pytest.raises(ConfigError, match="side"):
        generate_dataset(tmp_path / "x", side="middle", progress=False)
    with pytest.raises(ConfigError, match="workspace"):
        SimConfig(workspaces=("p0_t0",)).selected()
    with pytest.raises(ConfigError, match="motion"):
        SimConfig(motions=("zigzag",))
    with pytest.raises(ConfigError, match="seed"):
        SimConfig(seed=-1)
    with pytest.raises(ConfigError, match="polar"):
        Workspace(0, 200)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("keep me")
    with pytest.raises(ConfigError, match="not empty"):
        generate_dataset(busy, progress=False)
    with pytest.raises(DataFormatError):
        describe_dataset(tmp_path / "missing")
    assert cli_main(["dataset", "generate", "--profile", "huge", "--out", str(tmp_path / "y")]) == 2
    assert cli_main(["dataset", "generate", "--arm", "middle", "--out", str(tmp_path / "y")]) == 2
    assert (busy / "notes.txt").read_text() == "keep me"


# ---------------------------------------------------------------- the whole quick profile
def test_quick_profile_one_arm(quick_left: Path, left_arm: Arm) -> None:
    info = json.loads(quick_left.read_text())
    files = info["files"]
    assert len(files) == 24
    names = {f["file"] for f in files}
    assert "spiral_p60_t70.csv" in names and "circle_p-15_t105.csv" in names and "random_p15_t70.csv" in names
    for f in files:
        assert f["rms_tracking_error_mm"] < 10.0, f["file"]  # default plant, left, seed 3: 1.6-7.7 mm
        assert np.all(np.array(f["max_abs_tau_nm"]) <= np.array([50] * 4 + [15] * 3) + 1e-9), f["file"]
        assert (quick_left.parent / (f["file"] + ".cube")).is_file()
    rows = np.array([f["rows"] for f in files])
    mae = (np.array([f["prior_spring_mae_nm"] for f in files]) * rows[:, None]).sum(0) / rows.sum()
    assert np.all(mae > 0.05) and np.all(mae < 10.0), mae  # realism against the real arm: test_realism_goal
    # the manifest's residual figure is what the prior gives on the files as read back
    from ifl_hybrid.prior.rnea import RigidBodyPrior
    from ifl_hybrid.prior.spring import S1Spring

    traj = load_trajectory(quick_left.parent / "random_p15_t70.csv")
    prior = RigidBodyPrior(left_arm, S1Spring()).torque_trajectory(traj)
    entry = next(f for f in files if f["file"] == "random_p15_t70.csv")
    assert np.allclose(np.abs(traj.tau - prior).mean(0), entry["prior_spring_mae_nm"], rtol=1e-3, atol=1e-4)
    # train ~80 % of the samples in the paper's split (random + spiral)
    train = sum(f["rows"] for f in files if f["motion"] in ("random", "spiral"))
    assert 0.7 < train / info["samples"] < 0.9


# ---------------------------------------------------------------- realism: calibration against the real arm
# The realism goal: the identified prior's held-out MAE on the simulated data within 0.5x-2x of the real
# arm's (Valencia training files, same 3-fold leave-files-out rule, 100 Hz), on every joint. On the legacy
# plant (friction of the identified model's own form) the ratios were s0 0.49, s1 0.23, e0 1.44, e1 0.60,
# w0 2.26, w1 0.45, w2 0.57 (quick, seed 3); the default plant's unmodelled effects and measurement chain
# bring them to 0.90, 1.25, 1.44, 1.08, 2.29, 0.83, 0.67: all but w0, which is 2.24x with the measurement
# chain and no effects at all (its held-out residual follows q_e0 and q_w0: the identification's
# extrapolation between workspaces, whose motions load w0 3x more than the real recordings do). So it
# stays a known failure (xfail, strict: when a plant or new motions meet the goal this XPASSes and fails,
# and the marker must go). A calibrated dataset is added as another parameter (a fixture name), or given
# as a folder in IFL_HYBRID_CALIBRATION_SIM_DIR (it must pass).
CURRENT_PLANT_FAILS = pytest.mark.xfail(
    strict=True, raises=AssertionError,
    reason="realism goal: on the default plant the identified prior's held-out residual is 2.3x the real one on "
           "w0 (0.5-2x on the six other joints); w0 is 2.2x without any unmodelled effect")
REALISM_DATASETS = [pytest.param("quick_left", marks=CURRENT_PLANT_FAILS, id="default-plant-quick")]
if os.environ.get("IFL_HYBRID_CALIBRATION_SIM_DIR"):
    REALISM_DATASETS.append(pytest.param(os.environ["IFL_HYBRID_CALIBRATION_SIM_DIR"], id="given-dir"))


@pytest.mark.parametrize("dataset", REALISM_DATASETS)
def test_realism_goal(dataset: str, request: pytest.FixtureRequest,
                      valencia_calibration: Callable[..., tuple[list, dict]], left_arm: Arm) -> None:
    from ifl_hybrid.data import expand_paths
    from ifl_hybrid.sim.calibration import GOAL_BAND, compare, dataset_statistics, load_for_calibration

    if Path(dataset).is_dir():  # IFL_HYBRID_CALIBRATION_SIM_DIR
        trajs = [load_for_calibration(p) for p in expand_paths([Path(dataset)])]
    else:  # a fixture's dataset, as read by quick_left_as_learned
        trajs = [t for ts in request.getfixturevalue(f"{dataset}_as_learned").values() for t in ts]
    trajs.sort(key=lambda t: t.source)
    folds = [trajs[i::3] for i in range(3)]  # real_sets.make_folds: file i of the sorted list in fold i mod 3
    sim = dataset_statistics(left_arm, folds)
    comp = compare(sim, valencia_calibration()[1])  # the whole Valencia training set
    ratios = comp["goal"]["ratios"]
    assert sim["samples"] > 10_000 and all(r is not None and r > 0 for r in ratios.values()), ratios
    assert comp["goal"]["met"], (f"held-out identified MAE sim/real outside {GOAL_BAND} on "
                                 f"{comp['goal']['joints_outside']}: {ratios}")


@pytest.fixture(scope="module")
def quick_left_as_learned(quick_left: Path) -> dict[str, list]:
    """The quick profile's files as the learning reads them (ddq, 100 Hz), by motion."""
    from ifl_hybrid.sim.calibration import load_for_calibration

    by: dict[str, list] = {}
    for f in sorted(quick_left.parent.glob("*.csv")):
        by.setdefault(f.name.split("_")[0], []).append(load_for_calibration(f))
    return by


# The random motion's speeds and accelerations cover the test motions'. Target on
# the big joints s0..e1, recorded data at 100 Hz: p99 |dq| >= the square's and >= 0.8 x the circle's
# (the circle runs s0 at 85-90 % of its limit all the time; random reaches 0.84-0.93 x on s0, more
# than the circle on s1, e0, e1), p99 |ddq| >= both.
def test_random_motion_covers_the_test_motions(quick_left_as_learned: dict[str, list], left_arm: Arm) -> None:
    by = quick_left_as_learned

    def p99(motion: str, what: str) -> np.ndarray:
        return np.percentile(np.abs(np.concatenate([getattr(t, what) for t in by[motion]])), 99, axis=0)[:4]

    for what, circle_share in (("dq", 0.8), ("ddq", 1.0)):
        random = p99("random", what)
        assert np.all(random >= p99("square", what)), (what, random, p99("square", what))
        assert np.all(random >= circle_share * p99("circle", what)), (what, random, p99("circle", what))
    # the planned paths stay below 0.9 x the URDF limits (the generator slows them); the logged velocity of the
    # default plant overshoots that by its tracking error and the velocity estimate (measured: s1 1.51 rad/s, 1.01 x)
    dq = np.abs(np.concatenate([t.dq for t in by["random"]]))
    assert np.all(dq.max(0) <= 1.05 * left_arm.v_max), dq.max(0)


def test_subset_gives_the_same_trajectory(quick_left: Path, tmp_path: Path) -> None:
    cfg = SimConfig(side="left", seed=3, workspaces=("p60_t140",), motions=("square",))
    generate_dataset(tmp_path, config=cfg, progress=False)
    name = "square_p60_t140.csv"
    assert (tmp_path / name).read_bytes() == (quick_left.parent / name).read_bytes()


def test_describe_and_cli(quick_left: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = describe_dataset(quick_left.parent)
    assert len(rows) == 24
    for r in rows:
        assert r["rate_hz"] == RECORD_HZ and r["rows"] > 0
        assert r["duration_s"] == pytest.approx(r["rows"] / RECORD_HZ)
        assert all(lo < hi for lo, hi in zip(r["cube_min"], r["cube_max"], strict=True))
    assert cli_main(["dataset", "describe", str(quick_left.parent)]) == 0
    out = capsys.readouterr().out
    assert "spiral_p60_t70.csv" in out and "24 files" in out
    assert cli_main(["dataset", "generate", "--out", str(quick_left.parent), "--quiet"]) == 2


def test_quick_profile_is_small() -> None:
    cfg = SimConfig(profile="quick")
    assert cfg.params("random")["duration_s"] <= 20
    assert SimConfig(profile="paper").params("random")["duration_s"] > 100


def test_simulate_core_matches_lanes(left_arm: Arm) -> None:
    """Packing trajectories into shared lanes does not change any trajectory's records."""
    cfg = SimConfig(workspaces=("p60_t140",), motions=("random", "square", "circle"))
    planned = plan(cfg, left_arm)
    assert len(pack_lanes([p.joint.duration for p in planned])) == 2      # square and circle share a lane
    together = simulate(cfg, planned)
    alone = simulate(cfg, planned[2:])
    assert np.allclose(together[2].tau, alone[0].tau, atol=1e-9)
    assert np.allclose(together[2].q, alone[0].q, atol=1e-12)


def test_pieces_join_like_a_continuous_run(left_arm: Arm) -> None:
    """A trajectory cut into pieces (each after the first with a 4 s warm-up) joins seamlessly."""
    cfg = SimConfig(workspaces=("p15_t70",), motions=("random",), motion_params={"random": {"duration_s": 20.0}},
                    noise=Noise(0.0, 0.0, 0.0), record_hz=500.0)
    planned = plan(cfg, left_arm)
    cut_cfg = SimConfig(**{**cfg.__dict__, "piece_s": planned[0].joint.duration / 3 + 0.1})  # random: retimed
    items = pieces(cut_cfg, planned)
    whole, cut = simulate(cfg, planned)[0], simulate(cut_cfg, planned)[0]
    n = len(whole.q)
    assert [it.row0 for _, it in items] == np.linspace(0, n, 4).round().astype(int)[:3].tolist()
    assert items[1][1].warmup == 2000
    assert len(whole.q) == len(cut.q)
    assert np.abs(whole.q_true - cut.q_true).max() < 1e-4        # well below the 2.2e-4 rad encoder noise
    assert np.abs(whole.tau - cut.tau).max() < 0.05


def test_generation_progress_shows_whole_sim_seconds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The progress bar counts simulated seconds as whole numbers (it showed raw floats such as
    ``6.242235729888879/263``)."""
    import re

    cfg = SimConfig(side="left", seed=1, workspaces=("p15_t70",), motions=("square",),
                    motion_params={"square": {"duration_s": 1.0}})
    generate_dataset(tmp_path / "p", config=cfg, progress=True)
    err = capsys.readouterr().err
    assert "sim-s" in err and not re.search(r"\d\.\d{3,}/\d", err), err[-300:]
