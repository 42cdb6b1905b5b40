"""``ifl-hybrid export RUN --format c|onnx --out DIR``: a trained model out of Python.

The checkpoint as generated C, header and shared library (``idm(q_window, dq_window) -> tau``
and its Jacobian), or its BRNN residual as ONNX: ``control/export.py``, docs/export.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

EXPORT_HELP = """Export a trained model (a checkpoint folder or a federated run folder) out of Python.

  --format c     DIR/ifl_hybrid_idm.c, .h: the whole model as idm(q_window, dq_window) -> tau;
                 DIR/ifl_hybrid_idm_jac.c, .h: its Jacobian jac_idm (CasADi's code generator);
                 DIR/ifl_hybrid_gru.c: the BRNN as a generated float32 kernel both call;
                 DIR/libifl_hybrid_idm.so of all, compiled with gcc (-O2, the Jacobian -O1);
                 DIR/idm.json (joints, window, rate, ddq filter, the compile commands)
  --format onnx  DIR/residual.onnx: the BRNN residual (inputs q, dq [, prior] of shape (B, L, n)),
                 DIR/residual.json
See docs/export.md."""


def _export(args: argparse.Namespace) -> int:
    from ifl_hybrid.control.export import export_c, export_onnx

    if args.format == "c":
        meta = export_c(args.run, args.out, args.cc, tuple(args.cflags.split()) if args.cflags else None,
                        kernel=not args.no_kernel, double=args.kernel_double)
    else:
        meta = export_onnx(args.run, args.out)
    files = meta.get("files", [meta.get("file")])
    print(f"wrote {', '.join(str(Path(args.out) / f) for f in files)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand to ``sub``."""
    e = sub.add_parser("export", help="a trained model as generated C + shared library, or its residual as ONNX",
                       description=EXPORT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("run", metavar="RUN", help="checkpoint folder (train) or federated run folder")
    e.add_argument("--format", required=True, choices=("c", "onnx"), help="c (C + .so) or onnx (the residual)")
    e.add_argument("--out", required=True, help="output folder (created)")
    e.add_argument("--cc", default="gcc", help="C compiler for --format c (default gcc)")
    e.add_argument("--cflags", help="compiler flags for every source, e.g. '-O3 -march=native' (default -O2 for "
                   "idm, -O1 for its Jacobian)")
    e.add_argument("--no-kernel", action="store_true", help="the BRNN as CasADi's generated code (float64, "
                   "~10x slower) instead of the generated GRU kernel")
    e.add_argument("--kernel-double", action="store_true", help="the GRU kernel in float64 (default float32)")
    e.set_defaults(func=_export)


__all__ = ["register"]
