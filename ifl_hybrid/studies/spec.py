"""A study: one folder per paper table or extension, described by ``STUDY/study.toml``.

The file (keys with dashes, as everywhere)::

    title = "Table II: spatial-aware experiments"
    [dataset]                  # kind = "sim" (arm, seed, plant; generated with the study's profile)
    kind = "sim"               # or kind = "files": path (relative to the study folder), test = [names],
    arm = "left"               #    file-rate (Hz, when the files hold no time column), arm
    seed = 0
    plant = "default"          # sim only: the plant variant (ifl_hybrid.sim.variants.PLANTS)
    [defaults]                 # every run: run-config keys (short names as the flags', dotted keys
                               # such as "prior.kind", or tables [defaults.prior]), plus central-epochs
    clients-per-round = 4
    [profiles.quick]           # per profile: seeds, any run key; any other name too, e.g.
                               # [profiles.long] with data-profile = "quick" (the simulated dataset)
    seeds = 5
    rounds = 30
    [matrix]                   # variants = the product of the lists; name from the pattern
    name = "{pool}/{method}/{model}"
    pool = ["all", "o70", "n70"]
    method = ["centralised", "fedavg", "fedprox", "fedcubenq"]
    model = ["brnn", "hybrid"]
    [[variants]]               # and/or an explicit list: name, method, any run key
    [paper]                    # the paper's figures: "all/fedavg/brnn" = { mae = 0.528, r2 = 0.986 }
    [[anova]]                  # one-way ANOVA between two variants' per-seed MAE ("{model}" expands)
    [[claims]]                 # kind less | close | stable, see report.py
    [profiles.sweep.matrix]    # a profile's own matrix, variants, paper, anova or claims replace the
                               # study's for that profile (e.g. a mu sweep, or other variant names)

A variant's settings are, in increasing precedence: ``[defaults]``, the profile, the
variant's own keys. ``method`` is ``centralised`` (one silo holding every client's data
of the pool), a federated strategy (``fedavg``, ``fedprox``, ``fedcube``, ``fedcubenq``)
or ``tracking`` (``models``: the variants whose models drive the tracking loop).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ifl_hybrid.config.federation import STRATEGIES
from ifl_hybrid.errors import ConfigError

if TYPE_CHECKING:
    from ifl_hybrid.config import RunConfig

PROFILES = ("quick", "paper")
"""The profiles every study has; a study may define more (``data-profile`` names their dataset)."""
METHODS = ("centralised", *STRATEGIES, "tracking")
STUDY_FILE = "study.toml"
PROFILE_TABLES = ("matrix", "variants", "paper", "anova", "claims")
"""Tables a profile may hold as its own (``[profiles.X.matrix]``, ``[[profiles.X.anova]]``, ...): they replace
the study's for that profile (a profile that runs other variants, such as a parameter sweep)."""
STUDY_KEYS = {"central_epochs", "method", "models", "motion", "workspace", "duration", "name"}
"""Keys a variant may hold besides the run config's (``config.nest``: short names, dotted keys, tables)."""


def study_config(settings: dict[str, Any], where: str) -> RunConfig:
    """A variant's run settings (its short keys, dotted keys or tables) as a federated RunConfig."""
    from ifl_hybrid.config import RunConfig

    return RunConfig.from_mapping(settings, where, federated=True, legacy="accept")


@dataclass(frozen=True)
class Variant:
    """One configuration of a study, run once per seed. ``settings``: keys with underscores."""

    name: str
    method: str
    settings: dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def config(self) -> RunConfig:
        """The run config the variant's settings build (short keys, dotted keys or tables, over the run
        defaults): what its runs train, so what its results are labelled with."""
        return study_config({k: v for k, v in self.settings.items() if k not in STUDY_KEYS},
                            f"variant {self.name!r}")

    @property
    def model(self) -> str:
        """The variant's model kind, as its run config builds it (``model``, ``model.kind`` or ``[model]``)."""
        return self.config.model.kind

    @property
    def pool(self) -> str:
        """The variant's client pool, as its run config builds it (``pool``, ``federation.pool``, ...)."""
        fed = self.config.federation
        assert fed is not None
        return fed.pool

    @property
    def federated(self) -> bool:
        """Whether the variant's method is a federated strategy."""
        return self.method in STRATEGIES


@dataclass(frozen=True)
class Study:
    """A study resolved for one profile."""

    folder: Path
    title: str
    profile: str
    seeds: int
    data_profile: str
    dataset: dict[str, Any]
    variants: tuple[Variant, ...]
    paper: dict[str, dict[str, float]]
    anova: tuple[dict[str, str], ...]
    claims: tuple[dict[str, Any], ...]
    raw: dict[str, Any]

    @property
    def name(self) -> str:
        """The study's name: its folder's."""
        return self.folder.name

    @property
    def results(self) -> Path:
        """STUDY/results/PROFILE: the committed report, tables, plots and per-run summaries."""
        return self.folder / "results" / self.profile

    def run_dir(self, variant: Variant, seed: int) -> Path:
        """The run folder of ``variant`` with ``seed``."""
        return self.results / "runs" / variant.name / f"seed{seed}"

    def variant(self, name: str) -> Variant:
        """The variant called ``name`` (ConfigError when there is none)."""
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(f"{self.folder / STUDY_FILE}: no variant {name!r}; variants: "
                          f"{', '.join(v.name for v in self.variants)}")


