"""Unmodelled effects, the measurement chain and the plant variants of the simulated Baxter.

Real Pinocchio plant, real closed loop; every effect is checked against a computation of its own.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid.cli import main as cli_main
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.prior.design import COULOMB_SMOOTHING
from ifl_hybrid.robot import Arm, load_arm
from ifl_hybrid.sim import SimConfig, generate_dataset
from ifl_hybrid.sim.asbuilt import asbuilt_urdf_path
from ifl_hybrid.sim.controller import LaneItem, simulate_lanes
from ifl_hybrid.sim.effects import Backlash, CableTorque, Effects, FrictionDrift, LoadFriction, Presliding
from ifl_hybrid.sim.generator import plan, simulate
from ifl_hybrid.sim.plant import PlantParams, SEAPlant
from ifl_hybrid.sim.sensing import LogChain, jitter_ticks
from ifl_hybrid.sim.variants import BAXTER_LOG, PLANTS, plant_variant

FC, SIGMA0 = 0.5, 500.0          # presliding displacement F_c / sigma0 = 1 mrad


@pytest.fixture(scope="module")
def asbuilt() -> Arm:
    return load_arm("baxter", side="left").with_urdf(asbuilt_urdf_path("left"))


def _plant(arm: Arm, **effects: object) -> SEAPlant:
    return SEAPlant(arm, PlantParams(effects=Effects(**effects)))  # type: ignore[arg-type]


def _loop_area(arm: Arm, pre: Presliding, amplitude: float, period: float) -> float:
    """Area of the friction-displacement loop (N m rad) of the second of two periods of
    x = amplitude sin(2 pi t / period), friction from ``SEAPlant.link_friction``, 4000 steps a period
    (the bristle states are integrated exactly at any step)."""
    plant = SEAPlant(arm, PlantParams(rate_hz=4000 / period, effects=Effects(presliding=pre)))
    w = 2 * np.pi / period
    t = np.arange(0, 2 * period, plant.dt)
    v = amplitude * w * np.cos(w * t)
    plant.reset_lanes([0], 1)
    F = np.empty(len(t))
    for k, vk in enumerate(v):
        F[k] = plant.link_friction(np.full((1, 7), vk), np.zeros((1, 7)), advance=True)[0, 0]
    second = t >= period
    return float(np.sum(F[second] * v[second]) * plant.dt)        # closed integral of F dx


def test_presliding_hysteresis_is_rate_independent(asbuilt: Arm) -> None:
    """LuGre draws a hysteresis loop whose area hardly changes with the speed (memory), while the
    identification's friction basis, a function of dq only, draws a loop that vanishes when slow."""
    pre = Presliding(coulomb=(FC,) * 7, stiction=(FC,) * 7, stiffness=(SIGMA0,) * 7)
    A = 3 * FC / SIGMA0                                             # beyond the presliding range
    slow, slower = _loop_area(asbuilt, pre, A, 20.0), _loop_area(asbuilt, pre, A, 200.0)
    assert slow > 0.3 * 4 * A * FC                                  # a real loop (Coulomb's rectangle: 4 A F_c)
    assert slower == pytest.approx(slow, rel=0.05)                  # rate independent
    # the basis's Coulomb term F_c tanh(dq / v_c) on the same motions: area ~ speed
    def basis_area(period: float) -> float:
        w = 2 * np.pi / period
        t = np.arange(0, period, 1e-3)
        v = A * w * np.cos(w * t)
        return float(np.sum(FC * np.tanh(v / COULOMB_SMOOTHING) * v) * 1e-3)
    assert basis_area(200.0) < 0.2 * basis_area(20.0)
    # inside the presliding range the bristles act as a spring: F ~ sigma0 x, almost no loop
    tiny = _loop_area(asbuilt, pre, 0.05 * FC / SIGMA0, 20.0)
    assert 0 <= tiny < 0.02 * 4 * (0.05 * FC / SIGMA0) * FC


