"""``ifl-hybrid``: the toolkit's command line.

Each command lives beside the code it drives: a module in ``COMMAND_MODULES``
defines ``register(subparsers)``, which adds its sub-command with
``set_defaults(func=handler)``; ``handler(args) -> int`` returns the exit status.
Errors the toolkit raises on purpose (``IflHybridError``) are printed as one line
``error: ...`` on stderr, exit status 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ifl_hybrid import __version__
from ifl_hybrid.errors import IflHybridError

COMMAND_MODULES = (
    "ifl_hybrid.sim.commands",
    "ifl_hybrid.baseline",
    "ifl_hybrid.learn_commands",
    "ifl_hybrid.federated.commands",
    "ifl_hybrid.federated.credentials",
    "ifl_hybrid.control.commands",
    "ifl_hybrid.studies.commands",
)


def build_parser() -> argparse.ArgumentParser:
    """The ``ifl-hybrid`` argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="ifl-hybrid",
        description="Federated learning of robot-arm inverse dynamics: rigid-body prior + learned residual.",
    )
    parser.add_argument("--version", action="version", version=f"ifl_hybrid {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``ifl-hybrid`` command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except IflHybridError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
