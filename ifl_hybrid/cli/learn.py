"""``ifl-hybrid train`` (centralised training) and ``ifl-hybrid evaluate`` (a checkpoint on files).

    ifl-hybrid train --data DIR_OR_FILES... --model brnn|hybrid --prior KIND --epochs N --seed S --out RUN
    ifl-hybrid train --config run.toml --data FILES... --out RUN     [flags override the file's tables]
    ifl-hybrid train ... --tracking-uri [URI]     [MLflow: params, per-epoch metrics, the checkpoint]
    ifl-hybrid evaluate RUN FILES... [--out FILE.json]

``train`` fits the prior when it is an identified one (``--prior identified|identified-rbd``,
on the training files only), prepares the files (model rate, prior for the hybrid), holds out one
contiguous validation block per trajectory (drawn from the seed), trains with the
one local training loop, and writes the checkpoint folder RUN with the validation
figures (the hybrid's own prior on the same windows beside them). ``evaluate``
prints the per-joint table for every window centre of the files and, with
``--out``, writes ``{"models": {NAME: report}, "files": [...], ...}``: the same shape
as ``ifl-hybrid baseline --out``, so the two compare directly (the baseline scores
every sample; evaluate the window centres, 12 samples fewer at each file end).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.baseline_report import format_joint_table
from ifl_hybrid.centralised import evaluate_checkpoint, train_checkpoint
from ifl_hybrid.cli.config_flags import add_config_flags, config_from_flags
from ifl_hybrid.config import TRAIN_DEFAULTS
from ifl_hybrid.data import expand_paths
from ifl_hybrid.errors import ConfigError
from ifl_hybrid.experiment_log import add_tracking_flag, resolve


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``train`` and ``evaluate`` subcommands to ``sub``."""
    t = sub.add_parser("train", help="centralised training of the BRNN or the hybrid model",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    t.add_argument("--data", nargs="+", required=True, metavar="DIR_OR_FILE", help="training trajectory files/folders")
    t.add_argument("--out", type=Path, required=True, help="checkpoint folder to write")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_flags(t, defaults=TRAIN_DEFAULTS)
    add_tracking_flag(t)
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="per-joint error of a checkpoint on trajectory files",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("run", type=Path, help="checkpoint folder (from ifl-hybrid train), or a federated run folder")
    e.add_argument("files", nargs="+", metavar="FILE_OR_DIR", help="trajectory files or folders")
    e.add_argument("--out", type=Path, help="write the figures as JSON")
    e.add_argument("--name", help="model name in the table and JSON (default: the model kind)")
    e.add_argument("--file-rate", type=float, default=None, help="rate of the files in Hz, when not recorded")
    e.add_argument("--device", default="auto", help="auto | cpu | cuda[:k] (default auto)")
    e.set_defaults(func=_evaluate)


def _train(args: argparse.Namespace) -> int:
    cfg = config_from_flags(args, federated=False, defaults=TRAIN_DEFAULTS)
    if cfg.train.epochs < 1:
        raise ConfigError(f"--epochs must be >= 1 (an untrained checkpoint is of no use), got {cfg.train.epochs}")
    paths = expand_paths(args.data)
    run, reports, out = train_checkpoint(cfg, paths, args.out, progress=not args.no_progress,
                                         tracking=resolve(args.tracking_uri))
    result = run.result
    for m in result.members or [{"seed": cfg.seed, "epochs": result.epochs, "best_epoch": result.best_epoch,
                                 "window_passes": result.window_passes, "seconds": result.seconds}]:
        who = f"member seed {m['seed']}: " if result.members else ""
        print(f"{who}{m['window_passes']} window passes in {m['seconds']:.1f} s "
              f"({m['window_passes'] / max(m['seconds'], 1e-9):,.0f} windows/s)")
        if m["best_epoch"] != m["epochs"]:
            print(f"{who}early stopping: kept epoch {m['best_epoch']} of {m['epochs']} (best validation MAE)")
    if result.members:
        for m in result.members:
            held = m["held_out_files"]
            where = f"validation files ({', '.join(held)})" if held else "validation blocks"
            print(f"member seed {m['seed']}: {where}")
        print(format_joint_table(reports))
        print(f"the model: the average of the {len(result.members)} members")
    elif reports:
        held = run.split.held_out
        print(f"validation files ({', '.join(held)}):" if held else "validation blocks:")
        print(format_joint_table(reports))
    print(f"wrote {out}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    result, kind = evaluate_checkpoint(args.run, args.files, args.name, args.file_rate, args.device)
    print(f"{args.run} ({kind}) on {len(result['files'])} file(s), {result['samples']} window centres at "
          f"{result['rate_hz']:g} Hz")
    print(format_joint_table(result["models"]))
    if args.out:
        print(f"wrote {write_json_atomic(args.out, result)}")
    return 0
