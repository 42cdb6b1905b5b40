"""The flags of the run config's tables, shared by ``train`` and ``federate``: each maps onto one key
of ``[robot]``, ``[data]``, ``[prior]``, ``[model]`` or ``[train]`` (``config.FLAT_KEYS``), over a
``--config FILE.toml`` (flags win over the file, the file over the defaults)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ifl_hybrid.cli.robot_flags import add_robot_flags, robot_flags
from ifl_hybrid.config import FLAG_TABLES, FLAT_KEYS, TABLES, RunConfig, load_config_file, merge, nest
from ifl_hybrid.settings import add_setting_flags

TABLE_FLAGS = tuple(k for k, (table, _) in FLAT_KEYS.items() if table in FLAG_TABLES and table != "robot")
"""The flags of the data, prior, model and train tables (their names are the flat keys; the robot's:
``robot_flags``)."""


def add_config_flags(p: argparse.ArgumentParser, epochs_flag: str = "--epochs", *, federated: bool = False,
                     defaults: dict[str, dict[str, Any]] | None = None) -> None:
    """``--config`` and a flag for every setting of the data, prior, model, train and robot tables that
    declares one (``settings.setting``), each with its help and the default this command's run starts from
    (``RunConfig.from_mapping({}, federated=..., defaults=...)``: the tables' own, ``RUN_DEFAULTS``, the
    command's); ``epochs_flag``: ``--epochs`` (train) or ``--local-epochs`` (federate)."""
    p.add_argument("--config", help="TOML file with the run's tables ([data], [prior], [model], [train], ...); "
                   "flags override it")
    start = RunConfig.from_mapping({}, "defaults", federated=federated, defaults=defaults)
    for table in FLAG_TABLES:
        if table != "robot":
            add_setting_flags(p, table, TABLES[table], getattr(start, table), {"epochs": epochs_flag})
    add_robot_flags(p)
    p.add_argument("--prior-no-accel", action="store_true", help=argparse.SUPPRESS)


def table_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The given table flags as flat keys (``--prior-no-accel``: the old spelling of ``--prior nominal-no-accel``)."""
    out = {k: getattr(args, k) for k in TABLE_FLAGS if getattr(args, k, None) is not None}
    if getattr(args, "prior_no_accel", False):
        print("warning: --prior-no-accel is deprecated: use --prior nominal-no-accel", file=sys.stderr)
        if out.setdefault("prior", "nominal-no-accel") != "nominal-no-accel":
            from ifl_hybrid.errors import ConfigError

            raise ConfigError(f"--prior-no-accel contradicts --prior {out['prior']}")
    return out | robot_flags(args)


def config_from_flags(args: argparse.Namespace, *, federated: bool, defaults: dict[str, dict[str, Any]] | None = None,
                      extra: dict[str, Any] | None = None) -> RunConfig:
    """The run config of ``--config`` (if given) overridden by the flags (and ``extra`` flat keys)."""
    base = nest(load_config_file(args.config), args.config) if getattr(args, "config", None) else {}
    flags = nest(table_flags(args) | (extra or {}), "flags", legacy="accept")
    return RunConfig.from_mapping(merge(base, flags), args.config or "flags", federated=federated,
                                  defaults=defaults, legacy="refuse")
