"""Client pools: the paper's, built from a dataset folder's file names, and two for any recordings.

Files are named ``<motion>_p<first>_t<second>.csv`` (the simulated dataset; the
paper's code names them the same way). "theta = 70" means the two centres whose
*second* value is 70: (15, 70) and (60, 70). A client holds one or more
*pieces*: a file, or one of the k contiguous parts of a file (``Trajectory.cut``,
parts named ``<file stem>_<i>``, i from 1).

Pools:

- ``all`` (18 clients): at the two theta = 70 centres, each random trajectory cut
  in 2 and each spiral in 3 (10 clients); the other four centres' random and
  spiral trajectories whole (8 clients).
- ``o70`` (10): the theta = 70 clients of ``all``. ``n70`` (8): the others.
- ``scal4``, ``scal6``, ``scal9``: the 18 pieces of ``all``, in the order above,
  split into 4, 6 or 9 contiguous groups (numpy.array_split): clients that hold
  several trajectories (the paper's scalability test, 3 clients per round).
- ``right``: the same as ``n70``+``o70`` without cutting (12 whole random and
  spiral trajectories) - point it at the right arm's dataset.
- ``task-square`` (Table I, first task): every workspace's circle a client; test
  on every square. ``task-spot`` (second task): circles and squares as clients;
  test on every random trajectory.
- ``files`` (any recordings, e.g. real robots): the folder holds ``train/`` and
  ``test/``; every trajectory file of ``train/`` is a client (in name order), the
  files of ``test/`` are the replicated test set. File names are free.
- ``robots`` (your own fleet): the folder holds one subfolder per robot and
  optionally ``test/``. Each robot subfolder is a client named after it (clients in
  name order) holding all its trajectory files, whole (any number, any names, either
  layout ``load_trajectory`` reads; names must differ before their first '.'); the
  files of ``test/`` are the replicated test set (without ``test/``, give test files
  to the run). Robot names: letters, digits, '.', '_', '-' (they go into metrics.csv).
  A robot subfolder is exactly what a deployed robot's SuperNode gets as ``data-dir``.

Test set (``all``, ``o70``, ``n70``, ``scal*``, ``right``): the square and circle
trajectories at the theta = 70 centres, replicated on every client.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ifl_hybrid.config.federation import POOL_NAMES
from ifl_hybrid.errors import ConfigError, DataFormatError

THETA70 = 70
FILE_RE = re.compile(r"^(?P<motion>random|spiral|square|circle)"
                     r"_p(?P<first>-?\d+(?:\.\d+)?)_t(?P<second>-?\d+(?:\.\d+)?)$")
ROBOT_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._-]*$")
FLEET_TEST = "test"
"""The subfolder of a fleet folder (pool ``robots``) that holds the replicated test files."""
FLEET_HINT = ("for your own recordings use --pool robots (one subfolder per robot, see README "
              "'Federate your own recordings')")


@dataclass(frozen=True)
class Piece:
    """A file, or part ``index`` (0-based) of ``parts`` contiguous parts of it."""

    path: Path
    parts: int = 1
    index: int = 0

    @property
    def name(self) -> str:
        """The piece's client name: the file stem, with ``_<i>`` when the file is cut."""
        stem = self.path.name.split(".")[0]
        return stem if self.parts == 1 else f"{stem}_{self.index + 1}"


@dataclass(frozen=True)
class ClientSpec:
    """One client of a pool: a name and the pieces of data it holds."""

    name: str
    pieces: tuple[Piece, ...]


@dataclass(frozen=True)
class Pool:
    """A named pool of clients and the test files replicated on every client."""

    name: str
    clients: tuple[ClientSpec, ...]
    test_files: tuple[Path, ...]

    def __len__(self) -> int:
        return len(self.clients)


def index_dataset(folder: str | Path) -> dict[tuple[str, float, float], Path]:
    """(motion, first, second) -> file for every trajectory file named as the paper names them."""
    root = Path(folder)
    if not root.is_dir():
        raise DataFormatError(f"{root}: dataset folder not found")
    out = {}
    for f in sorted(root.iterdir()):
        m = FILE_RE.match(f.name.split(".")[0]) if f.suffix == ".csv" else None
        if m:
            out[(m["motion"], float(m["first"]), float(m["second"]))] = f
    if not out:
        raise DataFormatError(f"{root}: no files named <motion>_p<first>_t<second>.csv as the paper's pools "
                              f"need (the simulated dataset); {FLEET_HINT}")
    return out


def _require(index: dict[tuple[str, float, float], Path], motion: str, first: float, second: float,
             folder: Path) -> Path:
    key = (motion, first, second)
    if key not in index:
        raise DataFormatError(f"{folder}: missing {motion}_p{first:g}_t{second:g}.csv needed by the pool")
    return index[key]


def _centres(index: dict[tuple[str, float, float], Path]) -> list[tuple[float, float]]:
    seen: list[tuple[float, float]] = []
    for _, a, b in index:
        if (a, b) not in seen:
            seen.append((a, b))
    from ifl_hybrid.sim.workspaces import PAPER_CENTRES

    order = {tuple(map(float, c)): i for i, c in enumerate(PAPER_CENTRES)}
    return sorted(seen, key=lambda c: (order.get(c, len(order)), c))


def _single(pieces: list[Piece]) -> tuple[ClientSpec, ...]:
    return tuple(ClientSpec(p.name, (p,)) for p in pieces)


