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
from typing import Any

from ifl_hybrid.cli.config_flags import add_config_flags, config_from_flags, table_flags
from ifl_hybrid.config import flatten, nest
from ifl_hybrid.config.federation import FIELDS as FEDERATION_FIELDS
from ifl_hybrid.config.federation import POOL_NAMES, STRATEGIES
from ifl_hybrid.experiment_log import add_tracking_flag, resolve


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``federate`` subcommand to ``sub``."""
    p = sub.add_parser("federate", help="federated training (FedAvg, FedProx, FedCube, FedCubeNQ) on Flower",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    a = p.add_argument
    a("--resume", metavar="RUN", help="continue the interrupted run RUN (optionally with a larger --rounds)")
    a("--force", action="store_true", help="replace a run already in --out")
    a("--data", dest="data_dir", metavar="DIR", help="dataset folder the pool is built from")
    a("--pool", help=f"client pool: {', '.join(POOL_NAMES)} (default all)")
    a("--strategy", help=f"{', '.join(STRATEGIES)} (default fedavg)")
    a("--rounds", type=int, help="federated rounds (default 10)")
    a("--clients-per-round", type=int, help="clients sampled per round (default 4)")
    a("--mu", type=float, help="FedProx proximal weight, >= 0 (default 0.25; fedprox only)")
    a("--out", help="run folder RUN")
    a("--eval-every", type=int, help="evaluate the global model on the test set every N rounds (default 10)")
    a("--val-every", type=int, help="the global model's MAE on the clients' validation blocks every N rounds "
      "(metrics.csv global_val_mae; default 0: at the test evaluations)")
    a("--optimizer-state", choices=("fresh", "persistent"),
      help="fresh: a new Adam every round (default); persistent: each client keeps its Adam between rounds")
    a("--client-trainer", choices=("sequential", "batched"),
      help="sequential: each client on its own node (default); batched (simulation): the server process trains "
      "a round's clients as one batched model (with --device cuda: on the GPU)")
    a("--cube-range", choices=("paper", "reference-code"),
      help="FedCube weight range: paper [0.1, 1] (default) or the published code's [0.1, 0.211]")
    a("--online", action="store_const", const=True, help="online learning: data grow by one segment per selection")
    a("--online-segments", type=int, help="K sequential segments per client (default 475)")
    a("--client-cpus", type=float, help="Ray CPUs per client (default 2, capped at --ray-cpus: on 2 cores one "
      "client at a time; 1: two at a time)")
    a("--ray-cpus", type=int, help="CPUs Ray may use (default all)")
    a("--ray-address", help="run the clients on this running Ray cluster (HOST:PORT of `ray start --head`) "
      "instead of starting Ray here")
    a("--no-validate", dest="validate", action="store_const", const=False,
      help="clients skip the validation-block MAE")
    a("--test-files", nargs="+", help="test files (default: the pool's test set)")
    a("--save-replies", action="store_const", const=True, help="keep each round's client arrays in RUN/replies")
    a("--verbose", action="store_const", const=True, help="show Flower's and Ray's logs")
    g = p.add_argument_group("faults and adversaries (docs/robustness.md)").add_argument
    g("--min-replies", type=int, help="valid replies a round needs, else it is skipped and the global model "
      "kept (default: half the clients per round, rounded up)")
    g("--max-update-norm", type=float, help="reject replies whose update ||w - w_global|| exceeds it (default off)")
    g("--no-cube-checks", dest="cube_checks", action="store_const", const=False,
      help="cube strategies: accept cubes below --cube-min-volume or outside the arm's reach")
    g("--cube-min-volume", type=float, help="smallest accepted cube, m^3 (default 1e-6)")
    g("--max-weight", type=float, help="cap on a client's aggregation weight, times the equal share "
      "(0: none; default 2 for fedcube/fedcubenq, none otherwise)")
    g("--robust", help="none | trimmed-mean | median: coordinate-wise, with the strategy's weights (default none)")
    g("--trim", type=float, help="trimmed-mean: fraction cut at each end (default 0.25)")
    g("--dp-clip", type=float, help="differential privacy: each client clips its update to this L2 norm "
      "(default off)")
    g("--dp-noise", type=float, help="differential privacy: each client adds Gaussian noise of std z x dp-clip "
      "to its update, z this multiplier (default 0); summary.json gets the run's epsilon")
    g("--secure-aggregation", dest="secure_aggregation", action="store_const", const=True,
      help="round 0's statistics (an identified prior's, the linear stage's) summed under SecAgg+ over groups of "
      ">= 3 clients, which are also the folds of the ridge by CV and the guard (docs/privacy.md)")
    g("--faults", help="inject faults: CLIENT:ROUND:KIND[=VALUE],... (kinds: crash error delay nan shape names "
      "dtype scale noise windows forged-cube; ROUND * = every round)")
    add_config_flags(p, "--local-epochs", federated=True)
    add_tracking_flag(p)
    p.set_defaults(func=_federate)


def _federation_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The given ``[federation]`` flags as flat keys."""
    out = {k: v for k, v in vars(args).items() if k in FEDERATION_FIELDS and v is not None}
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
