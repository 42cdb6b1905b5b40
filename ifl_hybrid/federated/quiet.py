"""Quiet federated runs: Ray's shutdown noise filtered out of stderr, no raw colour codes in log files.

On every simulated run Ray prints lines the toolkit has nothing to say about and that a user
cannot act on: ``Task ClientAppActor.terminate failed ... retries remaining`` (Flower's actor
pool exits its actors; the retries are the ones ``runner.backend_config`` asks for, so that a
client that crashed mid-round fails only its own reply) and ``task_manager.cc: Failed to push
error to driver``. ``filtered_stderr`` runs the process's stderr (file descriptor 2, so C++
lines too) through a thread that drops those lines and, when stderr is not a terminal (a
``tee`` or a log file), strips ANSI colour codes. Every failure the toolkit reports itself
(rejections, failed rounds) is untouched; ``--verbose`` turns the filter off. Ray's log monitor
also prints such lines (``(raylet) Task ClientAppActor.terminate failed ...``) through Python's
``sys.stdout``: within the block ``sys.stdout`` is a ``FilteredStream`` that drops them too and
passes everything else through at once (a closed pipe still raises in the writer).
"""

from __future__ import annotations

import os
import re
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

RAY_NOISE = re.compile(r"ClientAppActor\.terminate failed|task_manager\.cc:\d+: Failed to push error|"
                       r"logging\.cc:\d+: Set ray log level")
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def clean_line(line: str, strip_colours: bool) -> str | None:
    """The line as written (colour codes stripped when asked), or None when it is Ray noise."""
    if RAY_NOISE.search(line):
        return None
    return ANSI.sub("", line) if strip_colours else line


class FilteredStream:
    """A text stream that drops Ray's noise lines (``RAY_NOISE``) and writes the rest to ``inner`` at once."""

    def __init__(self, inner: TextIO) -> None:
        self.inner = inner
        self._dropped = False

    def write(self, text: str) -> int:
        """Write ``text`` unless it is a Ray noise line (or the newline a dropped line's print adds)."""
        if RAY_NOISE.search(text) or (self._dropped and text == "\n"):
            self._dropped = not self._dropped or text != "\n"
            return len(text)
        self._dropped = False
        return self.inner.write(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


@contextmanager
def filtered_stderr(enabled: bool = True) -> Iterator[None]:
    """Within the block, stderr (fd 2) passes ``clean_line`` and ``sys.stdout`` drops Ray's noise lines;
    both restored afterwards."""
    if not enabled:
        yield
        return
    out = sys.stdout
    sys.stdout = FilteredStream(out)
    sys.stderr.flush()
    strip = not os.isatty(2)
    saved = os.dup(2)
    read_end, write_end = os.pipe()
    os.dup2(write_end, 2)
    os.close(write_end)

    def pump() -> None:
        with os.fdopen(read_end, "rb") as src, os.fdopen(os.dup(saved), "wb", buffering=0) as dst:
            for raw in src:
                line = clean_line(raw.decode(errors="replace"), strip)
                if line is not None:
                    dst.write(line.encode())

    thread = threading.Thread(target=pump, name="ifl-hybrid-stderr", daemon=True)
    thread.start()
    try:
        yield
    finally:
        sys.stdout = out
        sys.stderr.flush()
        os.dup2(saved, 2)  # the pipe's write end closes here (child processes may hold copies)
        os.close(saved)
        thread.join(timeout=2.0)