def test_load_dependent_coulomb_and_drift(asbuilt: Arm) -> None:
    mu = 0.03
    plant = _plant(asbuilt, load_friction=LoadFriction(coefficient=(mu,) * 7),
                   drift=FrictionDrift(gain=0.4, time_constant_s=100.0))
    v = np.full((1, 7), 0.5)
    sea = np.array([[10.0, 20.0, -5.0, 0.0, 1.0, 2.0, 3.0]])
    plant.set_session_time(np.array([1e6]))                         # warm: factor 1
    F = plant.link_friction(v, sea)
    assert np.allclose(F, mu * np.abs(sea) * np.tanh(0.5 / 0.02))
    plant.set_session_time(np.array([0.0]))                         # cold: x 1.4
    assert np.allclose(plant.link_friction(v, sea), 1.4 * F)
    plant.set_session_time(np.array([100.0]))
    assert np.allclose(plant.link_friction(v, sea), (1 + 0.4 / np.e) * F)
    # with presliding on, the load adds to the LuGre level: the sliding force is F_c + mu |tau_sea|
    both = _plant(asbuilt, load_friction=LoadFriction(coefficient=(mu,) * 7),
                  presliding=Presliding(coulomb=(FC,) * 7, stiction=(FC,) * 7, stiffness=(SIGMA0,) * 7))
    both.reset_lanes([0], 1)
    for _ in range(400):                                            # slide 0.1 rad
        F = both.link_friction(v, sea, advance=True)
    assert np.allclose(F, FC + mu * np.abs(sea), rtol=1e-6)


def test_backlash_dead_zone(asbuilt: Arm) -> None:
    b = 2e-3
    plant = _plant(asbuilt, backlash=Backlash(half_width=(0.0,) * 4 + (b,) * 3))
    inside = np.array([[0.0, 0.0, 0.0, 0.0, 0.9 * b, -0.5 * b, 0.0]])
    tau = plant.transmission(inside, np.full((1, 7), 0.3))
    assert np.all(tau[0, 4:] == 0.0)                                # no torque (spring nor damper) in the gap
    assert np.allclose(tau[0, :4], plant.D[:4] * 0.3)               # joints without backlash: as before
    outside = np.array([[1e-3] * 4 + [b + 1e-3, -(b + 2e-3), b + 1e-4]])
    tau = plant.transmission(outside, np.zeros((1, 7)))
    expect = plant.K * np.sign(outside) * (np.abs(outside) - np.r_[np.zeros(4), np.full(3, b)])
    assert np.allclose(tau, expect)
    assert np.allclose(plant.sensed_torque(np.stack([np.zeros((1, 7)), 0 * outside, outside, 0 * outside])), expect)
    # a held pose: the springs take up the play and hold gravity, nothing moves
    q0 = np.array([[0.2, -0.6, 0.3, 1.4, 0.2, 0.6, 0.0]])
    S = plant.static_state(q0)
    hold = plant.transmission(S[2] - S[0], 0.0)
    for _ in range(400):
        plant.step(S, hold)
    assert np.abs(S[0] - q0).max() < 1e-6


def test_cable_torque_is_outside_the_rigid_body_basis(asbuilt: Arm) -> None:
    cab = CableTorque(amplitude=(0.3,) * 7, seed=5)
    plant = _plant(asbuilt, cables=cab)
    q = np.linspace(-np.pi, np.pi, 721)[:-1]
    tau = plant.cable_torque(np.repeat(q[:, None], 7, axis=1))
    phi = cab.phases()
    assert np.allclose(tau[:, 2], 0.3 * (np.sin(2 * q + phi[0, 2]) + np.sin(3 * q + phi[1, 2])))
    # gravity and the identification's bias give 1, sin q, cos q of a joint's own angle: orthogonal
    X = np.stack([np.ones_like(q), np.sin(q), np.cos(q)], axis=1)
    fit = X @ np.linalg.lstsq(X, tau, rcond=None)[0]
    assert np.abs(fit).max() < 1e-9 * np.abs(tau).max() + 1e-12
    with pytest.raises(ConfigError, match=r"cables\.harmonics"):
        CableTorque(harmonics=(1, 2))


