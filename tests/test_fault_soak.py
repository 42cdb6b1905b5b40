"""A deployment that survives faults: TLS, SuperNode authentication, 4 robots, 10 rounds, on loopback.

The SuperLink keeps its state in a SQLite file; four registered robots run ``flower-supernode`` over TLS;
``flwr run`` starts a 10-round run of a 4-unit pure BRNN on the nominal prior (no round 0: the faults
hit training rounds) (3 robots a round, a 30 s round timeout). While it
runs, the test injects, from outside, the faults a fleet meets:

1. after round 2, robot ``KILLED`` (sampled in round 3) is SIGKILLed with its ClientApp; once the SuperLink
   has marked it offline and round 3 is done, it is restarted with the same key (the SuperLink gives it back
   its node id);
2. after round 4, robot ``LOST`` is SIGKILLed and never comes back;
3. after round 6, the SuperLink is SIGKILLed (its ServerApp with it) and restarted from its database; once
   the other robots have reconnected, ``flwr run`` with ``resume = true`` continues from RUN/state.npz,
   without ``LOST`` (RUN/clients.json keeps the run's clients: the rounds that sample it go on without it).

The run must end with all 10 rounds in RUN/metrics.csv once each, every lost reply a rejection line
naming the robot, and the final model equal to a fault-free run in which the same robots' replies were
missing in the same rounds (Flower's simulation with the ``error`` fault injected there, the same data,
seed and settings). Every process is stopped at the end. 7 minutes on the busy 2-core machine (two study
runs beside it).
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from test_secure_deployment import CONNECTION, REPO, Deployment, _descendants, _signal_group, robot_folders

from ifl_hybrid.federated.certificates import make_credentials
from ifl_hybrid.federated.strategies import sample_clients

pytestmark = pytest.mark.slow

ROBOTS = {"robot1": "random_p15_t70.csv", "robot2": "spiral_p15_t70.csv", "robot3": "random_p60_t70.csv",
          "robot4": "spiral_p60_t70.csv"}
TEST_FILES = ("square_p15_t70.csv", "circle_p15_t70.csv")
ROUNDS, PER_ROUND, SEED, TIMEOUT_S = 10, 3, 5, 30
SETTINGS = {"model": "brnn", "prior": "nominal",
            "rounds": ROUNDS, "clients-per-round": PER_ROUND, "eval-every": ROUNDS, "round-timeout": TIMEOUT_S,
            "hidden": 4, "local-epochs": 1, "threads": 1, "batch-size": 256, "seed": SEED}
RUN_CONFIG = (f"federation.expected-clients={len(ROBOTS)} federation.clients-per-round={PER_ROUND} "
              f"federation.rounds={ROUNDS} federation.eval-every={ROUNDS} federation.round-timeout={TIMEOUT_S} "
              "model.kind='brnn' prior.kind='nominal' "
              f"model.hidden=4 train.epochs=1 train.threads=1 train.batch-size=256 train.seed={SEED} "
              "federation.validate=false")


def sampled(server_round: int) -> list[str]:
    """The robots the server samples in a round (seeded: the same in the deployment and the reference)."""
    names = sorted(ROBOTS)
    return [names[i] for i in sample_clients(len(ROBOTS), PER_ROUND, SEED, server_round)]


KILLED = sampled(3)[0]
LOST_AFTER, RESTART_AFTER = 4, 6
LOST = next(r for r in sorted(ROBOTS) if r != KILLED and r in sampled(LOST_AFTER + 1))


def rows(out: Path) -> list[dict[str, str]]:
    path = out / "metrics.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


class Soak(Deployment):
    def wait_round(self, out: Path, server_round: int, timeout: float) -> None:
        deadline = time.time() + timeout
        while not any(int(r["round"]) == server_round for r in rows(out)):
            assert time.time() < deadline, f"round {server_round} not done within {timeout:g} s\n{self.report()}"
            time.sleep(0.2)

    def wait_status(self, robot: str, status: str, timeout: float) -> None:
        """Until the SuperLink lists ``robot``'s node with ``status`` (online, offline)."""
        deadline = time.time() + timeout
        while self.nodes().get(self.registered[robot]) != status:
            assert time.time() < deadline, f"{robot} not {status} within {timeout:g} s: {self.nodes()}\n{self.report()}"
            time.sleep(1)

    def kill(self, name: str) -> None:
        """SIGKILL a process started here and everything below it (a SuperNode's ClientApp, a SuperLink's
        ServerApp)."""
        proc = self.procs[name]
        below = _descendants([proc.pid])
        _signal_group(proc.pid, signal.SIGKILL)
        for pid in below:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=10)

    def run(self, out: Path, test_files: str, name: str, resume: bool = False) -> subprocess.Popen[bytes]:
        config = f"{RUN_CONFIG} federation.test-files='{test_files}' federation.out='{out}'"
        if resume:
            config += " resume=true"
        return self.start(name, ["flwr", "run", str(REPO), CONNECTION, "--stream", "--run-config", config])


@pytest.fixture(scope="module")
def soak(tmp_path_factory):
    root = tmp_path_factory.mktemp("soak")
    folders = robot_folders(root, {robot: (f,) for robot, f in ROBOTS.items()})
    creds = make_credentials(root / "creds", list(ROBOTS))
    dep = Soak(root, creds, folders)
    try:
        yield dep
    finally:
        dep.stop()


