"""Tracking loop: the CasADi plant is the simulator's plant, the oracle tracks, bad inputs, the CLI."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ifl_hybrid.checkpoint import save_checkpoint
from ifl_hybrid.cli import main
from ifl_hybrid.control.experiment import load_model, plan_motion
from ifl_hybrid.control.plant_casadi import CasadiPlant
from ifl_hybrid.control.tracking import (
    PDGains,
    TrackingLoop,
    oracle_feedforward,
    tick_times,
    tracking_metrics,
    zero_feedforward,
)
from ifl_hybrid.data import Trajectory, write_paper_file
from ifl_hybrid.data.paper_format import PAPER_JOINTS
from ifl_hybrid.data.windows import DataConfig
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models import MinMaxScaling, ModelConfig, build_model, paper_scaling
from ifl_hybrid.robot import RobotSpec
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.plant import SEAPlant, asbuilt_params
from ifl_hybrid.sim.workspaces import Workspace


@pytest.fixture(scope="module")
def cplant(left_arm):
    return CasadiPlant(SEAPlant(left_arm.with_urdf(asbuilt_urdf_path("left")), asbuilt_params("left")))


@pytest.fixture(scope="module")
def circle(left_arm):
    return plan_motion(left_arm, Workspace(15, 70, "left"), "circle", duration_s=2.0)


def test_ode_equals_simulator_step(cplant):
    plant = cplant.plant
    rng = np.random.default_rng(0)
    B = 4
    S = np.zeros((4, B, 7))
    S[0] = rng.uniform(plant.arm.q_lower, plant.arm.q_upper, (B, 7))
    S[1] = rng.normal(size=(B, 7))
    S[2], S[3] = S[0] + 0.02 * rng.normal(size=(B, 7)), S[1] + 0.1 * rng.normal(size=(B, 7))
    u = 5 * rng.normal(size=(B, 7))
    S1 = S.copy()
    plant.step(S1, u)
    acc = (S1[1::2] - S[1::2]) / plant.dt  # semi-implicit Euler: velocities first, from the start state
    for b in range(B):
        xdot = np.array(cplant.ode(S[:, b].reshape(-1), u[b])).ravel()
        np.testing.assert_allclose(xdot[:7], S[1, b], atol=1e-12)
        np.testing.assert_allclose(xdot[7:14], acc[0, b], atol=1e-5)   # s1 spring table: ~1e-5 N m
        np.testing.assert_allclose(xdot[21:], acc[1, b], atol=1e-9)


def test_rk4_rollout_matches_simulator_plant(cplant):
    """Open loop from the static state under a held torque + 3 Hz wobble, 0.3 s: RK4 at 1 kHz against the
    simulator's own integrator at 20 kHz (its 2 kHz default is the coarser of the two)."""
    arm = cplant.plant.arm
    q0 = 0.5 * (arm.q_lower + arm.q_upper)
    S0 = cplant.plant.static_state(q0[None])
    hold = cplant.plant.K * (S0[2, 0] - S0[0, 0])
    ticks = np.arange(300) * 1e-3
    U = hold + 2.0 * np.sin(2 * np.pi * 3 * ticks)[:, None] * np.array([1, 1, 1, 1, 0.3, 0.3, 0.3])

    def simulator(rate: float) -> np.ndarray:
        p = SEAPlant(arm, asbuilt_params("left", rate_hz=rate))
        S, sub = S0.copy(), int(rate / 1000)
        for k in range(len(ticks)):
            for _ in range(sub):
                p.step(S, U[k][None])
        return S[:, 0].reshape(-1)

    x = np.array(cplant.rk4(1e-3).mapaccum(len(ticks))(S0[:, 0].reshape(-1), U.T))[:, -1]
    fine, coarse = simulator(20000.0), simulator(2000.0)
    assert np.abs(fine[:7] - q0).max() > 0.01                      # it moved
    assert np.abs(x[:7] - fine[:7]).max() < 5e-5                   # rad
    assert np.abs(x[:7] - fine[:7]).max() < np.abs(coarse[:7] - fine[:7]).max()


def test_oracle_feedforward_tracks_and_pd_does_not(cplant, circle, left_arm):
    loop = TrackingLoop(cplant, left_arm.effort_max)
    ticks = tick_times(circle.duration, 1e-3, 0.2)
    oracle = loop.run(circle, oracle_feedforward(cplant, circle, ticks, 1e-3), PDGains.default(), ticks)
    pd = loop.run(circle, zero_feedforward(circle, ticks, 7), PDGains.default(), ticks)
    m_or = tracking_metrics(cplant.plant.arm, circle, oracle)
    m_pd = tracking_metrics(cplant.plant.arm, circle, pd)
    assert m_or["ee_rms_mm"] < 0.02 and m_or["ee_max_mm"] < 0.05
    assert max(m_or["joint_rms_rad"].values()) < 2e-5
    assert m_pd["ee_rms_mm"] > 5.0 and m_pd["ee_rms_mm"] > 300 * m_or["ee_rms_mm"]
    assert m_or["real_time_factor"] > 1.0


def test_dt_above_1_ms_is_refused_and_an_earlier_result_is_kept(cplant, left_arm, tmp_path, capsys):
    """``--dt`` is the loop step in ms, <= 1 (docs/tracking.md): 2 ms is refused, by the loop and by
    ``ifl-hybrid track`` (exit 2), before anything is written over an earlier result in --out."""
    message = "loop step dt must be in (0, 1 ms], got 2 ms"
    with pytest.raises(ConfigError, match=re.escape(message)):
        TrackingLoop(cplant, left_arm.effort_max, dt=2e-3)
    out = tmp_path / "track"
    out.mkdir()
    earlier = {name: f"an earlier run's {name}\n".encode() for name in ("config.json", "results.json", "tracking.png")}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    code = main(["track", "--motion", "circle", "--duration", "2", "--settle", "0", "--model", "pd", "--dt", "2",
                 "--out", str(out)])
    assert code == 2 and message in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == earlier


