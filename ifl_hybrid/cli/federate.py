r"""``ifl-hybrid federate``: a federated run on Flower's simulation engine.

    ifl-hybrid federate --data DIR --pool all --strategy fedcubenq --model hybrid --rounds 500 \
        --local-epochs 10 --clients-per-round 4 --seed 0 --out RUN
    ifl-hybrid federate --config run.toml [flags override the file]
    ifl-hybrid federate --resume RUN [--rounds N]
    ifl-hybrid federate ... --tracking-uri [URI]     [MLflow: params, per-round metrics, the run folder]

Writes RUN/config.json (resolved config, provenance), RUN/metrics.csv (one row per
round), RUN/state.npz (server state, every round), RUN/model (the final global model:
``ifl-hybrid evaluate RUN FILES``) and RUN/summary.json. Every setting can be given in
the TOML file in its table (``[train] epochs = 10``, ``[federation] rounds = 30``,
``[prior] kind = "identified-rbd"``). With an identified prior, round 0 sums the clients'
least-squares statistics and solves it on the server (RUN/prior_fit.json). Exit status 2 on
bad input (before anything starts) and when the Flower run fails.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from dataclasses import fields
from typing import Any

from ifl_hybrid.cli.config_flags import add_config_flags, config_from_flags, table_flags
from ifl_hybrid.config import RunConfig, flatten, nest
from ifl_hybrid.config.federation import FederationConfig
from ifl_hybrid.experiment_log import add_tracking_flag, resolve
from ifl_hybrid.settings import add_setting_flags, flat_key


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``federate`` subcommand to ``sub``."""
    p = sub.add_parser("federate", help="federated training (FedAvg, FedProx, FedCube, FedCubeNQ) on Flower",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    a = p.add_argument
    a("--resume", metavar="RUN", help="continue the interrupted run RUN (optionally with a larger --rounds)")
    a("--force", action="store_true", help="replace a run already in --out")
    a("--cube-range", choices=("paper", "reference-code"),
      help="FedCube weight range: paper [0.1, 1] (default) or the published code's [0.1, 0.211] (sets cube-low "
      "and cube-high)")
    start = RunConfig.from_mapping({}, "defaults", federated=True).fed
    add_setting_flags(p, "federation", FederationConfig, start)
    add_config_flags(p, "--local-epochs", federated=True)
    add_tracking_flag(p)
    p.set_defaults(func=_federate)


FEDERATION_FLAGS = {key: f.name for f in fields(FederationConfig) if (key := flat_key(f))}
"""The ``[federation]`` flags' destinations -> the table's keys (``--data`` -> ``data_dir``)."""


def _federation_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The given ``[federation]`` flags as the table's keys."""
    given = vars(args)
    out = {name: given[key] for key, name in FEDERATION_FLAGS.items() if given.get(key) is not None}
    if args.cube_range:
        from ifl_hybrid.federated.fedcube import PAPER_HIGH, REFERENCE_CODE_HIGH

        out["cube_high"] = REFERENCE_CODE_HIGH if args.cube_range == "reference-code" else PAPER_HIGH
    return out


def _federate(args: argparse.Namespace) -> int:
    from ifl_hybrid.config import load_config_file
    from ifl_hybrid.federated.preflight import validate
    from ifl_hybrid.federated.runner import resume_config, run_federated

    fed_flags = _federation_flags(args)
    if args.resume:
        flags = table_flags(args) | fed_flags
        if args.config:
            flags = flatten(nest(load_config_file(args.config), args.config)) | flags
        cfg = resume_config(args.resume, flags)
    else:
        cfg = config_from_flags(args, federated=True, extra=fed_flags)
    validate(cfg)  # bad input is refused before the banner, before anything starts
    fed = cfg.fed
    print(f"federate: pool {fed.pool}, strategy {fed.strategy}, model {cfg.model.kind} on prior {cfg.prior.kind}, "
          f"rounds {fed.rounds}, {fed.clients_per_round} clients/round, {cfg.train.epochs} local epochs, "
          f"seed {cfg.seed} -> {fed.out}" + (" (resumed)" if args.resume else ""), flush=True)
    hint = f"interrupted: --resume {fed.out} continues from the last finished round"

    def leave(signum: int | None = None, frame: object = None) -> None:
        # Flower's ServerApp thread is not a daemon and would wait for its round's replies: leave at
        # once (RUN/state.npz holds the last finished round). Under `| tee` the same Ctrl-C has ended
        # the pipe's reader: the hint may not be writable, and the exit must not wait for anything.
        try:
            print(hint, file=sys.stderr, flush=True)
        except OSError:
            pass
        finally:
            os._exit(130)

    previous = signal.signal(signal.SIGINT, leave)  # at once, before a thread can trip over the dead pipe
    try:
        summary = run_federated(cfg, resume=bool(args.resume), force=args.force,
                                tracking=resolve(args.tracking_uri))
    except KeyboardInterrupt:
        leave()
    finally:
        signal.signal(signal.SIGINT, previous)
    test, prior = summary["test"], summary.get("prior_test") or {}
    print(f"done: {summary['rounds']} rounds; test mean MAE {test['mean_mae']:.4f} N m "
          f"({prior.get('name', 'prior')}: {prior.get('mean_mae', float('nan')):.4f} N m); "
          f"median Flower overhead {100 * (summary['median_overhead_fraction'] or 0):.1f} % of a round; "
          f"start-up {summary['startup_s']:.1f} s; model in {fed.out}/model")
    return 0
