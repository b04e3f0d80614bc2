"""Run logs: a CSV of samples and a JSON sidecar of metadata, written as the run goes.

Columns (SI units, radians): ``t, pitch, yaw, pitch_ref, yaw_ref, v_pitch, v_yaw`` first
(measured angles as the encoders give them, references, voltages as applied after limits),
then any extras; a simulation log also carries the true state ``pitch_true, yaw_true,
pitch_rate_true, yaw_rate_true``. ``run.csv`` has its metadata in ``run.json``.

:class:`LogWriter` takes rows one at a time, as lists, or packed as float64 bytes
(:meth:`LogWriter.append_packed`, what the simulation loop uses) and appends each full block
to the file; it flushes what it has on close, on an exception and on Ctrl-C, so an
interrupted run keeps its log up to that point, and the sidecar says how the run ended.
:class:`RowBuffer` takes the same packed rows and keeps them in memory.

Values are written with nine decimals (:mod:`twin.csvfast`, about 0.1 us per value; Python's
own float formatting takes 0.45 us, more than a physics step for a row of 17 columns). A block
written in the loop still takes two milliseconds, so loops hand their blocks to a sink process
(:mod:`twin.logsink`, ``background=True`` or ``"auto"``) that writes them on the other core;
the loop pays for building its rows and one pipe write a block.
"""

from __future__ import annotations

import csv
import datetime as _dt
import functools
import itertools
import json
import math
import platform
import struct
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Protocol

import numpy as np

from twin.csvfast import format_rows
from twin.errors import UserError
from twin.logsink import Sink, can_fork

__all__ = [
    "BASE_COLUMNS",
    "SIM_COLUMNS",
    "Log",
    "LogWriter",
    "PackedRows",
    "RowBuffer",
    "jsonable",
    "read_log",
    "sidecar_path",
    "software_versions",
]

BASE_COLUMNS = ("t", "pitch", "yaw", "pitch_ref", "yaw_ref", "v_pitch", "v_yaw")
SIM_COLUMNS = ("pitch_true", "yaw_true", "pitch_rate_true", "yaw_rate_true")
# References may be NaN: an open-loop run has none.
_NAN_ALLOWED = {"pitch_ref", "yaw_ref"}


def sidecar_path(csv_path: str | Path) -> Path:
    """The JSON sidecar beside a log: ``run.csv`` -> ``run.json``."""
    return Path(csv_path).with_suffix(".json")


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    out = [("python", platform.python_version())]
    for name in ("helitwin", "mujoco", "numpy", "scipy", "control", "python-can", "cantools"):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            out.append((name, "not installed"))
    return tuple(out)


def software_versions() -> dict[str, str]:
    """Versions of Python and of the libraries a run depends on (looked up once)."""
    return dict(_versions())


class PackedRows(Protocol):
    """What a loop that packs its rows writes to: a :class:`LogWriter` or a :class:`RowBuffer`."""

    row_struct: struct.Struct

    @property
    def block_rows(self) -> int:
        """Rows a loop packs before it hands them over."""
        ...

    def append_packed(self, data: bytes | bytearray | memoryview) -> None:
        """Take whole rows packed with :attr:`row_struct`; ``data`` may be reused after."""
        ...


class RowBuffer:
    """Rows kept in memory instead of a file, for runs whose samples are wanted as an array.

    Parameters
    ----------
    extra_columns
        Columns after :data:`BASE_COLUMNS`, as for :class:`LogWriter`.
    block_rows
        Rows a loop packs before it hands them over.
    """

    def __init__(self, extra_columns: Sequence[str] = (), block_rows: int = 1000) -> None:
        self.columns = (*BASE_COLUMNS, *extra_columns)
        self.row_struct = struct.Struct(f"<{len(self.columns)}d")
        self._block_rows = block_rows
        self._chunks: list[bytes] = []

    @property
    def block_rows(self) -> int:
        """Rows a loop packs before it hands them over."""
        return self._block_rows

    def append_packed(self, data: bytes | bytearray | memoryview) -> None:
        """Keep whole rows packed with :attr:`row_struct` (copied: ``data`` may be reused)."""
        chunk = bytes(data)
        if len(chunk) % self.row_struct.size:
            raise ValueError(f"packed rows must be whole rows of {self.row_struct.size} bytes")
        self._chunks.append(chunk)

    def array(self) -> np.ndarray:
        """The rows so far, shape (rows, columns)."""
        data = np.frombuffer(b"".join(self._chunks), dtype="<f8")
        return data.reshape(-1, len(self.columns)).copy()


