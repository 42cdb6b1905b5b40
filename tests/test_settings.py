"""Each setting declared once (``ifl_hybrid.settings.setting``): the flags, the flat keys, the settings
reference (docs/settings.md) come from the declarations, and every declared setting makes the same trip
through flags, a TOML file, dotted keys, study.toml, the client's task and the checkpoint."""

from __future__ import annotations

import functools
import json
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ifl_hybrid.checkpoint import load_checkpoint, save_checkpoint
from ifl_hybrid.cli import build_parser
from ifl_hybrid.cli.config_flags import config_from_flags
from ifl_hybrid.cli.federate import _federation_flags
from ifl_hybrid.config import FLAG_TABLES, FLAT_KEYS, TABLES, RunConfig, flatten, settings_markdown
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.federated.local import LocalTask
from ifl_hybrid.models.hybrid import build_model
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.settings import flat_key, setting_of, shown_value, value_type

ROOT = Path(__file__).resolve().parents[1]


def test_every_field_declares_its_setting_and_the_reference_is_current():
    for table in FLAG_TABLES:
        for f in fields(TABLES[table]):
            s = setting_of(f)
            assert s is not None and s.help, f"{table}.{f.name} declares no setting"
            key = flat_key(f)
            if key is not None:
                assert FLAT_KEYS[key] == (table, f.name)
    assert (ROOT / "docs" / "settings.md").read_text() == settings_markdown() + "\n", \
        "docs/settings.md is stale: python -m ifl_hybrid.config > docs/settings.md"


def test_every_declared_flag_is_a_flag_of_train_and_federate():
    for command in ("train", "federate"):
        parsers = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
        assert isinstance(parsers, dict)
        sub = parsers[command]
        known = {o for a in sub._actions for o in a.option_strings}
        for table in FLAG_TABLES:
            for f in fields(TABLES[table]):
                s = setting_of(f)
                assert s is not None
                for flag in (s.flag, s.negative):
                    if flag and not (command == "federate" and flag == "--epochs"):
                        assert flag in known, f"{command} lacks {flag}"
                if s.flag:  # the help states the default this command starts from
                    action = next(a for a in sub._actions if s.flag in a.option_strings or
                                  (f.name == "epochs" and "--local-epochs" in a.option_strings))
                    assert "default " in (action.help or "")


def test_the_federation_flags_come_from_the_federation_table():
    from ifl_hybrid.config.federation import FederationConfig

    parsers = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert isinstance(parsers, dict)
    sub = parsers["federate"]
    known = {o for a in sub._actions for o in a.option_strings}
    declared = set()
    for f in fields(FederationConfig):
        s = setting_of(f)
        assert s is not None and s.help, f"federation.{f.name} declares no setting"
        declared |= {x for x in (s.flag, s.negative) if x}
    assert declared <= known
    # every flag of federate is a declared setting of some table, but the command's own three
    own = {"-h", "--help", "--resume", "--force", "--cube-range", "--config", "--tracking-uri", "--local-epochs",
           "--prior-no-accel"}
    tables = {x for t in FLAG_TABLES for f in fields(TABLES[t]) if (st_ := setting_of(f))
              for x in (st_.flag, st_.negative) if x}
    assert known - own - tables == declared
    args = build_parser().parse_args(["federate", "--data", "fleet", "--no-validate", "--test-files", "a.csv", "b.csv",
                                      "--secure-aggregation", "--secure-min-weight", "0.2", "--rounds", "3",
                                      "--cube-range", "reference-code"])
    got = _federation_flags(args)
    assert got.pop("cube_high") == pytest.approx(0.1 + 1 / 9)
    assert got == {"data_dir": "fleet", "validate": False, "test_files": ["a.csv", "b.csv"],
                   "secure_aggregation": True, "secure_min_weight": 0.2, "rounds": 3}
    assert FederationConfig(**got).test_files == ("a.csv", "b.csv")


# ---------------------------------------------------------------------------------------- round trips

_FREE_STRINGS: dict[tuple[str, str], list[Any]] = {
    ("data", "ddq"): ["auto", "central:6", "savgol:2:0.21"],
    ("train", "device"): ["auto", "cpu"],
    ("robot", "robot"): ["baxter"],
    ("robot", "side"): ["left", "right"],
}
"""Settings whose valid values are not a closed list: values a user writes. (The robot's URDF chain is
covered by tests/test_config.py's --urdf test: a URDF path must name a file for the checkpoint.)"""
SKIP = {("robot", "urdf"), ("robot", "joints"), ("robot", "tip"), ("train", "prox_mu"), ("train", "threads")}
"""prox_mu: refused in a federated run (FedProx's mu is the federation's); threads: the client sets its own."""