def test_a_run_survives_killed_nodes_and_a_superlink_restart(soak, tmp_path, capfd):
    dep, out, db = soak, soak.root / "run", soak.root / "superlink.db"
    test_files = ",".join(str(dep.root / "data" / f) for f in TEST_FILES)
    timeline: list[str] = []
    t0 = time.time()

    def note(what: str) -> None:
        timeline.append(f"{time.time() - t0:6.1f} s  {what}")

    dep.start_superlink(database=db)
    for robot in ROBOTS:
        reply = dep.flwr_json("supernode", "register", str(dep.creds.nodes[robot].public), CONNECTION)
        assert reply["success"], reply
        dep.registered[robot] = str(reply["node-id"])
    for robot in ROBOTS:
        dep.start_supernode(robot, dep.creds.nodes[robot].private, data=dep.data[robot])
    for robot in ROBOTS:
        dep.wait_for(robot, "SuperNode ID:", 60)
    note("SuperLink (database) and 4 robots up")
    dep.run(out, test_files, "flwr-run")
    dep.wait_round(out, 2, 240)
    dep.kill(KILLED)
    note(f"round 2 done; SIGKILL {KILLED} (sampled in round 3)")
    dep.wait_status(KILLED, "offline", 240)
    note(f"the SuperLink marks {KILLED} offline")
    dep.wait_round(out, 3, 240)
    dep.start_supernode(KILLED, dep.creds.nodes[KILLED].private, data=dep.data[KILLED], log=f"{KILLED}-restarted")
    dep.wait_for(f"{KILLED}-restarted", "SuperNode ID:", 60)
    note(f"round 3 done; {KILLED} restarted with its key")
    dep.wait_round(out, LOST_AFTER, 240)
    dep.kill(LOST)
    note(f"round {LOST_AFTER} done; SIGKILL {LOST} for good")
    dep.wait_round(out, RESTART_AFTER, 480)
    dep.kill("superlink")
    note(f"round {RESTART_AFTER} done; SIGKILL the SuperLink (and its ServerApp)")
    dep.start_superlink("superlink-restarted", database=db)
    deadline = time.time() + 180
    alive = {dep.registered[r] for r in ROBOTS if r != LOST}
    while {n for n, status in dep.nodes().items() if status == "online"} != alive:
        assert time.time() < deadline, f"the robots did not reconnect within 180 s: {dep.nodes()}\n{dep.report()}"
        time.sleep(1)
    note(f"SuperLink restarted from its database; the 3 robots but {LOST} reconnected with their node ids")
    dep.run(out, test_files, "flwr-run-resumed", resume=True)
    try:
        dep.procs["flwr-run-resumed"].wait(timeout=480)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the resumed run did not finish within 480 s\n{dep.report()}")
    note("resumed run finished")
    got = rows(out)
    assert [int(r["round"]) for r in got] == list(range(1, ROUNDS + 1)), dep.report()
    runs = dep.flwr_json("ls", CONNECTION)["runs"]
    assert [r["status"] for r in runs].count("finished:completed") == 1, f"{runs}\n{dep.report()}"
    missing = {int(r["round"]): [x.split(":")[0] for x in r["rejected"].split(";") if x] for r in got}
    # every lost reply is a line of RUN/server.log (the first run's stream through the SuperLink died with it)
    server_log = (out / "server.log").read_text()
    for r, lost in missing.items():
        for robot in lost:
            assert f" round {r}: rejected {robot} (" in server_log, dep.report()
    assert f" round {ROUNDS}/{ROUNDS} " in server_log and f"resumed without {LOST}" in server_log
    assert KILLED in missing[3], missing  # sampled in round 3 while it was down
    after = [r for r in range(LOST_AFTER + 1, ROUNDS + 1) if LOST in sampled(r)]
    assert after and all(LOST in missing[r] for r in after), missing
    late = [r for r in after if r > RESTART_AFTER]  # after the resume: absent at once, no timeout
    assert late and all(f"round {r}: rejected {LOST} (timeout): absent" in server_log for r in late), server_log
    note(f"lost replies per round: { {r: v for r, v in missing.items() if v} }")

    # the reference: Flower's simulation of the same run, the same replies missing (injected errors)
    faults = ",".join(f"{robot}:{r}:error" for r, lost in missing.items() for robot in lost)
    ref = tmp_path / "reference"
    from ifl_hybrid.cli import main

    argv = ["federate", "--data", str(dep.root / "robots"), "--pool", "robots", "--out", str(ref),
            "--no-validate", "--client-cpus", "1", "--faults", faults, "--test-files",
            *(str(dep.root / "data" / f) for f in TEST_FILES)]
    for key, value in SETTINGS.items():
        argv += [f"--{key}", str(value)]
    assert main(argv) == 0, capfd.readouterr().out
    from ifl_hybrid.federated.state import load_state

    a, b = load_state(out), load_state(ref)
    worst = max(float(np.abs(a.arrays[k].astype(np.float64) - v.astype(np.float64)).max()) for k, v in b.arrays.items())
    note(f"final model vs the reference simulation: largest weight difference {worst:.3g}")
    summary = json.loads((out / "summary.json").read_text())
    print("\n".join(["fault-soak timeline:", *timeline, f"resumed_at {summary['resumed_at']}"]))
    assert summary["rounds"] == ROUNDS and summary["resumed_at"] == RESTART_AFTER
    assert worst == 0.0, dep.report()
