"""``ifl-hybrid study``: run a study's variants x seeds (resumable) and build its report.

    ifl-hybrid study run studies/NAME [--profile quick|paper] [--seeds N] [--only PATTERN ...] [--tracking-uri [URI]]
    ifl-hybrid study report studies/NAME [--profile quick|paper] [--seeds N]
    ifl-hybrid study list studies/NAME [--profile quick|paper] [--seeds N]

``run`` skips finished runs (RUN/result.json), resumes interrupted federated runs and
rebuilds the report at the end; ``report`` rebuilds it from the saved runs only; ``list``
prints the variants, their settings and which runs are done. Outputs go to
STUDY/results/PROFILE/ (report.md, results.csv/json, anova.json, claims.json, box plots,
runs/VARIANT/seedK/). Datasets are generated into studies/.cache (or $IFL_HYBRID_STUDY_CACHE).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ifl_hybrid.experiment_log import add_tracking_flag, resolve, start_run


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``study`` subcommand to ``sub``."""
    p = sub.add_parser("study", help="run a study (the paper's tables) and build its report",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = p.add_subparsers(dest="verb", required=True)
    for verb, text in (("run", "run every unfinished variant x seed, then build the report"),
                       ("report", "rebuild the report from the saved runs"),
                       ("list", "the variants and which runs are done")):
        v = verbs.add_parser(verb, help=text)
        v.add_argument("study", type=Path, help="study folder (holds study.toml)")
        v.add_argument("--profile", default="quick",
                       help="quick (this machine), paper (the paper's protocol) or another profile of the study")
        v.add_argument("--seeds", type=int, help="seeds per variant (default: the profile's)")
        if verb == "run":
            v.add_argument("--only", nargs="+", metavar="PATTERN", help="only variants matching these patterns")
            v.add_argument("--device", default="auto", help="auto | cpu | cuda[:k] (default auto)")
            v.add_argument("--no-report", action="store_true", help="do not build the report at the end")
            v.add_argument("--ray-address", help="run the federated clients on this running Ray cluster "
                           "(HOST:PORT of `ray start --head`)")
            add_tracking_flag(v)
        v.set_defaults(func=_study)


def _study(args: argparse.Namespace) -> int:
    from ifl_hybrid.studies import build_report, load_study, run_study
    from ifl_hybrid.studies.execute import is_done

    study = load_study(args.study, args.profile, args.seeds)
    if args.verb == "list":
        print(f"{study.title} ({study.profile}, {study.seeds} seeds) -> {study.results}")
        for v in study.variants:
            done = sum(is_done(study, v, s) for s in range(study.seeds))
            keys = ", ".join(f"{k.replace('_', '-')}={val}" for k, val in sorted(v.settings.items()))
            print(f"  {v.name:<32} {done}/{study.seeds} done  [{v.method}] {keys}")
        return 0
    if args.verb == "run":
        from ifl_hybrid.training import resolve_device

        resolve_device(args.device)
        with start_run(resolve(args.tracking_uri), f"{study.name} ({study.profile})", kind="study",
                       tags={"ifl_hybrid.study": study.name, "ifl_hybrid.profile": study.profile}) as parent:
            parent.log_params({"study": study.name, "profile": study.profile, "seeds": study.seeds,
                               "variants": len(study.variants), "only": args.only or "", "device": args.device})
            counts = run_study(study, only=args.only, device=args.device, tracked=parent,
                               ray_address=args.ray_address or "")
            print(f"study {study.name}: {counts['done']} run(s) done, {counts['skipped']} already done, "
                  f"{counts['failed']} failed", flush=True)
            parent.log_metrics({f"runs_{k}": float(n) for k, n in counts.items()})
            if not args.no_report:
                report = build_report(study)
                print(f"wrote {report}")
                parent.log_artifacts(sorted(p for p in report.parent.iterdir() if p.is_file()), under="report")
        return 1 if counts["failed"] else 0
    print(f"wrote {build_report(study)}")
    return 0


