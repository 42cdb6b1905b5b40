"""One nested run config that travels whole: ``robot``, ``data``, ``prior``, ``model``, ``train``,
and for federated runs ``federation``.

The same tables everywhere: a TOML file (``[model]``, ``[prior]``, ...), ``study.toml``, Flower's
run config (``[tool.flwr.app.config.model]``, or dotted keys ``model.kind = "hybrid"``), the
flags (each maps onto one key, ``FLAT_KEYS``), what a client receives in its task (the sub-configs
as dicts, rebuilt and validated on arrival) and what a checkpoint or run folder records.

``RunConfig.from_mapping(d)`` reads nested tables, dotted keys and the old flat keys of the
first releases (``local-epochs = 5``, ``rate = 100``), the latter with a deprecation warning
that names the table to move them to. Every key is checked: an unknown one is a ConfigError
naming the source and the table.
"""

from __future__ import annotations

import os
import tomllib
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ifl_hybrid.config.federation import RUN_SETTINGS, FederationConfig
from ifl_hybrid.data.windows import DataConfig
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.models.hybrid import ModelConfig
from ifl_hybrid.prior.choice import PriorConfig
from ifl_hybrid.robot import RobotSpec
from ifl_hybrid.settings import flat_key, setting_of, shown_value
from ifl_hybrid.training import TrainConfig

TABLES: dict[str, type[Any]] = {"robot": RobotSpec, "data": DataConfig, "prior": PriorConfig, "model": ModelConfig,
          "train": TrainConfig, "federation": FederationConfig}

FLAG_TABLES = ("robot", "data", "prior", "model", "train")
"""The tables whose settings are flags of ``train`` and ``federate`` alike (config_flags.py)."""


FLAT_KEYS: dict[str, tuple[str, str]] = {
    **{k: (table, f.name) for table in FLAG_TABLES for f in fields(TABLES[table]) if (k := flat_key(f))},
    "local_epochs": ("train", "epochs"),
    **{f.name: ("federation", f.name) for f in fields(FederationConfig)},
}
"""Flat key (a flag's name, the first releases' config keys) -> (table, key)."""

RUN_DEFAULTS: dict[str, dict[str, Any]] = {
    "prior": {"kind": "identified-rbd", "weighting": 2, "ridge_cv": True, "guard": True, "huber_passes": 3},
    "model": {"kind": "hybrid", "linear_stage": True, "stage_angles": "none", "stage_huber_passes": 3,
              "history_gain": 10.0}}
"""The validated choices every run starts from (``train``, ``federate``, study.toml, ``flwr run .``), where
they differ from the tables' own defaults (which stay the plainest form for library use): the
identified rigid-body prior (two passes of per-joint 1/RMS weighting, its ridge by leave-one-file-out
CV, the per-joint guard, three passes of Huber reweighting) and the hybrid with its linear stage (no
angle features: the prior and the network carry the configuration dependence; three passes of Huber
reweighting).
Chosen on the real recordings' training files (docs/learning.md, docs/prior.md, studies/residual_design)."""
DEFAULT_FIT_OPTIONS: dict[str, Any] = PriorConfig(**RUN_DEFAULTS["prior"]).fit_options
"""How the default prior is identified (weighting, ridge by CV, guard, Huber passes): also what ``ifl-hybrid baseline
--fit-on`` fits its identified priors with."""
FEDERATED_DEFAULTS: dict[str, dict[str, Any]] = {
    "train": {"epochs": 10, "threads": 2, "device": "cpu"}, "federation": {}}
"""Where a federated run's defaults differ further: 10 local epochs a round, 2 threads, CPU."""


TRAIN_DEFAULTS: dict[str, dict[str, Any]] = {
    "data": {"validation": "files"}, "model": {"ensemble": 3},
    "train": {"epochs": 100, "patience": 20, "threads": os.cpu_count() or 1}}
"""``ifl-hybrid train``'s defaults beyond ``config.RUN_DEFAULTS``: validation on held-out whole files (blocks
with fewer than 3 files), an ensemble of 3 networks (seeds seed .. seed + 2, each stopped on its own
validation files, averaged: chosen on the same CV folds), at most 100 epochs, stopped 20 epochs after the
best validation MAE (the best epoch kept; 20, not 10: chosen on the real sets' leave-files-out CV folds,
studies/residual_design), every core. (A federated client trains a fixed number of local epochs a round;
its validation blocks only report.)"""