def _reference_step(plant: SEAPlant, S: np.ndarray, tau_motor: np.ndarray) -> None:
    """One plant step from the plant's own force methods, composed as the docstring of plant.py writes it."""
    defl = S[2:] - S[:2]
    sea = plant.transmission(defl[0], defl[1])
    tau_link = sea - plant.bl * S[1]
    tau_link[:, plant.s1] += plant.s1_torque(S[0, :, plant.s1])
    tau_link += plant.cable_torque(S[0])
    tau_link -= plant.link_friction(S[1], sea, advance=True)
    acc = np.stack([plant.arm.aba(S[0], S[1], tau_link),
                    (tau_motor - sea - plant.drift * plant.friction(S[3])) * plant._inv_B])
    S[1::2] += plant.dt * acc
    S[0::2] += plant.dt * S[1::2]


@pytest.mark.parametrize("variant", ["default", "hard", "legacy"])
def test_fused_step_equals_the_force_methods(asbuilt: Arm, variant: str) -> None:
    """SEAPlant.step (fused, on buffers) gives what its force methods give, to the last bit, across lane
    counts and warm-up updates (the buffers are rebuilt, the levels refilled)."""
    fused, ref = (SEAPlant(asbuilt, plant_variant(variant, "left")[0]) for _ in range(2))
    rng = np.random.default_rng(5)
    for B in (3, 5, 3):
        q = asbuilt.q_lower + (asbuilt.q_upper - asbuilt.q_lower) * rng.uniform(0.3, 0.7, (B, 7))
        S = fused.static_state(q)
        S[1] = rng.normal(0.0, 0.3, (B, 7))
        S[3] = S[1] + rng.normal(0.0, 0.01, (B, 7))
        tau = fused.holding_torque(S) + rng.normal(0.0, 0.5, (B, 7))
        S_ref = S.copy()
        for p in (fused, ref):
            p.reset_lanes(list(range(B)), B)
        for k in range(60):
            if k % 20 == 0:
                t = rng.uniform(0.0, 2000.0, B)
                for p in (fused, ref):
                    p.set_session_time(t)
            fused.step(S, tau)
            _reference_step(ref, S_ref, tau)
        assert fused.w is not None and ref.w is not None
        assert np.array_equal(S, S_ref) and np.array_equal(fused.w, ref.w), np.abs(S - S_ref).max()


def test_effect_parameters_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"presliding\.coulomb"):
        Presliding(coulomb=(-1.0,) * 7)
    with pytest.raises(ConfigError, match=r"backlash\.half_width"):
        Backlash(half_width=(0.0,) * 6)
    with pytest.raises(ConfigError, match=r"log\.effort"):
        LogChain(effort="current")
    with pytest.raises(ConfigError, match="plant variant 'soft'"):
        SimConfig(plant_variant="soft")
    with pytest.raises(ConfigError, match="record_hz must divide"):
        SimConfig(record_hz=300.0)


def test_jitter_ticks_bounds() -> None:
    j = jitter_ticks(LogChain(jitter_s=0.01), 500, 10, 1000.0, np.random.default_rng(0))
    assert j is not None and j[0] == 0 and j[-1] == 0 and np.abs(j).max() == 4 and np.any(j != 0)
    assert jitter_ticks(LogChain(jitter_s=0.01), 50, 2, 1000.0, np.random.default_rng(0)) is None  # no room


@pytest.fixture(scope="module")
def circle() -> tuple[SimConfig, list]:
    cfg = SimConfig(workspaces=("p15_t70",), motions=("circle",), motion_params={"circle": {"duration_s": 3.0}})
    return cfg, plan(cfg, load_arm("baxter", side="left"))


