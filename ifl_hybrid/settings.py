"""Each setting declared once: a config table's field carries its flag, help and choices.

A table of the run config (``[data]``, ``[prior]``, ``[model]``, ``[train]``, ``[robot]``) is a frozen
dataclass whose fields are declared with ``setting(default, help=..., flag=..., choices=...)``. That one
declaration is what the commands' flags (``config_flags.add_config_flags``: type, help, the default a run
really starts from), the flat keys the flags map onto (``config.FLAT_KEYS``), the settings table in
docs/settings.md (``config.settings_markdown``, checked by a test) and every reader of the tables
(TOML, dotted keys, study.toml, Flower's run config, the client's task, the checkpoint: they build the
dataclass, which checks itself) come from.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

SETTING = "ifl_hybrid.setting"
"""The key of a field's metadata that holds its ``Setting``."""


@dataclass(frozen=True)
class Setting:
    """What a config field says about itself.

    Attributes:
        help: one line for a user: what the setting does, with its unit.
        flag: the command-line flag (``--hidden``), or None when the setting has none (TOML only).
        negative: for a true/false setting, the flag that sets it false (``--no-spring``).
        choices: the allowed values, when a closed list.
        many: the flag takes one or more values (``--test-files A B``), for a tuple setting.
    """

    help: str
    flag: str | None = None
    negative: str | None = None
    choices: tuple[str, ...] | None = None
    many: bool = False


def setting(default: Any = dataclasses.MISSING, *, help: str, flag: str | None = None,
            negative: str | None = None, choices: tuple[str, ...] | None = None, many: bool = False) -> Any:
    """Declare a config field with its ``Setting``.

    Example: ``hidden: int = setting(64, help="GRU units per direction", flag="--hidden")``.
    """
    return dataclasses.field(default=default, metadata={SETTING: Setting(help, flag, negative, choices, many)})


def setting_of(f: dataclasses.Field[Any]) -> Setting | None:
    """The ``Setting`` of a dataclass field, or None for a field declared without one."""
    return f.metadata.get(SETTING)


def value_type(f: dataclasses.Field[Any]) -> type:
    """The Python type a flag of field ``f`` parses to: bool, int, float or str (from its annotation)."""
    text = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    base = text.split("|")[0].strip()
    return {"bool": bool, "int": int, "float": float}.get(base, str)


def flag_dest(flag: str) -> str:
    """The flat key a flag sets (``--val-fraction`` -> ``val_fraction``)."""
    return flag.lstrip("-").replace("-", "_")


def flat_key(f: dataclasses.Field[Any]) -> str | None:
    """The name a field's flags set (its flat key): its flag's (``--rate`` -> ``rate``), the field's own for
    a setting with only a negative flag (``--no-spring`` -> ``spring``), None for a setting without flags."""
    s = setting_of(f)
    if s is None or not (s.flag or s.negative):
        return None
    return flag_dest(s.flag) if s.flag else f.name


def shown_value(value: Any) -> str:
    """A setting's value as a user writes it (``true``, ``0.001``, ``none``, ``a,b``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return ",".join(value) if value else '""'
    if value == "":
        return '""'
    return "none" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


def add_setting_flags(p: argparse.ArgumentParser, table: str, cls: type, start: Any,
                      renamed: Mapping[str, str] | None = None) -> None:
    """A flag for every setting of table ``table`` (dataclass ``cls``) that declares one, in an argument group
    of its own: the setting's help, its choices and the value the command starts from (``start``: an
    instance of ``cls``, e.g. a run's resolved defaults). The flags' own defaults are None (not given);
    ``renamed``: field name -> the flag a command spells differently (federate's ``--local-epochs``)."""
    group = p.add_argument_group(f"{table} (the [{table}] table)")
    for f in dataclasses.fields(cls):
        s, dest = setting_of(f), flat_key(f)
        if s is None or dest is None:
            continue
        choices = f"{', '.join(s.choices)}; " if s.choices else ""
        shown = f"{s.help} ({choices}default {shown_value(getattr(start, f.name))})"
        if value_type(f) is bool:
            if s.flag:
                group.add_argument(s.flag, dest=dest, action="store_const", const=True, help=shown)
            if s.negative:
                group.add_argument(s.negative, dest=dest, action="store_const", const=False,
                                   help=f"the opposite of {s.flag}" if s.flag else shown)
            continue
        flag = (renamed or {}).get(f.name, s.flag)
        assert flag is not None
        if s.many:
            group.add_argument(flag, dest=flag_dest(flag), nargs="+", help=shown)
        else:
            group.add_argument(flag, dest=flag_dest(flag), type=value_type(f), help=shown)