def test_ik_failure_is_a_clear_error(left_arm):
    with pytest.raises(ConfigError, match="out of reach"):
        plan_motion(left_arm, Workspace(15, 70, "left", r_c=1.5), "square")
    with pytest.raises(ConfigError, match="IK cannot follow"):
        plan_motion(left_arm, Workspace(15, 70, "left", r_c=1.3), "circle", duration_s=2.0)
    with pytest.raises(ConfigError, match="square and circle"):
        plan_motion(left_arm, Workspace(15, 70, "left"), "spiral")


def test_gains_must_be_positive(capsys):
    d = PDGains.default()
    with pytest.raises(ConfigError, match="gain kp must be > 0"):
        PDGains((0.0,) * 7, d.kd, d.dm)
    with pytest.raises(ConfigError, match="gain dm must be > 0"):
        PDGains(d.kp, d.kd, (-1.0, *d.dm[1:]))
    assert main(["track", "--motion", "circle", "--kp", "1,2", "--model", "pd"]) == 2
    assert "--kp needs 1 or 7 values" in capsys.readouterr().err
    assert main(["track", "--motion", "circle", "--kd", "0", "--model", "pd"]) == 2
    assert "gain kd must be > 0" in capsys.readouterr().err


def _run(tmp_path, name, cfg, scaling, side="left"):
    model = build_model(cfg, scaling, seed=0)
    return save_checkpoint(tmp_path / name, model, robot=RobotSpec("baxter", side), data=DataConfig())


def test_model_for_another_arm_or_joint_count_is_refused(tmp_path, left_arm, right_arm):
    right = _run(tmp_path, "right", ModelConfig("brnn", hidden=4), paper_scaling(right_arm), "right")
    with pytest.raises(ConfigError, match="trained for the right arm"):
        load_model(right, left_arm)
    s = paper_scaling(left_arm)
    six = MinMaxScaling(s.joint_names[:6], s.q_low[:6], s.q_high[:6], s.dq_max[:6], s.tau_max[:6])
    bad = _run(tmp_path, "six", ModelConfig("brnn", hidden=4), six)
    with pytest.raises(ConfigError, match="for 6 joints"):
        load_model(bad, left_arm)
    assert main(["track", "--model", str(bad), "--motion", "circle", "--arm", "left"]) == 2


def test_cli_compare_end_to_end(tmp_path, left_arm, capsys):
    run = _run(tmp_path, "hyb", ModelConfig("hybrid", hidden=4), paper_scaling(left_arm))
    out = tmp_path / "out"
    rc = main(["track", "--model", str(run), "--compare", "--motion", "circle", "--workspace", "15,70",
               "--arm", "left", "--duration", "2", "--settle", "0.2", "--out", str(out), "--name", "mine"])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())["models"]
    assert list(res) == ["pd", "prior", "mine", "plant"]  # --name (default: the run folder's name, hyb)
    for r in res.values():
        assert set(r["joint_rms_rad"]) == set(PAPER_JOINTS) and r["ee_max_mm"] >= r["ee_rms_mm"] >= 0
    assert res["plant"]["ee_rms_mm"] < res["prior"]["ee_rms_mm"] < res["pd"]["ee_rms_mm"]
    assert (out / "tracking.png").stat().st_size > 10_000
    assert json.loads((out / "config.json").read_text())["provenance"]["package"] == "ifl_hybrid"
    assert "EE RMS mm" in capsys.readouterr().out


def test_run_names_come_from_the_run_folders():
    from ifl_hybrid.control.experiment import run_names

    assert run_names(["pd", "runs/a/model", "runs/b", "plant"]) == ["pd", "a", "b", "plant"]
    assert run_names(["s/x/seed0/model", "s/y/seed0/model"]) == ["x/seed0", "y/seed0"]
    assert run_names(["/abs/hybrid-rbd"]) == ["hybrid-rbd"]


def test_cli_file_motion(tmp_path, circle):
    t = np.arange(0, circle.duration, 1 / 500)
    q, dq, _ = circle.sample(t)
    f = tmp_path / "circle_p15_t70.csv"
    write_paper_file(f, Trajectory(q, dq, np.zeros_like(q), 500.0, PAPER_JOINTS))
    out = tmp_path / "o"
    assert main(["track", "--model", "prior", "--motion", str(f), "--settle", "0.1", "--out", str(out),
                 "--no-plot"]) == 0
    assert json.loads((out / "results.json").read_text())["models"]["prior"]["ee_rms_mm"] < 20


def test_planned_motion_is_the_datasets(left_arm, circle):
    """The tracked circle is the dataset generator's circle_p15_t70 (same IK, same seeded wrist roll)."""
    from ifl_hybrid.sim.generator import SimConfig, plan

    cfg = SimConfig(side="left", workspaces=("p15_t70",), motions=("circle",),
                    motion_params={"circle": {"duration_s": 2.0}})
    ref = plan(cfg, left_arm)[0].joint
    t = np.linspace(0, ref.duration, 200)
    assert abs(circle.duration - ref.duration) < 1e-12
    np.testing.assert_allclose(circle.sample(t)[0], ref.sample(t)[0], atol=1e-12)