class LogWriter:
    """Write a log row by row; use as a context manager.

    Parameters
    ----------
    path
        The CSV file to write (its folder is created); the sidecar goes beside it.
    extra_columns
        Columns after :data:`BASE_COLUMNS`.
    metadata
        JSON-ready metadata for the sidecar (rig, source, controller, ...). ``start_time``,
        ``software`` and ``columns`` are added.
    block_rows
        Rows buffered before they are appended to the file; by default 1000 in process and
        250 with a sink.
    background : bool or "auto"
        Format and write the blocks in a sink process (:mod:`twin.logsink`) on the other
        core, so the loop never stalls on text formatting (2 us a row of 17 columns, close
        to a physics step). ``"auto"`` uses a sink only where it can be forked (a few ms;
        see :func:`twin.logsink.can_fork`) and writes in process otherwise: what
        simulations use. ``True`` always uses one, starting an interpreter (0.2 s) when it
        cannot fork: what real-time rig loops use.
    """

    def __init__(
        self,
        path: str | Path,
        extra_columns: Sequence[str] = (),
        metadata: dict[str, Any] | None = None,
        block_rows: int | None = None,
        background: bool | Literal["auto"] = False,
    ) -> None:
        self.path = Path(path)
        self.columns = (*BASE_COLUMNS, *extra_columns)
        if len(set(self.columns)) != len(self.columns):
            raise ValueError(f"duplicate log columns in {self.columns}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.metadata.setdefault(
            "start_time", _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")
        )
        self.metadata.setdefault("software", software_versions())
        self.metadata["columns"] = list(self.columns)
        self.metadata["status"] = "running"
        # Rows wait as tuples (appending one costs 50 ns; writing 17 floats into a numpy row
        # costs 1.5 us) and become an array once per block.
        self._pending: list[Sequence[float]] = []
        self.row_struct = struct.Struct(f"<{len(self.columns)}d")  # a row for append_packed
        self.rows = 0
        self._file = self.path.open("w", newline="")
        self._file.write(",".join(self.columns) + "\n")
        self._file.flush()
        self._sink: Sink | None = None
        if background == "auto":
            background = can_fork()
        if background:
            self._file.close()
            self._sink = Sink(str(self.path), len(self.columns))
        # In process a block stalls the loop while it is formatted (2 ms per 1000 rows of 17
        # columns); a sink formats in parallel, and its last block is what close() waits for,
        # so it gets small blocks.
        self._block_rows = block_rows or (250 if self._sink else 1000)
        self.metadata["log_writer"] = self._sink.kind if self._sink else "in process"
        self._closed = False
        self._write_sidecar()

    def append(self, row: Sequence[float]) -> None:
        """Add one row (values in column order)."""
        pending = self._pending
        pending.append(row)
        if len(pending) >= self._block_rows:
            self.flush()

    def append_packed(self, data: bytes | bytearray | memoryview) -> None:
        """Add whole rows packed with :attr:`row_struct` (little-endian float64 each).

        The cheapest way in for a 1 kHz loop: ``row_struct.pack_into(buffer, offset, *values)``
        costs half of building a tuple and converting it later. ``data`` may be reused once
        this returns.
        """
        nbytes = memoryview(data).nbytes
        if nbytes % self.row_struct.size:
            raise ValueError(
                f"packed log data must be whole rows of {self.row_struct.size} bytes ({self.path})"
            )
        self.flush()  # rows appended before come first
        self._dump(np.frombuffer(data, dtype="<f8").reshape(-1, len(self.columns)))

    @property
    def block_rows(self) -> int:
        """Rows buffered before they go to the file (or the sink)."""
        return self._block_rows

    def extend(self, rows: np.ndarray) -> None:
        """Add many rows at once ((n, ncolumns) array)."""
        self.flush()
        self._dump(np.asarray(rows, dtype=float))

    def _dump(self, rows: np.ndarray) -> None:
        if not len(rows):
            return
        if self._sink is not None:
            self._sink.send(rows)
        else:
            self._file.write(format_rows(rows))
            self._file.flush()
        self.rows += len(rows)

    def flush(self) -> None:
        """Append the buffered rows to the file."""
        pending = self._pending
        if pending:
            self._pending = []
            ncols = len(self.columns)
            if set(map(len, pending)) != {ncols}:
                raise ValueError(f"log rows must have {ncols} values ({self.path})")
            # fromiter over the chained rows: a third faster than numpy.array(pending)
            flat = np.fromiter(itertools.chain.from_iterable(pending), float, len(pending) * ncols)
            self._dump(flat.reshape(-1, ncols))

    def update(self, **metadata: Any) -> None:
        """Add or replace sidecar entries (written at close)."""
        self.metadata.update(metadata)

    def close(self, status: str = "complete") -> None:
        """Flush, close the CSV and write the final sidecar with ``status``."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            if self._sink is not None:
                self._sink.close()
            self._file.close()
        self.metadata["status"] = status
        self.metadata["rows"] = self.rows
        self.metadata["end_time"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")
        self._write_sidecar()

    def _write_sidecar(self) -> None:
        text = json.dumps(jsonable(self.metadata), indent=2, allow_nan=False)
        sidecar_path(self.path).write_text(text + "\n")

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close("complete")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("interrupted: Ctrl-C")
        else:
            self.close(f"interrupted: {exc_type.__name__}: {exc}")


def jsonable(value: Any) -> Any:
    """Metadata made JSON-safe: numpy scalars and arrays to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