def _keys(d: dict[str, Any]) -> dict[str, Any]:
    return {str(k).replace("-", "_"): v for k, v in d.items()}


def _expand(pattern: str, values: dict[str, Any]) -> str:
    try:
        return pattern.format(**values)
    except KeyError as exc:
        raise ConfigError(f"name pattern {pattern!r} uses {exc} which the variant does not set") from None


def _profile_table(profiles: dict[str, Any], name: str, path: Path, chain: tuple[str, ...] = ()) -> dict[str, Any]:
    """``[profiles.NAME]`` with what it ``extends``: ``extends = "P"`` starts from profile P's table (its
    own ``extends`` too) and the profile's keys replace P's, sub-tables (``matrix``, ``anova``, ...) whole."""
    if name not in profiles:
        where = f" (extended by {chain[-1]!r})" if chain else ""
        raise ConfigError(f"unknown profile {name!r}{where}; {path} has: {', '.join(profiles) or 'none'}")
    if name in chain:
        raise ConfigError(f"{path}: profiles extend each other in a loop: {' -> '.join((*chain, name))}")
    table = dict(profiles[name])
    parent = table.pop("extends", None)
    if parent is None:
        return table
    return _profile_table(profiles, str(parent), path, (*chain, name)) | table


def load_study(folder: str | Path, profile: str = "quick", seeds: int | None = None) -> Study:
    """Read STUDY/study.toml and resolve its variants for ``profile``; errors name the file and key."""
    root = Path(folder)
    path = root / STUDY_FILE
    if not path.is_file():
        raise ConfigError(f"{root}: not a study folder (no {STUDY_FILE})")
    from ifl_hybrid.config import read_toml

    raw = read_toml(path)
    prof = _keys(_profile_table(raw.get("profiles", {}), profile, path))
    data_profile = str(prof.pop("data_profile", profile))
    if data_profile not in PROFILES:
        raise ConfigError(f"{path}: [profiles.{profile}] data-profile must be one of {', '.join(PROFILES)}, "
                          f"got {data_profile!r}")
    n_seeds = int(seeds if seeds is not None else prof.pop("seeds", 1))
    prof.pop("seeds", None)
    if n_seeds < 1:
        raise ConfigError(f"{path}: seeds must be >= 1, got {n_seeds}")
    raw = dict(raw) | {k: prof.pop(k) for k in PROFILE_TABLES if k in prof}
    base = _keys(raw.get("defaults", {})) | prof
    variants: list[Variant] = []
    matrix = dict(raw.get("matrix", {}))
    if matrix:
        pattern = str(matrix.pop("name", "/".join("{" + k + "}" for k in matrix)))
        axes = {str(k).replace("-", "_"): (v if isinstance(v, list) else [v]) for k, v in matrix.items()}
        for combo in itertools.product(*axes.values()):
            values = dict(zip(axes, combo, strict=True))
            variants.append(_variant(path, _expand(pattern, values), base | values))
    for i, v in enumerate(raw.get("variants", [])):
        v = _keys(v)
        if "name" not in v:
            raise ConfigError(f"{path}: [[variants]] entry {i + 1} has no name")
        variants.append(_variant(path, str(v["name"]), base | v))
    if not variants:
        raise ConfigError(f"{path}: no variants ([matrix] or [[variants]])")
    names = [v.name for v in variants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{path}: variant names repeat: {', '.join(dup)}")
    for v in variants:
        for ref in v.settings.get("models", []):
            if ref not in names:
                raise ConfigError(f"{path}: variant {v.name!r} tracks model {ref!r}, which is not a variant")
    dataset = _keys(raw.get("dataset", {"kind": "sim"}))
    if dataset.get("kind", "sim") not in ("sim", "files"):
        raise ConfigError(f"{path}: [dataset] kind must be sim or files, got {dataset.get('kind')!r}")
    if "plant" in dataset:
        from ifl_hybrid.sim.variants import PLANTS

        if dataset.get("kind", "sim") != "sim" or dataset["plant"] not in PLANTS:
            raise ConfigError(f"{path}: [dataset] plant must be one of {', '.join(PLANTS)} (kind = \"sim\" only), "
                              f"got {dataset['plant']!r}")
    paper = {str(k): dict(v) for k, v in raw.get("paper", {}).items()}
    return Study(root, str(raw.get("title", root.name)), profile, n_seeds, data_profile, dataset, tuple(variants),
                 paper, tuple(dict(a) for a in raw.get("anova", [])), tuple(dict(c) for c in raw.get("claims", [])),
                 raw)


def _variant(path: Path, name: str, settings: dict[str, Any]) -> Variant:
    from ifl_hybrid.config import nest

    method = str(settings.pop("method", "fedavg"))
    if method not in METHODS:
        raise ConfigError(f"{path}: variant {name!r}: unknown method {method!r}; methods: {', '.join(METHODS)}")
    settings.pop("name", None)
    nest({k: v for k, v in settings.items() if k not in STUDY_KEYS}, f"{path}: variant {name!r}", legacy="accept")
    if method in STRATEGIES:
        settings["strategy"] = method
    return Variant(name, method, settings)
