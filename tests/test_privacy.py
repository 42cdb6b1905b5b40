"""Differential privacy: each client clips and noises its own update; the run's epsilon from Flower's accountant."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_federated import TINY

from ifl_hybrid.cli import main
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.privacy import DP_DELTA, dp_update, privacy_spent
from ifl_hybrid.federated.state import load_state


def test_client_update_is_clipped_noised_and_seeded():
    ref = {"w": np.zeros((300, 200), np.float32), "b": np.ones(5, np.float32), "stage": np.array([0.1, 0.2])}
    arrays = {"w": np.full((300, 200), 0.01, np.float32), "b": np.full(5, 3.0, np.float32),
              "stage": np.array([9.0, 9.0])}
    clipped = dp_update(arrays, ref, clip=0.5, noise=0.0, seed=1, fixed=["stage"])
    d = np.concatenate([(clipped[k].astype(float) - ref[k]).ravel() for k in ("w", "b")])
    assert np.linalg.norm(d) == pytest.approx(0.5, rel=1e-6)  # the update was 7.7 long: scaled to C
    np.testing.assert_array_equal(clipped["stage"], ref["stage"])  # fixed by the server: the reference's
    assert clipped["w"].dtype == np.float32 and clipped["stage"].dtype == np.float64
    noisy = dp_update(arrays, ref, clip=0.5, noise=2.0, seed=1, fixed=["stage"])
    noise = noisy["w"].astype(float) - clipped["w"]
    assert float(np.std(noise)) == pytest.approx(2.0 * 0.5, rel=0.01)  # std z C (60,000 draws: 0.3 % sigma)
    assert abs(float(np.mean(noise))) < 0.02
    np.testing.assert_array_equal(noisy["w"], dp_update(arrays, ref, 0.5, 2.0, 1, ["stage"])["w"])  # seeded
    assert not np.array_equal(noisy["w"], dp_update(arrays, ref, 0.5, 2.0, 2, ["stage"])["w"])
    small = {"w": np.full((300, 200), 1e-6, np.float32), "b": np.ones(5, np.float32), "stage": ref["stage"]}
    np.testing.assert_array_equal(dp_update(small, ref, 0.5, 0.0, 1, ["stage"])["w"], small["w"])  # inside C
    with pytest.raises(ConfigError, match="dp-clip must be > 0"):
        dp_update(arrays, ref, 0.0, 1.0, 1)


def _rdp_epsilon(noise: float, releases: int, delta: float, orders) -> float:
    """Epsilon of ``releases`` Gaussian releases of multiplier ``noise``, by hand: RDP alpha / (2 z^2) each,
    composed by addition, converted at delta as dp-accounting does (Canonne, Kamath, Steinke 2020:
    rdp + log((alpha - 1) / alpha) - (log delta + log alpha) / (alpha - 1)), minimised over the orders."""
    best = math.inf
    for a in orders:
        if a <= 1:
            continue
        rdp = releases * a / (2 * noise**2)
        best = min(best, rdp + math.log((a - 1) / a) - (math.log(delta) + math.log(a)) / (a - 1))
    return max(best, 0.0)


def test_epsilon_against_the_server_by_hand_and_the_documented_example():
    from flwr.serverapp import NeighboringRelation, PrivacyConfig, RdpAccountant, SamplingMethod

    orders = RdpAccountant(PrivacyConfig(DP_DELTA, 1, NeighboringRelation.ADD_OR_REMOVE_ONE,
                                         SamplingMethod.NO_AMPLIFICATION)).state_dict()["orders"]
    # 18 robots, 4 a round with equal weights, 100 rounds, z = 1 (docs/robustness.md's example)
    names = [[f"r{(4 * k + i) % 18}" for i in range(4)] for k in range(100)]
    rounds = [{"clients": c, "weights": [0.25] * 4} for c in names]
    spent = privacy_spent(rounds, 1.0, 18)
    most = max(sum(f"r{c}" in n for n in names) for c in range(18))
    assert spent["against_server"]["releases"] == most == 23
    assert spent["against_server"]["epsilon"] == pytest.approx(_rdp_epsilon(1.0, most, DP_DELTA, orders), rel=1e-9)
    # the released average: multiplier z sqrt(4 x 1/16) / (1/4) = 2, Poisson at 4/18, 100 rounds
    assert spent["released_model"]["multiplier_range"] == [2.0, 2.0]
    assert spent["released_model"]["epsilon"] < spent["against_server"]["epsilon"]
    # the model alone: every round counted once, multiplier 2, no amplification would give this bound
    assert spent["released_model"]["epsilon"] < _rdp_epsilon(2.0, 100, DP_DELTA, orders)
    assert spent["rounds"] == 100 and spent["delta"] == DP_DELTA
    assert spent["against_server"]["epsilon"] == pytest.approx(33.13, abs=0.01)  # the figures docs quote
    assert spent["released_model"]["epsilon"] == pytest.approx(6.18, abs=0.01)
    with pytest.raises(ConfigError, match="noise multiplier > 0"):
        privacy_spent(rounds, 0.0, 18)


def test_a_dp_run_reports_its_epsilon(tiny_sim, tmp_path, capsys):
    run = tmp_path / "dp"
    rc = main(["federate", "--data", str(tiny_sim), "--pool", "all", "--strategy", "fedavg", "--rounds", "2",
               "--eval-every", "5", "--seed", "1", "--dp-clip", "0.5", "--dp-noise", "1.0", "--out", str(run), *TINY])
    out = capsys.readouterr().out
    assert rc == 0, out
    summary = json.loads((run / "summary.json").read_text())
    p = summary["privacy"]
    assert p["noise_multiplier"] == 1.0 and p["rounds"] == 2 and p["population"] == 18
    assert 0 < p["released_model"]["epsilon"] < p["against_server"]["epsilon"]
    assert f"privacy: epsilon {p['against_server']['epsilon']:.3g} against the server" in out
    rows = load_state(run).rows
    assert all(r["dp_noise_std"] == 0.5 for r in rows)
    assert all(min(r["update_norms"]) > 0.5 for r in rows)  # clipped to 0.5, then noised by each client
