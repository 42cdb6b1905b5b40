"""The flags of the run config's tables, shared by ``train`` and ``federate``: each maps onto one key
of ``[robot]``, ``[data]``, ``[prior]``, ``[model]`` or ``[train]`` (``config.FLAT_KEYS``), over a
``--config FILE.toml`` (flags win over the file, the file over the defaults)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ifl_hybrid.cli.robot_flags import add_robot_flags, robot_flags
from ifl_hybrid.config import FLAT_KEYS, RunConfig, load_config_file, merge, nest
from ifl_hybrid.models.hybrid import MODEL_KINDS
from ifl_hybrid.prior.choice import PRIOR_KINDS

TABLE_FLAGS = tuple(k for k, (table, _) in FLAT_KEYS.items() if table in ("data", "prior", "model", "train"))
"""The flags of the data, prior, model and train tables (their names are the flat keys)."""


def add_config_flags(p: argparse.ArgumentParser, epochs_flag: str = "--epochs") -> None:
    """``--config`` and the flags of the data, prior, model and train tables (defaults: None, i.e. from
    the file or the table's default); ``epochs_flag``: ``--epochs`` (train) or ``--local-epochs``."""
    p.add_argument("--config", help="TOML file with the run's tables ([data], [prior], [model], [train], ...); "
                   "flags override it")
    d = p.add_argument_group("data (the [data] table)").add_argument
    d("--window", type=int, help="samples per window, odd (default 25)")
    d("--stride", type=int, help="training window stride in samples (default 1)")
    d("--rate", type=float, help="model rate in Hz; other rates are brought to it (default 100)")
    d("--val-fraction", type=float, help="validation block per trajectory (default 0.2)")
    d("--file-rate", type=float, help="rate of the files in Hz, when they record none")
    d("--validation", help="validation data: blocks (a block of each file) or files (whole held-out files)")
    d("--ddq", help="acceleration estimator: auto (default per rate), savgol:ORDER:WINDOW_S, spline:..., "
      "central:CUTOFF_HZ (docs/prior.md)")
    r = p.add_argument_group("prior (the [prior] table)").add_argument
    r("--prior", help=f"the analytic prior: {', '.join(PRIOR_KINDS)} (default nominal; identified kinds are fitted "
      "on the training data)")
    r("--no-spring", dest="spring", action="store_const", const=False, help="prior without Baxter's s1 spring")
    r("--prior-no-accel", action="store_true", help=argparse.SUPPRESS)
    m = p.add_argument_group("model (the [model] table)").add_argument
    m("--model", help=f"model kind: {', '.join(MODEL_KINDS)} (default hybrid)")
    m("--hidden", type=int, help="GRU units (default 64)")
    m("--prior-feature", action="store_const", const=True, help="hybrid: the prior torque as extra inputs")
    m("--residual-fraction", type=float, help="hybrid without the linear stage: residual scale, fraction of the "
      "torque limits (default 0.2)")
    m("--linear-stage", dest="linear_stage", action="store_const", const=True,
      help="hybrid: a ridge stage on window features between the prior and the network")
    m("--no-linear-stage", dest="linear_stage", action="store_const", const=False, help="hybrid: no linear stage")
    m("--history-gain", type=float, help="hybrid: the network also reads each sample's scaled change from the "
      "window's centre, times this gain (default 10; 0: off, the paper's inputs)")
    t = p.add_argument_group("training (the [train] table)").add_argument
    t(epochs_flag, dest=epochs_flag.lstrip("-").replace("-", "_"), type=int, help="passes over the training "
      "windows" + (" per round" if "local" in epochs_flag else ""))
    t("--lr", type=float, help="Adam learning rate (default 1e-3)")
    t("--loss", help="training loss: mse, huber or l1")
    t("--patience", type=int, help="early stopping: epochs without a better validation MAE (0: off)")
    t("--batch-size", type=int, help="windows per batch (default 1024)")
    t("--seed", type=int, help="run seed: weights, shuffling, validation blocks (default 0)")
    t("--threads", type=int, help="torch CPU threads")
    t("--device", help="auto | cpu | cuda[:k]")
    add_robot_flags(p)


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