def build_pool(name: str, folder: str | Path) -> Pool:
    """The named pool over a dataset folder (a fleet folder for ``robots``); raises before anything
    starts if files are missing. A paper pool on a folder without the paper's file names points
    to pool ``robots``."""
    if name not in POOL_NAMES:
        raise ConfigError(f"unknown pool {name!r}; pools: {', '.join(POOL_NAMES)}")
    root = Path(folder)
    if name == "files":
        return files_pool(root)
    if name == "robots":
        return robots_pool(root)
    index = index_dataset(root)
    centres = _centres(index)
    on70 = [c for c in centres if c[1] == THETA70]
    off70 = [c for c in centres if c[1] != THETA70]
    if not on70:
        raise DataFormatError(f"{root}: no workspace with second value 70 (theta = 70)")
    test70 = tuple(_require(index, m, *c, root) for c in on70 for m in ("square", "circle"))
    cut = [Piece(_require(index, "random", *c, root), 2, i) for c in on70 for i in range(2)]
    cut += [Piece(_require(index, "spiral", *c, root), 3, i) for c in on70 for i in range(3)]
    # keep the paper's order: per centre, random parts then spiral parts
    o70 = sorted(cut, key=lambda p: (on70.index(_centre_of(p.path)), p.path.name.startswith("spiral"), p.index))
    n70 = [Piece(_require(index, m, *c, root)) for c in off70 for m in ("random", "spiral")]
    if name == "o70":
        return Pool(name, _single(o70), test70)
    if name == "n70":
        return Pool(name, _single(n70), test70)
    if name == "all":
        return Pool(name, _single(o70 + n70), test70)
    if name.startswith("scal"):
        k = int(name[4:])
        groups = np.array_split(np.arange(len(o70 + n70)), k)
        pieces = o70 + n70
        return Pool(name, tuple(ClientSpec(f"client{i + 1}", tuple(pieces[j] for j in g))
                                for i, g in enumerate(groups)), test70)
    if name == "right":
        whole = [Piece(_require(index, m, *c, root)) for c in centres for m in ("random", "spiral")]
        return Pool(name, _single(whole), test70)
    if name == "task-square":
        return Pool(name, _single([Piece(_require(index, "circle", *c, root)) for c in centres]),
                    tuple(_require(index, "square", *c, root) for c in centres))
    # task-spot
    train = [Piece(_require(index, m, *c, root)) for c in centres for m in ("circle", "square")]
    return Pool(name, _single(train), tuple(_require(index, "random", *c, root) for c in centres))


def files_pool(root: Path) -> Pool:
    """Pool ``files``: every trajectory file of ROOT/train a client, ROOT/test the test set."""
    from ifl_hybrid.data import expand_paths

    for sub in ("train", "test"):
        if not (root / sub).is_dir():
            raise DataFormatError(f"{root}: pool 'files' needs the folders {root / 'train'} and {root / 'test'}")
    train, test = expand_paths([root / "train"]), expand_paths([root / "test"])
    return Pool("files", _single([Piece(f) for f in sorted(train)]), tuple(sorted(test)))


def robots_pool(root: Path) -> Pool:
    """Pool ``robots``: one client per robot subfolder of ROOT (name order), ROOT/test the test set.

    Raises DataFormatError naming the folder: ROOT missing, no robot subfolders, a trajectory
    file at the top of ROOT, a robot subfolder without trajectory files or with a bad name,
    two files of one robot with the same trajectory name, an empty ROOT/test.
    """
    from ifl_hybrid.data import TRAJECTORY_SUFFIXES, expand_paths

    if not root.is_dir():
        raise DataFormatError(f"{root}: fleet folder not found (pool 'robots' needs one subfolder per robot)")
    entries = sorted(p for p in root.iterdir() if not p.name.startswith("."))
    loose = [p for p in entries if p.is_file() and p.suffix in TRAJECTORY_SUFFIXES]
    if loose:
        raise DataFormatError(f"{loose[0]}: a trajectory file at the top of the fleet folder belongs to no robot; "
                              f"pool 'robots' needs one subfolder per robot (move it into its robot's folder, "
                              f"or into {root / FLEET_TEST} for the test set)")
    robots = [p for p in entries if p.is_dir() and p.name != FLEET_TEST]
    if not robots:
        raise DataFormatError(f"{root}: no robot subfolders; pool 'robots' needs one subfolder per robot holding "
                              f"its trajectory files (and optionally {FLEET_TEST}/ with the test files)")
    clients = []
    for folder in robots:
        if not ROBOT_NAME_RE.match(folder.name):
            raise DataFormatError(f"{folder}: robot name {folder.name!r} may hold only letters, digits, '.', '_' "
                                  f"and '-' (it is the client's name in metrics.csv)")
        try:
            files = expand_paths([folder])
        except DataFormatError as exc:
            raise DataFormatError(f"{folder}: robot {folder.name!r} holds no trajectory files "
                                  f"({', '.join(TRAJECTORY_SUFFIXES)})") from exc
        pieces = tuple(Piece(f) for f in files)
        seen: dict[str, Path] = {}
        for p in pieces:
            if p.name in seen:
                raise DataFormatError(f"{folder}: {seen[p.name].name} and {p.path.name} both give the trajectory "
                                      f"name {p.name!r} (a robot's file names must differ before their first '.')")
            seen[p.name] = p.path
        clients.append(ClientSpec(folder.name, pieces))
    test = root / FLEET_TEST
    try:
        tests = tuple(expand_paths([test])) if test.is_dir() else ()
    except DataFormatError as exc:
        raise DataFormatError(f"{test}: the fleet's test folder holds no trajectory files "
                              f"({', '.join(TRAJECTORY_SUFFIXES)}); fill it or remove it and give test files") from exc
    return Pool("robots", tuple(clients), tests)


def _centre_of(path: Path) -> tuple[float, float]:
    m = FILE_RE.match(path.name.split(".")[0])
    assert m is not None
    return float(m["first"]), float(m["second"])
