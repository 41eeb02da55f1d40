"""The app's data layer, free of any web framework so that it can be tested and reused on its own.

Three sources feed the app: a library grade (a synthetic dataset generated on demand at the length
the user asks, cached on disk), a dataset folder (``truth.json`` beside ``imu.csv``/``imu.npz``) and
an uploaded CSV/text file. Every column is read by :func:`faces.io.read_column`, the reader of the
``gmwm`` command, so the page and ``gmwm fit`` see the same numbers and the same row-naming errors.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from faces.io import SEPARATORS, read_column

PREVIEW_ROWS = 5
DEFAULT_LENGTH_S = float(os.environ.get("GMWM_APP_LENGTH_S") or 600.0)
"""Default length of a generated library dataset: long enough for the WV to reach minutes, short
enough to simulate in seconds (the grades' full lengths, 2 to 6 hours, are one field away);
``$GMWM_APP_LENGTH_S`` changes it (the browser tests use a short one)."""

_GEN_LOCK = threading.Lock()  # two sessions asking for the same dataset must not write one folder twice


@dataclass
class Source:
    """A recording the app can read: the file, how to parse it, its columns and what metadata says."""

    label: str
    path: Path
    sep: str = "comma"  # a key of faces.io.SEPARATORS
    header: bool = True
    columns: list[str] = field(default_factory=list)  # header names, or "0", "1", ... without a header
    freq: float | None = None  # from truth.json when there is one
    units: dict[str, str] = field(default_factory=dict)  # per column, when known (library/dataset folders)
    display_name: str | None = None  # what error messages call the file (an upload's own name, not its temp path)

    def read(self, column: str, *, check: bool = False) -> list[float]:
        """One column as floats; ``ValueError`` names the row of a bad cell (and the file by its display name).
        ``check``: also refuse what no noise model fits, as ``gmwm fit`` does (fewer than 4 values, a
        constant column), before any work."""
        from faces.checks import check_values, sep_hint

        try:
            values = read_column(self.path, column, sep=SEPARATORS[self.sep], header=self.header)
            if check:
                check_values(self.path, column, values)  # the checks of gmwm fit: >= 4 values, not constant
            return values
        except UnicodeDecodeError:
            raise ValueError(self._clean(f"{self.path}: not a text file (it is not UTF-8)")) from None
        except ValueError as err:
            text = str(err)
            if "is not a number" in text:
                text += sep_hint(self.path, SEPARATORS[self.sep]).replace("pass --sep", "choose the separator")
            raise ValueError(self._clean(text)) from None

    def _clean(self, msg: str) -> str:
        return msg.replace(str(self.path), self.display_name) if self.display_name else msg

    def default_column(self) -> str | None:
        """The first column that is not a time stamp, by the rule of ``gmwm fit`` (faces/columns.py:
        named t/time/timestamp or increasing by a constant step); the first column when all are."""
        from faces.columns import PEEK_ROWS, choose

        if len(self.columns) <= 1:
            return self.columns[0] if self.columns else None
        try:
            names, rows = source_preview(self, PEEK_ROWS)
            return self.columns[choose(names, rows)[0]]
        except (ValueError, OSError, IndexError):
            cols = [c for c in self.columns if c != "t"]
            return cols[0] if cols else self.columns[0]


def library_dir() -> Path:
    """Where generated library datasets are kept (``$GMWM_APP_DATA``, default ``~/.cache/gmwm/datasets``)."""
    return Path(os.environ.get("GMWM_APP_DATA") or Path.home() / ".cache" / "gmwm" / "datasets")


def library() -> list[dict]:
    """The library's grades: name, title, rate, full length and the gyro/accel models of the truth."""
    from sim.imu_spec import library_grades, load_spec

    out = []
    for name in library_grades():
        s = load_spec(name)
        out.append(
            {
                "name": name,
                "title": s.title,
                "freq": s.freq,
                "duration": s.duration,
                "gyro": s.channel("gyro_x").model,
                "accel": s.channel("accel_x").model,
            }
        )
    return out


def library_folder(name: str, length_s: float, seed: int = 0) -> Path:
    return library_dir() / f"{name}-{length_s:g}s-seed{seed}"


def ensure_library_dataset(name: str, length_s: float, seed: int = 0) -> Path:
    """The folder of grade ``name`` simulated on the static bench for ``length_s`` seconds, generated
    when missing (as ``gmwm datasets generate NAME --duration S --seed K`` would, CSV only). Written
    into a temporary folder and renamed, so a folder that exists is complete."""
    from sim.imu_spec import library_grades

    if name not in library_grades():
        raise ValueError(f"unknown library dataset {name!r}; the library has {', '.join(library_grades())}")
    if not (length_s > 0 and length_s != float("inf")):
        raise ValueError(f"the length must be a finite number of seconds > 0, got {length_s!r}")
    out = library_folder(name, length_s, seed)
    with _GEN_LOCK:
        if (out / "truth.json").exists():
            return out
        from sim.dataset import generate, samples_for
        from sim.imu_spec import load_spec
        from sim.scene import load_scene

        spec = load_spec(name)
        n = samples_for(spec.freq, length_s, None)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}."))
        try:
            generate(
                tmp,
                scene=load_scene("static_bench"),
                imu=spec,
                freq=spec.freq,
                n=n,
                seed=seed,
                formats=("csv",),
                clean=False,
                progress=False,
            )
            os.replace(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return out


def _unit_of(column: str) -> str:
    """The SI unit of a dataset channel (sim/dataset.py writes rad/s and m/s^2)."""
    if column.startswith("gyro"):
        return "rad/s"
    if column.startswith("accel"):
        return "m/s^2"
    return "◇"


def open_folder(folder: str | Path, label: str | None = None) -> Source:
    """A dataset folder: ``truth.json`` (its ``freq``) and the first data file it lists (CSV before NPZ)."""
    folder = Path(folder).expanduser()
    truth_path = folder / "truth.json"
    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder" + (" (it is a file)" if folder.exists() else ""))
    if not os.access(folder, os.R_OK | os.X_OK):
        raise ValueError(f"{folder}: permission denied (cannot read the folder)")
    freq = None
    files: list[str] = []
    if truth_path.exists():
        try:
            truth = json.loads(truth_path.read_text())
            freq = float(truth["freq"]) if truth.get("freq") else None
            files = list(truth.get("files", []))
        except (ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{truth_path}: not a readable truth.json ({err})") from None
    if not files:
        files = sorted(p.name for p in folder.iterdir() if p.suffix in (".csv", ".npz"))
    files.sort(key=lambda f: not f.endswith(".csv"))
    if not files:
        raise ValueError(f"{folder}: no .csv or .npz data file")
    path = folder / files[0]
    from faces.checks import check_input_file
    from faces.errors import message

    try:
        check_input_file(path)  # missing, a folder, unreadable or binary: the message of gmwm fit
    except OSError as err:
        raise ValueError(message(err)) from None
    if path.suffix == ".npz":
        import numpy as np

        try:
            with np.load(path, allow_pickle=False) as z:
                columns = [str(c) for c in z["channels"]]
        except (KeyError, ValueError, OSError) as err:
            raise ValueError(f"{path}: not a dataset .npz with arrays 'data' and 'channels' ({err})") from None
    else:
        columns = preview(path, "comma", True)[0]
    return Source(label or str(folder), path, columns=columns, freq=freq, units={c: _unit_of(c) for c in columns})


def open_library(name: str, length_s: float, seed: int = 0) -> Source:
    folder = ensure_library_dataset(name, length_s, seed)
    return open_folder(folder, label=f"library: {name} ({length_s:g} s, seed {seed})")


def open_upload(path: str | Path, name: str, sep: str, header: bool) -> Source:
    """An uploaded file, parsed with the separator and header the user chose."""
    if sep not in SEPARATORS:
        raise ValueError(f"unknown separator {sep!r}; expected one of {', '.join(SEPARATORS)}")
    src = Source(f"upload: {name}", Path(path), sep=sep, header=header, display_name=name)
    if Path(path).is_dir():
        raise ValueError(f"{name} is a folder; expected a CSV/text file")
    try:
        src.columns = preview(path, sep, header)[0]
    except ValueError as err:
        raise ValueError(src._clean(str(err))) from None
    return src


def preview(path: str | Path, sep: str, header: bool, nrows: int = PREVIEW_ROWS) -> tuple[list[str], list[list[str]]]:
    """Column names and the first ``nrows`` data rows as parsed (cells as text), by the rules of
    :func:`faces.io.read_column`: blank lines skipped, the first row is the header when there is one,
    columns are numbered from 0 when there is none."""
    path = Path(path)
    delim = SEPARATORS[sep]
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows_iter = (line.split() for line in fh) if delim is None else csv.reader(fh, delimiter=delim)
            names: list[str] | None = None
            rows: list[list[str]] = []
            for row in rows_iter:
                if not row or all(not c.strip() for c in row):
                    continue
                if header and names is None:
                    names = [c.strip() for c in row]
                    continue
                rows.append([c.strip() for c in row])
                if len(rows) >= nrows:
                    break
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (it is not UTF-8)") from None
    if names is None:
        names = [str(i) for i in range(max((len(r) for r in rows), default=0))]
    if not names:
        raise ValueError(f"{path}: the file is empty")
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return names, rows


def source_preview(src: Source, nrows: int = PREVIEW_ROWS) -> tuple[list[str], list[list[str]]]:
    """The first rows of any source as the app parses it (an NPZ's rows printed as ``repr`` floats)."""
    if src.path.suffix == ".npz":
        import numpy as np

        with np.load(src.path, allow_pickle=False) as z:
            data = np.asarray(z["data"][:nrows])
        return list(src.columns), [[repr(float(v)) for v in row] for row in data]
    try:
        return preview(src.path, src.sep, src.header, nrows)
    except ValueError as err:
        raise ValueError(src._clean(str(err))) from None
