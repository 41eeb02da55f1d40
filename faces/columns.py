"""Which column a command reads when ``--column`` is not given, and the checks of what it read.

The rule (:func:`default_column`): a file with one column uses it; with several, the first column
that is not a time stamp is used and stderr says which; when every column looks like a time stamp
the command refuses and lists the columns. A column is a time stamp when its header is ``t``,
``time`` or ``timestamp`` (any case), or when its first rows increase by a constant step (a sample
index, or times written as ``k / freq``): ``d_k = x_{k+1} - x_k > 0`` with
``max |d_k - d_1| <= 1e-6 |d_1|`` over the first :data:`PEEK_ROWS` rows (at least 3 of them). A
noise recording never passes that test, so a signal is never mistaken for time; the old rule (the
first column) fitted our own datasets' ``t``.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
from pathlib import Path

TIME_NAMES = ("t", "time", "timestamp")
PEEK_ROWS = 64
STEP_RTOL = 1e-6


def is_time_name(name: str) -> bool:
    return name.strip().lower() in TIME_NAMES


def constant_step(values: list[float]) -> bool:
    """True when ``values`` (at least 3) increase by one constant step (see the module docstring)."""
    if len(values) < 3 or not all(math.isfinite(v) for v in values):
        return False
    d = [b - a for a, b in zip(values, values[1:], strict=False)]
    return d[0] > 0 and max(abs(x - d[0]) for x in d) <= STEP_RTOL * d[0]


def _floats(cells: list[str]) -> list[float] | None:
    try:
        return [float(c) for c in cells]
    except ValueError:
        return None


def choose(names: list[str], rows: list[list[str]]) -> tuple[int, list[str]]:
    """The index of the column to read among ``names`` (header names, or ``"0"``, ``"1"``, ... without
    a header) given the first ``rows`` (cells as text), and the columns skipped as time stamps.
    ``ValueError`` when every column is a time stamp."""
    if len(names) <= 1:
        return 0, []
    skipped = []
    for i, name in enumerate(names):
        cells = [r[i].strip() for r in rows if i < len(r)]
        values = _floats(cells)
        if is_time_name(name) or (values is not None and constant_step(values)):
            skipped.append(name)
            continue
        return i, skipped
    raise ValueError(
        f"every column looks like a time stamp ({', '.join(repr(n) for n in names)}); "
        "pass --column NAME (or a 0-based index)"
    )


def peek(path: Path, sep: str | None, header: bool, nrows: int = PEEK_ROWS) -> tuple[list[str], list[list[str]]]:
    """The header (or ``"0"``, ``"1"``, ...) and the first ``nrows`` data rows of a text file, parsed as
    :func:`faces.io.read_column` parses them (blank lines skipped); a dataset ``.npz``'s channels."""
    if path.suffix == ".npz":
        import numpy as np

        try:
            with np.load(path, allow_pickle=False) as z:
                names = [str(c) for c in z["channels"]]
                rows = [[repr(float(v)) for v in row] for row in np.asarray(z["data"][:nrows])]
        except (KeyError, ValueError, OSError) as err:
            raise ValueError(f"{path}: not a dataset .npz with arrays 'data' and 'channels' ({err})") from None
        return names, rows
    raw = gzip.open(path, "rb") if path.suffix == ".gz" else open(path, "rb")
    with io.TextIOWrapper(raw, encoding="utf-8", newline="") as fh:
        lines = (line.split() for line in fh) if sep is None else csv.reader(fh, delimiter=sep)
        names: list[str] | None = None
        rows: list[list[str]] = []
        for row in lines:
            if not row or all(not c.strip() for c in row):
                continue
            if header and names is None:
                names = [c.strip() for c in row]
                continue
            rows.append(row)
            if len(rows) >= nrows:
                break
    if names is None:
        names = [str(i) for i in range(len(rows[0]) if rows else 0)]
    return names, rows


def default_column(path: Path, sep: str | None, header: bool) -> tuple[str | int | None, str | None]:
    """The column to read when none is given (the module's rule) and the note to print, or ``None``
    for both when the file is empty (the reader then says so)."""
    names, rows = peek(path, sep, header)
    if not names:
        return None, None
    i, skipped = choose(names, rows)
    col: str | int = names[i] if header or path.suffix == ".npz" else i
    if len(names) == 1:
        return col, None
    why = f"skipped {', '.join(repr(s) for s in skipped)} as time stamps" if skipped else "the first column"
    return col, (
        f"no --column given: reading column {col!r} of {path.name} ({why}; columns: "
        f"{', '.join(names)}; pass --column to choose)"
    )
