"""The one atomic writer (ifl_hybrid.atomic_io.atomic_path): a failed write leaves the old file byte for byte
and no temporary behind, a finished one replaces it, and every writer of the package goes through it."""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ifl_hybrid import atomic_io

PACKAGE = Path(atomic_io.__file__).resolve().parent


class Interrupted(Exception):
    """Raised inside a writer, in the middle of its write."""


def _only(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_a_failure_mid_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old \x00 bytes")
    with pytest.raises(Interrupted), atomic_io.atomic_open(target, "wb") as fh:
        fh.write(b"half of the new")
        raise Interrupted
    assert target.read_bytes() == b"old \x00 bytes"
    assert _only(tmp_path) == ["out.bin"]
    # a folder written at the temporary path goes too
    with pytest.raises(Interrupted), atomic_io.atomic_path(target) as tmp:
        tmp.mkdir()
        (tmp / "part").write_text("x")
        raise Interrupted
    assert target.read_bytes() == b"old \x00 bytes" and _only(tmp_path) == ["out.bin"]


def test_a_finished_write_replaces_the_file_and_a_folder(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    atomic_io.write_text_atomic(target, "one\n")
    atomic_io.write_text_atomic(target, "two\n")
    assert target.read_text() == "two\n" and _only(target.parent) == ["out.txt"]
    atomic_io.write_bytes_atomic(target, b"\x01\x02")
    assert target.read_bytes() == b"\x01\x02"
    atomic_io.write_json_atomic(target, {"a": np.arange(2), "p": Path("x")})
    assert target.read_text() == '{\n  "a": [\n    0,\n    1\n  ],\n  "p": "x"\n}\n'
    # a folder over a folder: the old one is moved aside, then deleted
    folder = tmp_path / "ck"
    for text in ("first", "second"):
        with atomic_io.atomic_path(folder) as tmp:
            tmp.mkdir()
            (tmp / "f.txt").write_text(text)
    assert (folder / "f.txt").read_text() == "second" and _only(folder) == ["f.txt"]
    assert _only(tmp_path) == ["ck", "sub"]
    # a private file is never readable by others
    key = tmp_path / "k.key"
    atomic_io.write_text_atomic(key, "secret", mode=0o600)
    assert key.stat().st_mode & 0o777 == 0o600


def test_a_block_that_writes_nothing_leaves_the_target(tmp_path):
    target = tmp_path / "t"
    target.write_text("kept")
    with pytest.raises(FileNotFoundError, match="nothing was written"), atomic_io.atomic_path(target):
        pass
    assert target.read_text() == "kept" and _only(tmp_path) == ["t"]


def _trajectory():
    from ifl_hybrid.data.trajectory import Trajectory

    rng = np.random.default_rng(0)
    q, dq, tau = (rng.normal(size=(20, 7)) for _ in range(3))
    return Trajectory(q, dq, tau, 100.0, ("s0", "s1", "e0", "e1", "w0", "w1", "w2"), source="synthetic")


def _writers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, tuple[Path, Callable[[], object]]]:
    """Each writer of the package: (the file or folder it writes, a call that writes it)."""
    from ifl_hybrid import native
    from ifl_hybrid.checkpoint import save_checkpoint
    from ifl_hybrid.data.named_csv import write_named_csv
    from ifl_hybrid.data.paper_format import write_paper_file
    from ifl_hybrid.federated.prepared_cache import _save
    from ifl_hybrid.federated.state import ServerState, save_state
    from ifl_hybrid.models import ModelConfig, build_model, paper_scaling
    from ifl_hybrid.robot import RobotSpec, load_arm
    from ifl_hybrid.sim.asbuilt import perturb_urdf

    traj = _trajectory()
    nominal = load_arm("baxter", side="left").urdf_path

    def checkpoint():
        model = build_model(ModelConfig("brnn"), paper_scaling(load_arm("baxter", side="left")), seed=0)
        return save_checkpoint(tmp_path / "ck", model, robot=RobotSpec("baxter", "left"))

    def prepared():
        from ifl_hybrid.data.windows import PreparedTrajectory

        return _save(tmp_path / "cache" / "k.npz", PreparedTrajectory("x", traj.q, traj.dq, traj.tau, 100.0))

    def library():
        # a stand-in compiler: the build's last command writes the library at the path it is given
        write = [sys.executable, "-c", "import sys; open(sys.argv[1], 'w').write('lib')"]
        monkeypatch.setattr(native, "_build_commands", lambda src, obj, lib: [[*write, str(lib)]])
        return native.build(tmp_path / "native" / "bigru-test.so")

    def figure():
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(1, 1))
        try:
            return atomic_io.save_figure_atomic(fig, tmp_path / "fig.png", dpi=20, colors=8)
        finally:
            plt.close(fig)

    return {
        "checkpoint.save_checkpoint": (tmp_path / "ck", checkpoint),
        "data.named_csv.write_named_csv": (tmp_path / "a.csv", lambda: write_named_csv(tmp_path / "a.csv", traj)),
        "data.paper_format.write_paper_file": (tmp_path / "p.txt", lambda: write_paper_file(tmp_path / "p.txt", traj)),
        "sim.asbuilt.perturb_urdf": (tmp_path / "a.urdf", lambda: perturb_urdf(nominal, "left_s0",
                                                                                tmp_path / "a.urdf", 1)),
        "federated.state.save_state": (tmp_path / "run" / "state.npz", lambda: save_state(
            tmp_path / "run", ServerState(1, {"w": np.ones(3, np.float32)}, "f"))),
        "federated.prepared_cache._save": (tmp_path / "cache" / "k.npz", prepared),
        "atomic_io.write_text_atomic": (tmp_path / "t.txt",
                                        lambda: atomic_io.write_text_atomic(tmp_path / "t.txt", "new")),
        "atomic_io.write_json_atomic": (tmp_path / "j.json",
                                        lambda: atomic_io.write_json_atomic(tmp_path / "j.json", [1])),
        "atomic_io.save_figure_atomic": (tmp_path / "fig.png", figure),
        "native.build": (tmp_path / "native" / "bigru-test.so", library),
    }


