"""``ifl-hybrid``: the toolkit's command line, one module per command.

Each module in ``COMMAND_MODULES`` defines ``register(subparsers)``, which adds its
sub-command with ``set_defaults(func=handler)``; ``handler(args) -> int`` returns the exit
status. The flags several commands share are beside them (``robot_flags``: which arm;
``config_flags``: a run's tables). The commands parse flags and print; the work is done by
the library (``ifl_hybrid.*`` outside this package), which imports nothing from here.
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
    "ifl_hybrid.cli.dataset",
    "ifl_hybrid.cli.baseline",
    "ifl_hybrid.cli.learn",
    "ifl_hybrid.cli.federate",
    "ifl_hybrid.cli.credentials",
    "ifl_hybrid.cli.export",
    "ifl_hybrid.cli.track",
    "ifl_hybrid.cli.study",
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