def test_measurement_chain_quantised_lagged_and_sea_effort(circle) -> None:
    cfg, planned = circle
    sim = simulate(cfg, planned)[0]
    chain = cfg.log_chain()
    assert chain == BAXTER_LOG and cfg.record_hz == 100.0
    for x, step in ((sim.q, 2 * np.pi / 16384), (sim.dq, np.pi / 8000), (sim.tau, 0.004)):
        r = x / step
        assert np.abs(r - np.round(r)).max() < 1e-6                 # on the grid
    assert np.all(np.abs(sim.q - sim.q_true) <= np.pi / 16384 + 1e-12)   # rounding, no noise
    # the velocity estimate lags the positions' central difference by tau_v + half a tick
    moving = np.abs(sim.dq[:, 0]).max() > 0.1
    assert moving
    v = np.gradient(sim.q[:, 0]) * cfg.record_hz
    t = np.arange(len(v))
    lags = np.arange(0, 3.01, 0.1)
    err = [np.mean((np.interp(t - lag, t, v) - sim.dq[:, 0])[20:-20] ** 2) for lag in lags]
    assert lags[int(np.argmin(err))] == pytest.approx((0.015 + 0.0005) * cfg.record_hz, abs=0.35)
    # SEA effort: the command minus the motor's inertia and friction; at rest the two agree
    cmd = simulate(replace(cfg, log=replace(BAXTER_LOG, effort="command")), planned)[0]
    assert np.array_equal(cmd.q, sim.q)                             # the same run, another effort logged
    assert np.abs(np.mean(cmd.tau[:10] - sim.tau[:10], axis=0)).max() < 0.15   # at rest: sensor noise only
    assert np.abs(cmd.tau - sim.tau).max() > 0.2


def test_jitter_moves_only_the_jittered_rows(asbuilt: Arm, circle) -> None:
    cfg, planned = circle
    from ifl_hybrid.prior.spring import S1Spring
    from ifl_hybrid.sim.controller import Feedforward

    nominal = load_arm("baxter", side="left")
    path = planned[0].joint
    rows = 200
    j = np.zeros(rows, dtype=np.int64)
    j[50:150:7] = 3
    j[53:150:11] = -2
    chain = LogChain(encoder_counts=16384, velocity_time_constant_s=0.015)
    runs = []
    for jit in (None, j):
        plant = SEAPlant(asbuilt, plant_variant("legacy", "left")[0])
        ff = Feedforward(nominal, S1Spring(), SEAPlant(nominal, PlantParams()))
        item = LaneItem(path, rows, np.random.default_rng(1), jitter=jit)
        runs.append(simulate_lanes(plant, ff, [[item]], cfg.gains, cfg.noise, 100.0, log=chain))
    same = j == 0
    assert np.array_equal(runs[0].q[same], runs[1].q[same]) and np.array_equal(runs[0].tau[same], runs[1].tau[same])
    assert np.all(np.abs(runs[0].q_true[~same] - runs[1].q_true[~same]).max(axis=-1) > 0)


@pytest.mark.slow
def test_variants_in_the_manifest_and_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert PLANTS == ("default", "hard", "legacy")
    d, h = plant_variant("default", "left")[0].effects, plant_variant("hard", "left")[0].effects
    assert all(np.all(np.asarray(getattr(h, k).__dict__[f]) >= np.asarray(getattr(d, k).__dict__[f]))
               for k, f in (("presliding", "coulomb"), ("backlash", "half_width"), ("cables", "amplitude")))
    assert plant_variant("legacy", "left")[0].effects == Effects() and plant_variant("legacy", "left")[1] == LogChain()
    cfg = SimConfig(workspaces=("p15_t70",), motions=("square",), motion_params={"square": {"duration_s": 1.5}},
                    plant_variant="hard")
    info = json.loads(generate_dataset(tmp_path / "hard", config=cfg, progress=False).read_text())
    assert info["plant"] == "hard" and info["rate_hz"] == 100.0
    assert info["config"]["plant"]["effects"]["backlash"]["half_width"] == list(h.backlash.half_width)
    assert info["config"]["log"]["effort"] == "sea"
    assert cli_main(["dataset", "generate", "--out", str(tmp_path / "x"), "--plant", "soft", "--quiet"]) == 2
    assert "unknown plant variant --plant 'soft'" in capsys.readouterr().err
