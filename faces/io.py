"""Reading recordings and writing results at the boundary: clear errors, atomic writes."""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import warnings
from pathlib import Path

from sim.files import save_figure, write_atomic  # noqa: F401  (write_atomic re-exported for the faces)

SEPARATORS = {"comma": ",", "semicolon": ";", "tab": "\t", "whitespace": None}


def add_input_arguments(p, many: bool = False) -> None:
    """The recording arguments every file subcommand takes: FILE, --column, --sep, --no-header
    (``many``: one or more FILEs, replicates of one sensor, as a list)."""
    if many:
        p.add_argument("file", nargs="+", help="one recording, or several recordings (replicates) fitted jointly")
    else:
        p.add_argument("file")
    p.add_argument(
        "--column",
        default=None,
        help="header name or 0-based index (default: the only column, else the first that is not a "
        "time stamp: t, time, timestamp or a constant step)",
    )
    p.add_argument("--sep", default="comma", choices=list(SEPARATORS))
    p.add_argument("--no-header", action="store_true", help="the file has no header row")


def read_input(args):
    """The column chosen by :func:`add_input_arguments`' options (no ``--column``: the rule of
    :mod:`faces.columns`), checked by :func:`faces.checks.read_checked`."""
    from faces.checks import read_checked

    return read_checked(args)


def _open_text(path: Path):
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8")
    return open(path, encoding="utf-8", newline="")


def read_column(
    path: str | Path, column: str | int | None = None, *, sep: str | None = ",", header: bool = True
) -> list[float]:
    """One numeric column of a CSV/text file (``.gz`` allowed), as floats.

    ``column`` is a header name or a 0-based index (default: the first column). A cell that is
    not a finite number raises ``ValueError`` naming its row (1-based, as in a spreadsheet) and
    column; nothing is silently dropped.
    """
    path = Path(path)
    if path.suffix == ".npz":
        return _read_npz_column(path, column)
    with _open_text(path) as fh:
        rows = (line.split() for line in fh) if sep is None else csv.reader(fh, delimiter=sep)
        names: list[str] | None = None
        values: list[float] = []
        idx: int | None = None
        for lineno, row in enumerate(rows, start=1):
            if not row or all(not c.strip() for c in row):
                continue
            if header and names is None:
                names = [c.strip() for c in row]
                idx = _column_index(column, names, path)
                continue
            if idx is None:
                idx = _column_index(column, None, path, ncols=len(row))
            if idx >= len(row):
                raise ValueError(f"{path}: row {lineno} has {len(row)} fields; column {idx} is missing")
            cell = row[idx].strip()
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(f"{path}: row {lineno}, column {_label(names, idx)}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}: row {lineno}, column {_label(names, idx)}: {cell!r} is not finite")
            values.append(v)
    if not values:
        raise ValueError(f"{path}: no data rows")
    return values


def _read_npz_column(path: Path, column: str | int | None) -> list[float]:
    """A channel of a dataset's ``.npz`` (arrays ``data`` (n, k) and ``channels`` (k,), see sim/dataset.py)."""
    import numpy as np

    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data, names = z["data"], [str(c) for c in z["channels"]]
    except (KeyError, ValueError, OSError) as err:
        raise ValueError(f"{path}: not a dataset .npz with arrays 'data' and 'channels' ({err})") from None
    idx = _column_index(column, names, path)
    col = data[:, idx].astype(float)
    bad = np.flatnonzero(~np.isfinite(col))
    if bad.size:
        raise ValueError(f"{path}: row {bad[0] + 1}, column {names[idx]!r}: {col[bad[0]]!r} is not finite")
    return col.tolist()


def _label(names, idx):
    return repr(names[idx]) if names else str(idx)


def _column_index(column, names, path, ncols=None) -> int:
    if column is None:
        return 0
    if isinstance(column, int) or (isinstance(column, str) and column.isdigit()):
        i = int(column)
        n = len(names) if names else ncols
        if i >= n:
            raise ValueError(f"{path}: column index {i} out of range (the file has {n} columns)")
        return i
    if names is None:
        raise ValueError(f"{path}: column {column!r} given by name but the file has no header")
    if column not in names:
        raise ValueError(f"{path}: no column {column!r}; the columns are {names}")
    return names.index(column)


def save_figure_atomic(fig, path: str | Path) -> None:
    """A figure of the faces (120 dpi), written by the project's one atomic writer (:func:`sim.files.save_figure`)."""
    save_figure(fig, path, dpi=120)


def dumps(obj) -> str:
    return json.dumps(obj, indent=1, allow_nan=False)


def read_input_array(args):
    """:func:`read_input`: the checked column as a float64 numpy array (what the faces hand to JAX:
    one copy, no list)."""
    return read_input(args)


def read_column_array(path: str | Path, column: str | int | None = None, *, sep: str | None = ",", header: bool = True):
    """:func:`read_column` as a float64 numpy array, parsed by numpy's C reader (``np.loadtxt``).

    Same values and same errors as :func:`read_column`: the header (or, without one, the first data
    row's width) is read by the same code, the rest in one ``np.loadtxt`` pass over the chosen
    column; if that pass fails in any way (a cell that is not a number, a short row, a quoted
    field the C reader does not take) or yields a non-finite value, the file is read again by
    :func:`read_column`, which raises the message naming the row and column (or returns values
    that the C reader could not parse, e.g. Python's ``1_000``). Why: the csv module and
    ``float()`` per cell cost about 1 s per 1e6 rows, ``np.loadtxt`` about 0.15 s.
    """
    import numpy as np

    path = Path(path)
    if path.suffix == ".npz":
        return np.asarray(_read_npz_column(path, column), dtype=np.float64)
    try:
        values = _loadtxt_column(path, column, sep, header)
    except _SlowPath:
        values = None
    if values is None or values.size == 0 or not np.isfinite(values).all():
        values = np.asarray(read_column(path, column, sep=sep, header=header), dtype=np.float64)
    return values


class _SlowPath(Exception):
    """The C reader declined; :func:`read_column` decides (and names the bad cell)."""


def _loadtxt_column(path: Path, column, sep, header):
    import numpy as np

    kw = {"delimiter": sep, "comments": None, "dtype": np.float64, "ndmin": 1}
    if sep is not None:
        kw["quotechar"] = '"'
    with _open_text(path) as fh:
        first = None
        while line := fh.readline():
            row = line.split() if sep is None else next(csv.reader([line], delimiter=sep), [])
            if not row or all(not c.strip() for c in row):
                continue
            if header:
                idx = _column_index(column, [c.strip() for c in row], path)
            else:
                idx = _column_index(column, None, path, ncols=len(row))
                first = line
            break
        else:
            return None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "input contained no data": read_column says so
                out = np.loadtxt(fh, usecols=idx, **kw)
            if first is not None:
                out = np.concatenate([np.loadtxt([first], usecols=idx, **kw), out])
        except (ValueError, IndexError, TypeError):
            raise _SlowPath from None
    return out