@dataclass
class Log:
    """A log read back: columns as float arrays, and the sidecar's metadata."""

    path: Path
    columns: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise UserError(f"{self.path}: no column {name!r}") from None

    def __len__(self) -> int:
        return len(self.columns["t"])

    @property
    def t(self) -> np.ndarray:
        """Sample times (s)."""
        return self.columns["t"]


def read_log(
    path: str | Path,
    required: Iterable[str] = BASE_COLUMNS,
    nan_allowed: Iterable[str] = _NAN_ALLOWED,
) -> Log:
    """Read and check a log (or any CSV with a header row of column names).

    Raises
    ------
    UserError
        One line naming the file, the row or the column: a missing file, a missing column,
        a row with the wrong number of fields (a truncated file), a value that is not a
        number, NaN where it is not allowed, or times that do not increase.
    """
    path = Path(path)
    fast = _read_fast(path)
    if fast is not None:
        header, data = fast
    else:
        header, data = _read_checked(path, required)
    return _checked_log(path, header, data, required, nan_allowed)


def _read_fast(path: Path) -> tuple[list[str], np.ndarray] | None:
    """numpy's C parser for a well-formed file; None sends it to the checking reader."""
    try:
        with path.open() as f:
            header = [h.strip() for h in f.readline().rstrip("\n").split(",")]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                data = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not header or not header[0] or data.shape[0] == 0 or data.shape[1] != len(header):
        return None
    return header, data


def _read_checked(path: Path, required: Iterable[str]) -> tuple[list[str], np.ndarray]:
    """A row-by-row reader whose errors name the row and field."""
    required = list(required)
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise UserError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read ({exc})") from None
    if not rows or not rows[0]:
        raise UserError(f"{path}: empty file; expected a header row with {', '.join(required)}")
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    if not body:
        raise UserError(f"{path}: no data rows after the header")
    data = np.empty((len(body), len(header)))
    for i, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise UserError(
                f"{path}: row {i} has {len(row)} fields, expected {len(header)} "
                "(truncated or malformed file)"
            )
        try:
            data[i - 2] = [float(x) for x in row]
        except ValueError:
            bad = next(x for x in row if not _is_float(x))
            raise UserError(f"{path}: row {i}: {bad!r} is not a number") from None
    return header, data


def _checked_log(
    path: Path,
    header: list[str],
    data: np.ndarray,
    required: Iterable[str],
    nan_allowed: Iterable[str],
) -> Log:
    missing = [c for c in required if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} in header {header}")
    if len(set(header)) != len(header):
        raise UserError(f"{path}: duplicated column names in header {header}")
    cols = {name: data[:, j].copy() for j, name in enumerate(header)}
    allowed = set(nan_allowed)
    for name, values in cols.items():
        finite = np.isfinite(values)
        if name not in allowed and not finite.all():
            row = int(np.argmin(finite)) + 2
            raise UserError(
                f"{path}: row {row}: column {name} is {values[row - 2]}, expected a number"
            )
    t = cols.get("t")
    if t is not None and len(t) > 1:
        dt = np.diff(t)
        if (dt <= 0).any():
            row = int(np.argmax(dt <= 0)) + 3
            kind = "duplicated" if dt[row - 3] == 0 else "decreasing"
            raise UserError(f"{path}: row {row}: time {t[row - 2]} s is {kind}; t must increase")
    meta: dict[str, Any] = {}
    side = sidecar_path(path)
    if side.exists():
        try:
            meta = json.loads(side.read_text())
        except json.JSONDecodeError as exc:
            raise UserError(f"{side}: sidecar is not valid JSON ({exc})") from None
    return Log(path=path, columns=cols, metadata=meta)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
