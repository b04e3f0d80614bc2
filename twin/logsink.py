"""A log sink process: formats CSV rows on the other core while the control loop runs.

Formatting floats as text costs about 0.5 us per value in Python, more than a physics step
for a 17-column row, and a block of 1000 rows written in the loop stalls a 1 kHz loop for
several milliseconds. :class:`twin.logs.LogWriter` therefore can hand its blocks of raw
float64 rows to this process through a pipe (``python -m twin.logsink PATH NCOLS``):

    frame := nbytes (uint64, little endian) || nbytes of float64 rows (row-major, NCOLS wide)

The sink appends each block to PATH as CSV and flushes it. At end of input (the writer closed
the pipe, or died) it flushes and exits 0, so a crashed run still leaves every block it sent.
It ignores SIGINT: Ctrl-C in the terminal reaches the whole process group, and the sink must
outlive the loop long enough to drain.
"""

from __future__ import annotations

import signal
import struct
import sys
from typing import BinaryIO

import numpy as np

from twin.csvfast import format_rows

__all__ = ["drain", "main"]

_HEADER = struct.Struct("<Q")


def _read_exact(stream: BinaryIO, n: int) -> bytes:
    chunks = []
    while n:
        chunk = stream.read(n)
        if not chunk:
            break
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def drain(stream: BinaryIO, path: str, ncols: int) -> int:
    """Append every block from ``stream`` to ``path`` as CSV; return the rows written."""
    rows = 0
    with open(path, "a", newline="") as out:
        while True:
            head = _read_exact(stream, _HEADER.size)
            if len(head) < _HEADER.size:
                return rows
            (nbytes,) = _HEADER.unpack(head)
            payload = _read_exact(stream, nbytes)
            usable = len(payload) - len(payload) % (8 * ncols)
            block = np.frombuffer(payload[:usable], dtype="<f8").reshape(-1, ncols)
            out.write(format_rows(block))
            out.flush()
            rows += len(block)
            if usable < nbytes:  # the writer died mid-frame: keep the whole rows
                return rows


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m twin.logsink PATH NCOLS``."""
    args = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    drain(sys.stdin.buffer, args[0], int(args[1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