class ConfigKeyDeprecated(FutureWarning):
    """A config uses an old flat key; it still works, in the table the message names."""


def _name(key: str) -> str:
    return key.replace("_", "-")


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Nested dicts merged table by table (``over`` wins)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for k, v in over.items():
        out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def nest(d: dict[str, Any], where: str = "config", legacy: str = "warn") -> dict[str, dict[str, Any]]:
    """Any accepted form -> ``{table: {key: value}}`` (keys with underscores).

    ``legacy``: ``warn`` (old flat keys read with a ConfigKeyDeprecated warning), ``accept`` (flags
    and study.toml variant keys, whose flat names are their documented form) or ``refuse``.
    """
    out: dict[str, dict[str, Any]] = {}

    def put(table: str, key: str, value: Any, shown: str) -> None:
        known = {f.name for f in fields(TABLES[table])}
        if key not in known:
            raise ConfigError(f"{where}: unknown key {shown!r} in [{table}]; keys: "
                              f"{', '.join(_name(k) for k in sorted(known))}")
        out.setdefault(table, {})[key] = value

    for raw_key, value in d.items():
        key = str(raw_key).replace("-", "_")
        if "." in key:
            table, _, sub = key.partition(".")
            if table not in TABLES:
                raise ConfigError(f"{where}: unknown table {table!r} in key {raw_key!r}; tables: {', '.join(TABLES)}")
            put(table, sub, value, str(raw_key))
        elif key in TABLES and isinstance(value, dict):
            for k, v in value.items():
                put(key, str(k).replace("-", "_"), v, f"{key}.{k}")
        elif key in FLAT_KEYS:
            table, sub = FLAT_KEYS[key]
            if legacy == "refuse":
                raise ConfigError(f"{where}: flat key {raw_key!r}: write it as {table}.{_name(sub)}")
            if legacy == "warn":
                warnings.warn(f"{where}: the flat key {_name(key)!r} is deprecated; write it in the [{table}] "
                              f"table as {_name(sub)} (or {table}.{_name(sub)} = ...)", ConfigKeyDeprecated,
                              stacklevel=3)
            put(table, sub, value, str(raw_key))
        else:
            raise ConfigError(f"{where}: unknown key {raw_key!r}; tables: {', '.join(TABLES)} (e.g. [train] epochs "
                              f"= 10 or train.epochs = 10)")
    return out


