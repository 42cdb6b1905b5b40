"""A secure Flower deployment on loopback: TLS, SuperNode authentication, a real federated run.

One SuperLink (``flower-superlink`` with TLS and ``--enable-supernode-auth``), the public keys
of two robots registered with ``flwr supernode register``, two ``flower-supernode`` processes
(root certificate, private key, node config ``data-dir`` / ``client-name``), one round of a
4-unit hybrid through ``flwr run`` with a connection holding the root certificate. Then the
nodes that must be refused: an unregistered key, ``--insecure`` (plain HTTP to the TLS port),
``--insecure`` with a registered key, and a registered key that trusts another CA.

Every process writes its log into the test's folder; a failed assertion prints their tails.
Everything runs in a private ``FLWR_HOME`` on free ports; every process started here (and
those Flower starts below them) is stopped at the end. About 70 s on a busy 2-core machine.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path

import pytest

from ifl_hybrid.federated.certificates import Credentials, make_credentials

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CONNECTION = "secure"
TEST_FILES = ("square_p15_t70.csv", "circle_p15_t70.csv")
ROBOTS = {"robot1": ("random_p15_t70.csv", "spiral_p15_t70.csv"),
          "robot2": ("random_p60_t70.csv", "spiral_p60_t70.csv")}
INTRUDERS = {  # case -> (what its log shows, what the SuperLink's log shows or None)
    "unregistered key": (["[code: 2004] Failed to activate SuperNode"], "No SuperNode found with the given public key"),
    "insecure": (["Exit Code: 305", "Failed to initialize the connection to the SuperLink"], None),
    "insecure with a registered key": (["SuperNode authentication requires a secure TLS connection"], None),
    "other CA": (["SSL/TLS handshake error detected", "CERTIFICATE_VERIFY_FAILED"], None),
}
RUN_CONFIG = ("federation.expected-clients=2 federation.clients-per-round=2 federation.rounds=1 "
              "federation.eval-every=1 model.hidden=4 train.epochs=1 train.threads=1 train.batch-size=256 "
              "federation.validate=false federation.round-timeout=120")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _descendants(pids: list[int]) -> list[int]:
    """Every live descendant of ``pids`` (Linux /proc), children first found first."""
    parent: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            parent[int(stat.parent.name)] = int(fields[1])
        except (OSError, IndexError, ValueError):
            continue
    found: list[int] = []
    todo = list(pids)
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p and c not in found]
        found.extend(kids)
        todo.extend(kids)
    return found


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _signal_group(pgid: int, sig: int) -> bool:
    """Send ``sig`` to a process group; False if the group is gone."""
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def intruder(case: str) -> str:
    return "intruder-" + case.replace(" ", "-")


class Deployment:
    """The processes of the test, their logs, and the Flower CLI calls against the SuperLink."""

    def __init__(self, root: Path, creds: Credentials, data: dict[str, Path]) -> None:
        self.root, self.creds, self.data = root, creds, data
        self.logs = root / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.port = _free_port()
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.registered: dict[str, str] = {}   # robot -> node id given by `flwr supernode register`
        home = root / "flwr-home"
        home.mkdir(exist_ok=True)
        (home / "config.toml").write_text(
            f'[superlink]\ndefault = "{CONNECTION}"\n\n[superlink.{CONNECTION}]\n'
            f'address = "127.0.0.1:{self.port}"\nroot-certificates = "{creds.ca_cert}"\n')
        self.env = {**os.environ, "FLWR_HOME": str(home), "FLWR_TELEMETRY_ENABLED": "0",
                    "FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION": "1", "FLWR_DISABLE_UPDATE_CHECK": "1",
                    "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
                    "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
                    "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}

    # processes -----------------------------------------------------------------------------
    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        with open(self.logs / f"{name}.log", "wb") as log:
            proc = subprocess.Popen([str(BIN / argv[0]), *argv[1:]], stdout=log, stderr=subprocess.STDOUT,
                                    env=self.env, cwd=self.root, start_new_session=True)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        path = self.logs / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait_for(self, name: str, text: str, timeout: float) -> None:
        deadline = time.time() + timeout
        while text not in self.log(name):
            proc = self.procs[name]
            assert proc.poll() is None, f"{name} exited with {proc.returncode} before {text!r}\n{self.report()}"
            assert time.time() < deadline, f"{name}: no {text!r} within {timeout:g} s\n{self.report()}"
            time.sleep(0.2)

    def start_superlink(self, name: str = "superlink", database: Path | None = None) -> None:
        """The SuperLink (log ``NAME.log``); ``database``: its state in that SQLite file (a restart reads it)."""
        c = self.creds
        self.start(name, ["flower-superlink", "--ssl-ca-certfile", str(c.ca_cert), "--ssl-certfile",
                          str(c.server_cert), "--ssl-keyfile", str(c.server_key), "--enable-supernode-auth",
                          "--disable-runtime-dependency-installation", "--port", str(self.port),
                          *(["--database", str(database)] if database else [])])
        self.wait_for(name, f"running on https://127.0.0.1:{self.port}", 60)

    def start_supernode(self, name: str, key: Path | None, root_certificates: Path | None = None,
                        insecure: bool = False, data: Path | None = None, log: str | None = None
                        ) -> subprocess.Popen[bytes]:
        """A SuperNode of robot ``name`` (its log ``LOG.log``, default ``NAME.log``)."""
        argv = ["flower-supernode", "--superlink", f"127.0.0.1:{self.port}", "--port", str(_free_port()),
                "--node-config", f'data-dir="{data or self.data["robot1"]}" client-name="{name}"']
        if insecure:
            argv.append("--insecure")
        else:
            argv += ["--root-certificates", str(root_certificates or self.creds.ca_cert)]
        if key is not None:
            argv += ["--auth-supernode-private-key", str(key)]
        if name.startswith("intruder"):  # the nodes that must be refused: give up soon instead of retrying for ever
            argv += ["--max-retries", "1", "--max-wait-time", "20"]
        return self.start(log or name, argv)

    def start_intruder(self, case: str) -> None:
        """A SuperNode that must be refused (see INTRUDERS); its log is ``intruder-CASE.log``."""
        keys, name = self.creds.nodes, intruder(case)
        if case == "unregistered key":
            self.start_supernode(name, keys["intruder"].private)
        elif case == "insecure":  # plain HTTP to the TLS port
            self.start_supernode(name, None, insecure=True)
        elif case == "insecure with a registered key":
            self.start_supernode(name, keys["robot1"].private, insecure=True)
        else:  # a registered key, but trusting another CA: the SuperLink's certificate does not verify
            other = make_credentials(self.root / "other-ca", [])
            self.start_supernode(name, keys["robot2"].private, root_certificates=other.ca_cert)

    def stop(self) -> None:
        """SIGTERM every process group started here, then SIGKILL what is left.

        The group of a SuperNode that already exited is signalled too: its SuperExec may
        outlive it. The SuperLink's SuperExec runs in a session of its own: it is found as
        a descendant before anything is stopped.
        """
        strays = _descendants([p.pid for p in self.procs.values() if p.poll() is None])
        groups = [p.pid for p in self.procs.values()]
        for g in groups:
            _signal_group(g, signal.SIGTERM)
        deadline = time.time() + 10
        while time.time() < deadline and (any(p.poll() is None for p in self.procs.values())
                                          or any(map(_alive, strays))):
            time.sleep(0.1)
        for g in groups:
            _signal_group(g, signal.SIGKILL)
        for s in strays:
            if _alive(s):
                os.kill(s, signal.SIGKILL)
        for p in self.procs.values():
            p.wait(timeout=5)

    # Flower CLI --------------------------------------------------------------------------------
    def flwr(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(BIN / "flwr"), *args], capture_output=True, text=True, env=self.env,
                              cwd=self.root, timeout=timeout)

    def flwr_json(self, *args: str) -> dict:
        res = self.flwr(*args, "--format", "json")
        out = res.stdout
        assert res.returncode == 0 and "{" in out, f"flwr {' '.join(args)}: {res.returncode}\n{out}\n{res.stderr}"
        return json.loads(out[out.index("{"):])

    def nodes(self) -> dict[str, str]:
        """Node id -> status of every SuperNode the SuperLink knows."""
        return {str(n["node-id"]): n["status"] for n in self.flwr_json("supernode", "ls", CONNECTION)["nodes"]}

    def report(self) -> str:
        """The last lines of every log (for assertion messages)."""
        return "\n".join(f"----- {p.stem} (last 40 lines)\n" + "\n".join(self.log(p.stem).splitlines()[-40:])
                         for p in sorted(self.logs.glob("*.log")))


def robot_folders(root: Path, robots: Mapping[str, tuple[str, ...]]) -> dict[str, Path]:
    """A small simulated dataset in ROOT/data (two workspaces, four short motions) and, per robot, a folder
    ROOT/robots/ROBOT holding its files."""
    from ifl_hybrid.sim import SimConfig, generate_dataset

    data = root / "data"
    generate_dataset(data, config=SimConfig(
        seed=0, workspaces=("p15_t70", "p60_t70"), motions=("random", "spiral", "square", "circle"),
        motion_params={"random": {"duration_s": 3.0}, "spiral": {"segment_s": 1.0}, "square": {"duration_s": 2.0},
                       "circle": {"duration_s": 2.0}}), progress=False)
    folders = {}
    for robot, files in robots.items():
        folders[robot] = root / "robots" / robot
        folders[robot].mkdir(parents=True)
        for f in files:
            (folders[robot] / f).write_bytes((data / f).read_bytes())
    return folders


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    """SuperLink up, two robots registered and connected, the intruders trying to connect."""
    root = tmp_path_factory.mktemp("secure")
    folders = robot_folders(root, ROBOTS)
    creds = make_credentials(root / "creds", [*ROBOTS, "intruder"])
    dep = Deployment(root, creds, folders)
    try:
        dep.start_superlink()
        for robot in ROBOTS:
            reply = dep.flwr_json("supernode", "register", str(creds.nodes[robot].public), CONNECTION)
            assert reply["success"], reply
            dep.registered[robot] = str(reply["node-id"])
        for robot in ROBOTS:
            dep.start_supernode(robot, creds.nodes[robot].private, data=folders[robot])
        for case in INTRUDERS:
            dep.start_intruder(case)
        for robot in ROBOTS:
            dep.wait_for(robot, "SuperNode ID:", 60)
        yield dep
    finally:
        dep.stop()


def test_registered_supernodes_complete_a_tls_run(deployment):
    dep = deployment
    out = dep.root / "run"
    test_files = ",".join(str(dep.root / "data" / f) for f in TEST_FILES)
    t0 = time.time()
    try:
        run = dep.flwr("run", str(REPO), CONNECTION, "--stream", "--run-config",
                       f"{RUN_CONFIG} federation.test-files='{test_files}' federation.out='{out}'", timeout=240)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"flwr run did not finish within 240 s\n{exc.stdout!r}\n{dep.report()}")
    (dep.logs / "flwr-run.log").write_text(run.stdout + run.stderr)
    # `flwr run` exits 0 even when the run fails: the SuperLink's status decides
    runs = dep.flwr_json("ls", CONNECTION)["runs"]
    assert [r["status"] for r in runs] == ["finished:completed"], f"{runs}\n{dep.report()}"
    assert (out / "summary.json").is_file() and (out / "model" / "model.pt").is_file(), dep.report()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rounds"] == 1 and summary["test"]["mean_mae"] > 0
    header, row = (out / "metrics.csv").read_text().splitlines()[:2]
    assert dict(zip(header.split(","), row.split(","), strict=True))["clients"] == "robot1;robot2"
    print(f"flwr run + status: {time.time() - t0:.1f} s")


@pytest.mark.parametrize("case", list(INTRUDERS))
def test_intruder_is_refused(deployment, case):
    dep, name = deployment, intruder(case)
    node_log, superlink_log = INTRUDERS[case]
    try:
        rc = dep.procs[name].wait(timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{case}: the SuperNode was not refused within 60 s\n{dep.report()}")
    log = dep.log(name)
    assert rc != 0 and "SuperNode ID:" not in log, f"{case}: exit status {rc}\n{dep.report()}"
    for text in node_log:
        assert text in log, f"{case}: {text!r} not in its log\n{dep.report()}"
    if superlink_log:
        assert superlink_log in dep.log("superlink"), dep.report()


def test_the_superlink_knows_only_the_registered_nodes(deployment):
    dep = deployment
    for case in INTRUDERS:
        dep.procs[intruder(case)].wait(timeout=60)
    assert dep.nodes() == {dep.registered[r]: "online" for r in ROBOTS}, dep.report()