def _snapshot(path: Path) -> dict[str, bytes]:
    if path.is_dir():
        return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}
    return {"": path.read_bytes()}


def test_every_writer_goes_through_the_one_writer(tmp_path, monkeypatch):
    """Each writer, with the final rename failing: it raises, its old output stays byte for byte and no
    temporary is left; then, renaming again, it replaces the output."""
    writers = _writers(tmp_path, monkeypatch)
    for _, write in writers.values():
        write()
    before = {name: _snapshot(target) for name, (target, _) in writers.items()}
    listing = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    published = []
    real = atomic_io._publish

    def failing(tmp: Path, target: Path) -> None:
        published.append(target)
        raise Interrupted(target)

    monkeypatch.setattr(atomic_io, "_publish", failing)
    for name, (target, write) in writers.items():
        with pytest.raises(Interrupted):
            write()
        assert published[-1] == target, name
        assert _snapshot(target) == before[name], name
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == listing
    monkeypatch.setattr(atomic_io, "_publish", real)
    for _, write in writers.values():
        write()
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == listing


def test_no_module_renames_files_itself():
    """Nothing in the package but atomic_io.py replaces or renames a file. The one exception is the study
    cache's dataset folder, generated under a fixed ``.partial`` name that the next run clears after
    a crash (studies/execute.py)."""
    allowed = {("studies/execute.py", "tmp.rename(folder)")}
    found = []
    for f in sorted(PACKAGE.rglob("*.py")):
        rel = f.relative_to(PACKAGE).as_posix()
        if rel == "atomic_io.py":
            continue
        for line in f.read_text().splitlines():
            renames = re.search(r"\bos\.(replace|rename)\(|\.rename\(|shutil\.move\(|\.replace\((tmp|old)\b", line)
            if renames and (rel, line.strip()) not in allowed:
                found.append(f"{rel}: {line.strip()}")
    assert not found, found


def test_temporary_names_are_hidden_and_of_this_process(tmp_path):
    with atomic_io.atomic_path(tmp_path / "x.csv") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".x.csv.") and not tmp.exists()
        assert f".{os.getpid()}." in tmp.name and tmp.suffix == ".tmp"
        tmp.write_text("1")
