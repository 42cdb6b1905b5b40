"""Regenerate the real-data slices in tests/data from the full sets in ../shared/data.

Each slice file is the header and the first ROWS rows of the full file of the same name, byte for byte
(the lines are copied, not parsed and rewritten); each slice folder's README.md is written here too,
quoting the full set's README for the source, attribution and licence. Deterministic: running it again
gives the same bytes. Usage (from the repository root)::

    python tests/data/make_slices.py [--shared PATH/TO/shared/data]
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[2] / "shared" / "data"  # ../shared/data beside the checkout

SLICES = {  # full set -> {file: rows kept}: what the tests read (tests/conftest.py, valencia_slice)
    "baxter-real-valencia2023": {
        # valencia_training's six files (the first six training files by name): 500 rows each, the fewest
        # at which the identified-rbd fit on all six excites every base parameter (at 400 the guard warns
        # that s1 is hardly excited); test_export reads Random's first 400 rows
        "Random_ang_vel_torq.csv": 500,
        "sin_XYZ_10s_T2_5_Tz_4T_r15_ang_vel_torq.csv": 500,
        "sin_XYZ_10s_T2_5_Tz_4T_r18_ang_vel_torq.csv": 500,
        "sin_XYZ_10s_T2_Tz_5T_r10_ang_vel_torq.csv": 500,
        "sin_XYZ_10s_T2_Tz_5T_r5_ang_vel_torq.csv": 500,
        "sin_XYZ_12_5s_T2_5_Tz_5T_r15_ang_vel_torq.csv": 500,
        # the second r5 file test_cli_baseline evaluates on; the second file of test_learn_cli (400 rows)
        "sin_XYZ_12s_T2_Tz_6T_r5_ang_vel_torq.csv": 300,
        "sin_XYZ_8s_T2_Tz_4T_r10_ang_vel_torq.csv": 400,
    },
    "baxter-real-polydoros2016": {"pickplace_01.csv": 300, "pickplace_02.csv": 300},
}

MIT_NOTICE = """MIT License

Copyright (c) 2019 Wouter van Dijk

Permission is hereby granted, free of charge, to any person obtaining a copy
of this software and associated documentation files (the "Software"), to deal
in the Software without restriction, including without limitation the rights
to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all
copies or substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE.
"""
NOTICES = {  # a set's licence notice to carry with its slice, beside its README
    "baxter-real-polydoros2016": (
        "The repository the recordings were taken from, github.com/woutervandijk0/Inverse_dynamics_learning, "
        "is MIT-licensed; its LICENSE file reads:\n\n" + "\n".join("    " + line if line else "" for line in
                                                                  MIT_NOTICE.splitlines()) + "\n"),
}

README = """# Slice of {name} (real Baxter recordings) for the tests

The header and the first rows of {n} of the full set's files, unchanged (byte-identical lines), so that
the tests that need only a few hundred real rows run on a clone of the project alone. The full set
lives in `../shared/data/{name}` beside the checkout; the tests that need all of it (figures measured
on the whole set, file counts, cross-validation folds) look there and are skipped when it is absent.

Cut by `tests/data/make_slices.py` (deterministic; run it from the repository root to regenerate):

| file | rows kept (of) | sha256 of the slice |
|---|---|---|
{table}

Source, attribution and licence: those of the full set, whose README follows unchanged.
{notice}
---

{original}"""


def cut(src: Path, dst: Path, rows: int) -> int:
    """Write the header and the first ``rows`` rows of ``src`` to ``dst``; returns the file's row count."""
    lines = src.read_bytes().splitlines(keepends=True)
    if len(lines) < rows + 1:
        raise SystemExit(f"{src}: {len(lines) - 1} rows, fewer than the {rows} to keep")
    dst.write_bytes(b"".join(lines[: rows + 1]))
    return len(lines) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=SHARED, help=f"the shared data folder (default {SHARED})")
    args = ap.parse_args()
    for name, files in SLICES.items():
        full = args.shared / name
        out = HERE / f"{name}-slice"
        out.mkdir(exist_ok=True)
        rows = []
        for f, n in files.items():
            total = cut(full / f, out / f, n)
            rows.append(f"| {f} | {n} ({total}) | `{hashlib.sha256((out / f).read_bytes()).hexdigest()[:16]}` |")
        text = README.format(name=name, n=len(files), table="\n".join(rows),
                             original=(full / "README.md").read_text(),
                             notice="\n" + NOTICES[name] if name in NOTICES else "")
        (out / "README.md").write_text(text)
        print(f"{out}: {len(files)} files, {sum(p.stat().st_size for p in out.iterdir())} bytes")


if __name__ == "__main__":
    main()