def flatten(nested: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``{table: {key: v}}`` -> ``{"table.key": v}`` (Flower's run-config form)."""
    return {f"{t}.{_name(k)}": v for t, sub in nested.items() if sub for k, v in sub.items()}


def _build(table: str, d: dict[str, Any], where: str) -> Any:
    cls = TABLES[table]
    try:
        return cls.from_dict(d)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{where}: [{table}]: {exc}") from None


@dataclass(frozen=True)
class RunConfig:
    """A whole run: the arm, how data become windows, the prior, the network, local training, and
    (federated runs) the federation. ``train.seed`` is the run seed."""

    robot: RobotSpec = field(default_factory=RobotSpec)
    data: DataConfig = field(default_factory=DataConfig)
    prior: PriorConfig = field(default_factory=PriorConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    federation: FederationConfig | None = None

    def __post_init__(self) -> None:
        if self.model.kind == "brnn" and self.model.prior_feature:
            raise ConfigError("model.prior-feature needs the hybrid model")

    @property
    def fed(self) -> FederationConfig:
        """The federation table (ConfigError for a centralised config)."""
        if self.federation is None:
            raise ConfigError("this run config has no [federation] table")
        return self.federation

    @property
    def seed(self) -> int:
        """The run seed (``train.seed``)."""
        return int(self.train.seed)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict, the form config.json, checkpoints and tasks hold."""
        out = {t: getattr(self, t).to_dict() for t in TABLES if getattr(self, t) is not None}
        return out

    def weights_config(self) -> dict[str, Any]:
        """The settings that decide the weights (the federated state's fingerprint)."""
        d = self.to_dict()
        if "federation" in d:
            d["federation"] = {k: v for k, v in d["federation"].items() if k not in RUN_SETTINGS}
        return d

    def with_tables(self, **tables: dict[str, Any]) -> RunConfig:
        """A copy with some keys of some tables replaced (``cfg.with_tables(train={"epochs": 5})``)."""
        return RunConfig.from_mapping(merge(self.to_dict(), tables), "config", federated=self.federation is not None,
                                      legacy="refuse")

    @classmethod
    def from_mapping(cls, d: dict[str, Any], where: str = "config", *, federated: bool = False,
                     defaults: dict[str, dict[str, Any]] | None = None, legacy: str = "warn") -> RunConfig:
        """From nested tables, dotted keys or old flat keys (see ``nest``), over ``defaults``
        (and ``RUN_DEFAULTS``; for a federated run ``FEDERATED_DEFAULTS`` too)."""
        base = merge(merge(RUN_DEFAULTS, FEDERATED_DEFAULTS if federated else {}), defaults or {})
        tables = merge(base, nest(d, where, legacy))
        if not federated and "federation" in tables and tables["federation"]:
            raise ConfigError(f"{where}: a [federation] table, but this is not a federated run")
        built = {t: _build(t, tables.get(t, {}), where) for t in TABLES if t != "federation"}
        fed = _build("federation", tables.get("federation", {}), where) if federated else None
        if federated and built["model"].ensemble != 1:
            raise ConfigError(f"{where}: [model] ensemble = {built['model'].ensemble} in a federated run: a federation "
                              f"trains one network (model.ensemble = 1); an ensemble is centralised training's "
                              f"(ifl-hybrid train)")
        if federated and built["train"].prox_mu:
            raise ConfigError(f"{where}: [train] prox-mu = {built['train'].prox_mu:g} in a federated run: FedProx's mu "
                              f"is the federation's (federation.mu, --mu, with strategy fedprox); the server sets "
                              f"each client's from it")
        return cls(**built, federation=fed)


def settings_markdown() -> str:
    """docs/settings.md: every setting of the robot, data, prior, model, train and federation tables, from its
    declaration (``settings.setting``): key, flag, the tables' own default (library use), the default of ``train``
    and of ``federate`` / ``flwr run .`` (``RUN_DEFAULTS`` and the commands' own), and what it does."""
    plain = {t: TABLES[t]() for t in (*FLAG_TABLES, "federation")}
    train = RunConfig.from_mapping({}, "defaults", defaults=TRAIN_DEFAULTS)
    fed = RunConfig.from_mapping({}, "defaults", federated=True)
    lines = ["# Settings", "",
             "Generated from the tables' declarations (`ifl_hybrid.settings.setting`; regenerate with",
             "`python -m ifl_hybrid.config > docs/settings.md`, tests/test_config.py checks it). A key is written",
             "in a TOML table (`[model]` `hidden = 32`), as a dotted key (`model.hidden = 32`, study.toml and",
             "Flower's run config) or as the flag. *library*: the dataclass's own default (`ModelConfig()`);",
             "*train* / *federate*: what `ifl-hybrid train` and `ifl-hybrid federate` (and `flwr run .`) start",
             "from (`config.RUN_DEFAULTS` and the commands' own; `threads` of `train`: this machine's cores).", ""]
    for table in (*FLAG_TABLES, "federation"):
        lines += [f"## [{table}]", ""]
        if table == "federation":
            lines += ["Flags of `federate` only (its keys are also `flwr run .`'s run config); "
                      "`--cube-range paper|reference-code` sets `cube-low` and `cube-high` together.", ""]
        lines += ["| key | flag | library | train | federate | what |",
                  "|---|---|---|---|---|---|"]
        for f in fields(TABLES[table]):
            st = setting_of(f)
            if st is None:
                continue
            flags = " ".join(f"`{x}`" for x in (st.flag, st.negative) if x)
            if (table, f.name) == ("train", "epochs"):
                flags += " (`--local-epochs` in federate)"
            what = st.help + (f" ({', '.join(st.choices)})" if st.choices else "")
            vals = [shown_value(getattr(plain[table], f.name))] + [
                shown_value(getattr(getattr(c, table), f.name)) if getattr(c, table) is not None else "-"
                for c in (train, fed)]
            if (table, f.name) == ("train", "threads"):
                vals[1] = "all cores"  # TRAIN_DEFAULTS: os.cpu_count(), this machine's
            lines.append(f"| `{_name(f.name)}` | {flags or '-'} | " + " | ".join(f"`{v}`" for v in vals)
                         + f" | {what.replace('|', '/')} |")
        lines.append("")
    return "\n".join(lines)


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A TOML file's tables; ConfigError naming the file when it is not valid TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from exc


def load_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The keys of a TOML config file: its tables ([robot], [data], [prior], [model], [train],
    [federation]); a file of the first releases (flat keys, or a [federate] table of them) too."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such config file")
    data = read_toml(p)
    return dict(data.get("federate", data))