def _values(table: str, f: Any) -> st.SearchStrategy[Any]:
    s = setting_of(f)
    assert s is not None
    if (table, f.name) in _FREE_STRINGS:
        return st.sampled_from(_FREE_STRINGS[(table, f.name)])
    if s.choices:
        return st.sampled_from(s.choices)
    kind = value_type(f)
    if kind is bool:
        return st.booleans()
    if kind is int:  # odd and even, small and large (a window is odd, a batch >= 1)
        return st.integers(0, 20).flatmap(lambda k: st.sampled_from([k, 2 * k + 3]))
    if kind is float:  # fractions and rates
        return st.one_of(st.floats(0.01, 0.99), st.floats(1.0, 150.0)).map(lambda x: float(f"{x:.4g}"))
    raise AssertionError(f"{table}.{f.name}: no strategy")


def _valid(table: str, name: str, value: Any) -> bool:
    try:
        TABLES[table](**{name: value})
    except ConfigError:
        return False
    return True


@st.composite
def run_tables(draw: st.DrawFn) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for table in FLAG_TABLES:
        for f in fields(TABLES[table]):
            if (table, f.name) in SKIP or not draw(st.booleans()):
                continue
            value = draw(_values(table, f).filter(functools.partial(_valid, table, f.name)))
            out.setdefault(table, {})[f.name] = value
    return out


def _argv(tables: dict[str, dict[str, Any]]) -> list[str]:
    argv = []
    for table, sub in tables.items():
        for f in fields(TABLES[table]):
            if f.name not in sub:
                continue
            s, v = setting_of(f), sub[f.name]
            assert s is not None
            if isinstance(v, bool):
                flag = s.flag if v else s.negative
                if flag is None:  # a true/false setting with a flag one way only: TOML-only the other way
                    continue
                argv.append(flag)
            elif s.flag:
                argv += ["--local-epochs" if f.name == "epochs" and table == "train" else s.flag, shown_value(v)]
    return argv


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(tables=run_tables())
def test_every_setting_round_trips(tmp_path, tables):
    out = str(tmp_path / "run")
    try:
        want = RunConfig.from_mapping({**tables, "federation": {"out": out}}, "drawn", federated=True)
    except ConfigError:  # a combination the run refuses (e.g. prior-feature on the BRNN): nothing to carry
        event("refused combination")
        return
    event("carried")
    # flags (each value as a user types it)
    drawn = {t: {k: v for k, v in sub.items()
                 if not (isinstance(v, bool) and _argv({t: {k: v}}) == [])} for t, sub in tables.items()}
    by_flags = RunConfig.from_mapping({**drawn, "federation": {"out": out}}, "drawn", federated=True)
    args = build_parser().parse_args(["federate", *_argv(tables), "--out", out])
    assert config_from_flags(args, federated=True, extra=_federation_flags(args)) == by_flags
    # a TOML file of tables, and Flower's dotted keys
    lines = []
    for t, sub in {**tables, "federation": {"out": out}}.items():
        lines.append(f"[{t}]")
        lines += [f"{k.replace('_', '-')} = {json.dumps(v) if not isinstance(v, bool) else str(v).lower()}"
                  for k, v in sub.items()]
    (tmp_path / "run.toml").write_text("\n".join(lines) + "\n")
    args = build_parser().parse_args(["federate", "--config", str(tmp_path / "run.toml")])
    assert config_from_flags(args, federated=True, extra=_federation_flags(args)) == want
    assert RunConfig.from_mapping(flatten(want.to_dict()), "dotted", federated=True) == want
    # the client's task (JSON on the wire, every table rebuilt and checked on arrival)
    task = LocalTask(robot=want.robot.as_dict(), data=want.data.to_dict(),
                     prior={"config": want.prior.to_dict(), "fit": None}, model=want.model.to_dict(),
                     train=want.train.to_dict(), federation=want.fed.to_dict())
    arrived = LocalTask.from_dict(json.loads(json.dumps(asdict(task))))
    assert arrived.configs() == (want.robot, want.data, want.prior, want.model, want.train)
    assert arrived.fed == want.fed                               # the federation table travels whole too
    assert arrived.prox_mu == (want.fed.mu if want.fed.strategy == "fedprox" else 0.0)
    # the checkpoint (nominal priors only: an identified one needs its fit)
    if not want.prior.identified:
        event("checkpoint")
        from ifl_hybrid.robot import load_arm

        arm = load_arm(want.robot.robot or "baxter", side=want.robot.side or "left")
        model = build_model(want.model, paper_scaling(arm, want.model.residual_fraction), window=want.data.window,
                            prior=want.prior)
        ck = load_checkpoint(save_checkpoint(tmp_path / "ck", model, config=want))
        assert ck.robot == want.robot and ck.data == want.data and ck.model.config == want.model
        assert ck.model.prior_config == want.prior and ck.config["train"] == want.train.to_dict()


def test_a_bad_flag_value_names_the_setting(tmp_path):
    args = build_parser().parse_args(["federate", "--huber-passes", "-1", "--out", str(tmp_path / "r")])
    with pytest.raises(ConfigError, match=r"prior\.huber-passes"):
        config_from_flags(args, federated=True, extra=_federation_flags(args))
