"""As-built Baxter URDFs: the nominal URDF with perturbed arm inertias (the simulated plant).

A real arm differs from its URDF: castings, cabling, re-assembly after repairs and
ageing change masses, centres of mass and inertias. The simulator's link dynamics
come from ``urdf/baxter_asbuilt_<side>.urdf``, made ONCE and deterministically by
:func:`make_asbuilt_urdf` from the nominal example-robot-data URDF with yourdfpy:
every link of that arm's chain (from ``<side>_upper_shoulder`` to the gripper)
with a mass of at least 0.05 kg gets

- mass scaled by 1 + u, u ~ U(-0.12, 0.12);
- centre of mass moved by a random direction times U(0.01, 0.02) m (link frame);
- principal moments scaled by 1 + U(-0.2, 0.2) each and principal axes turned by
  up to 5 deg, then repaired to satisfy the triangle inequality (each moment
  <= 0.98 x the sum of the other two), so the tensor stays positive definite and
  physically realisable.

The seeds are fixed (``ASBUILT_SEEDS``) and differ between the arms, so the left
and right arms differ as two real arms would. The other arm's links and the body
are left nominal. ``asbuilt_urdf_path(side)`` finds the committed file in the
repository's ``urdf/`` folder; when the package is installed without it, the
same file is generated into a user cache folder.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ifl_hybrid.atomic_io import atomic_path
from ifl_hybrid.errors import ConfigError, MissingDependencyError
from ifl_hybrid.robot import load_arm
from ifl_hybrid.sim.workspaces import check_side

ASBUILT_SEEDS = {"left": 20231, "right": 20232}
"""Seeds of the perturbations (fixed: the as-built arms are part of the task, not of a run)."""
MASS_REL = 0.12
COM_SHIFT_M = (0.01, 0.02)
INERTIA_REL = 0.20
AXIS_TURN_DEG = 5.0
MIN_MASS_KG = 0.05
REPO_URDF_DIR = Path(__file__).resolve().parents[2] / "urdf"


def arm_links(urdf, side: str) -> list[str]:  # a yourdfpy.URDF
    """Links downstream of ``<side>_s0`` (the arm's chain and everything fixed to it), in tree order."""
    return chain_links(urdf, f"{side}_s0")


def chain_links(urdf, first_joint: str) -> list[str]:  # a yourdfpy.URDF
    """Links downstream of the joint ``first_joint`` (its child and everything below it), in tree order."""
    children: dict[str, list[str]] = {}
    for j in urdf.robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    first = next(j.child for j in urdf.robot.joints if j.name == first_joint)
    out, stack = [], [first]
    while stack:
        link = stack.pop(0)
        out.append(link)
        stack = children.get(link, []) + stack
    return out


def _rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    ang = np.radians(rng.uniform(0, max_deg))
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(ang) * Kx + (1 - np.cos(ang)) * Kx @ Kx


def perturb_inertia(inertia: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A perturbed, physically valid copy of a 3x3 inertia tensor (kg m^2)."""
    lam, R = np.linalg.eigh(0.5 * (inertia + inertia.T))
    lam = np.maximum(lam, 1e-9) * (1 + rng.uniform(-INERTIA_REL, INERTIA_REL, size=3))
    for _ in range(3):  # triangle inequality with a 2 % margin
        for i in range(3):
            others = lam.sum() - lam[i]
            lam[i] = min(lam[i], 0.98 * others)
    R = _rotation(rng, AXIS_TURN_DEG) @ R
    return R @ np.diag(lam) @ R.T


def is_valid_inertia(inertia: np.ndarray, tol: float = 1e-12) -> bool:
    """Symmetric, positive definite and satisfying the triangle inequality."""
    inertia = np.asarray(inertia, dtype=float)
    if not np.allclose(inertia, inertia.T, atol=1e-12):
        return False
    lam = np.linalg.eigvalsh(inertia)
    return bool(lam.min() > 0 and all(lam[i] <= lam.sum() - lam[i] + tol for i in range(3)))


def make_asbuilt_urdf(side: str, out: str | os.PathLike[str], seed: int | None = None) -> dict[str, object]:
    """Write the as-built URDF of one arm to ``out``; returns what was changed (per link).

    Deterministic for a given side and seed (default ``ASBUILT_SEEDS[side]``).
    """
    check_side(side)
    nominal = load_arm("baxter", side=side).urdf_path
    used = ASBUILT_SEEDS[side] if seed is None else seed
    return {"side": side, **perturb_urdf(nominal, f"{side}_s0", out, used)}


def perturb_urdf(nominal: str | os.PathLike[str], first_joint: str, out: str | os.PathLike[str],
                 seed: int) -> dict[str, object]:
    """Write to ``out`` a copy of the URDF ``nominal`` whose links below ``first_joint`` (of at least
    MIN_MASS_KG) have perturbed masses, centres of mass and inertias (module docstring); returns the
    seed, the source and the change per link. Deterministic for a given URDF and seed."""
    try:
        import yourdfpy
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise MissingDependencyError("the as-built URDFs need yourdfpy (pip install yourdfpy)") from exc
    urdf = yourdfpy.URDF.load(str(nominal), build_scene_graph=False, load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    rng = np.random.default_rng(seed)
    changes: dict[str, object] = {}
    for name in chain_links(urdf, first_joint):
        inertial = urdf.link_map[name].inertial
        if inertial is None or inertial.mass < MIN_MASS_KG:
            continue
        m0, c0, I0 = float(inertial.mass), inertial.origin[:3, 3].copy(), inertial.inertia.copy()
        m = m0 * (1 + rng.uniform(-MASS_REL, MASS_REL))
        d = rng.normal(size=3)
        shift = d / np.linalg.norm(d) * rng.uniform(*COM_SHIFT_M)
        I1 = perturb_inertia(I0, rng)
        inertial.mass = m
        inertial.origin = inertial.origin.copy()
        inertial.origin[:3, 3] = c0 + shift
        inertial.inertia = I1
        changes[name] = {"mass_kg": [m0, m], "com_shift_m": shift.tolist(),
                         "inertia_rel_change": float(np.linalg.norm(I1 - I0) / np.linalg.norm(I0))}
    with atomic_path(out) as tmp:
        urdf.write_xml_file(str(tmp))
        # yourdfpy writes the mesh references as the absolute paths it resolved them to; put the
        # example-robot-data URDFs' package:// form back so the file is the same on every machine (the
        # path as found and as resolved: a virtualenv reached through a symbolic link gives two spellings).
        text = tmp.read_text()
        for robots_dir in {os.path.abspath(Path(nominal).parents[2]), str(Path(nominal).resolve().parents[2])}:
            text = text.replace(f'filename="{robots_dir}/', 'filename="package://example-robot-data/robots/')
        tmp.write_text(text)
    return {"seed": seed, "source": str(nominal), "links": changes}


def sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def cache_dir() -> Path:
    """The user cache folder of generated URDFs."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ifl_hybrid" / "urdf"


def asbuilt_urdf_path(side: str) -> Path:
    """The as-built URDF of one arm: the repository's ``urdf/`` copy, else a cached generated one."""
    check_side(side)
    name = f"baxter_asbuilt_{side}.urdf"
    repo = REPO_URDF_DIR / name
    if repo.is_file():
        return repo
    cached = cache_dir() / name
    if not cached.is_file():
        try:
            make_asbuilt_urdf(side, cached)
        except OSError as exc:
            raise ConfigError(f"cannot write the as-built URDF cache {cached}: {exc}") from exc
    return cached
