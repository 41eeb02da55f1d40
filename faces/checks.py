"""Checks made before a command's work starts, so that a bad input fails at once, not after
minutes of simulation or fitting: input files, output paths, values, and the memory and disk a
simulation asks for. :func:`precheck` runs them for one parsed command line (``faces.cli.main``
calls it before the subcommand); :func:`read_checked` reads a recording's column with the rule of
:mod:`faces.columns` and refuses series that no noise model can describe.

Every failure is a ``ValueError`` (or ``OSError``) whose message names the value and says what was
expected; :mod:`faces.errors` prints it as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
from pathlib import Path

from faces.errors import note, warn

SNIFF_BYTES = 8192
MIN_SAMPLES = 4
"""The shortest series with one Haar level (``2^1 <= N`` with two coefficients' worth of data)."""
SIM_BYTES_PER_SAMPLE = 8 * 32
"""Memory of ``gmwm simulate`` per sample and IMU, a lower bound: float64 true signals (6), the noise
draw and its intermediates (about 3 x 6), the host copy (6) and the time stamps (1), rounded up."""
RUN_MIN_SAMPLES = 64
"""``gmwm run`` fits the gyro's WN+QN+GM+RW, five parameters: it needs J = floor(log2 N) - 1 >= 5 scales."""
RUN_BYTES_PER_SAMPLE = 8 * 40
"""Memory of ``gmwm run`` per sample: the signals, the six noise channels and the wavelet transforms."""
READ_BYTES_PER_VALUE = 8 * 8
"""Memory per value read, a lower bound: a Python float in a list (32 bytes), its float64 copy on the
device (8) and the wavelet variance's work (about 3 x 8)."""
CSV_BYTES_PER_VALUE = 25
"""Disk per CSV cell written with ``%.17g`` (up to 24 characters and a separator)."""


# --- values -------------------------------------------------------------------------------------


def finite_positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def given(argv: list[str], option: str) -> bool:
    """Whether ``option`` appears on the command line (argparse cannot tell a default from a value)."""
    return any(a == option or a.startswith(option + "=") for a in argv)


# --- files and folders --------------------------------------------------------------------------


def check_input_file(path: str | Path) -> Path:
    """An input recording: exists, is a file (not a folder), is readable, and is text (a ``.gz`` is
    decompressed to look) or a ``.npz``. The reader reports empty files and bad cells itself."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.is_dir():
        raise ValueError(f"{path} is a folder; expected a CSV/text file (or a dataset's .csv/.npz inside it)")
    if not os.access(path, os.R_OK):
        raise PermissionError(13, "permission denied (cannot read it)", str(path))
    if path.suffix == ".npz":
        return path
    if path.suffix == ".gz":
        import gzip

        try:
            with gzip.open(path, "rb") as fh:
                head = fh.read(SNIFF_BYTES)
        except (OSError, EOFError) as err:
            raise ValueError(f"{path}: not a readable gzip file ({err})") from None
    else:
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES)
    try:
        if b"\x00" in head:
            raise UnicodeDecodeError("utf-8", head, head.index(b"\x00"), head.index(b"\x00") + 1, "NUL byte")
        head.decode("utf-8")
    except UnicodeDecodeError as err:
        if err.reason == "unexpected end of data" and err.start >= len(head) - 3:
            return path  # a multi-byte character cut by the sniffing window
        raise ValueError(
            f"{path} is a binary file, not a CSV/text recording (byte {head[err.start : err.start + 1]!r} at "
            f"offset {err.start} is not UTF-8 text)"
        ) from None
    return path


def check_output_file(option: str, path: str | Path | None) -> None:
    """An output file: not a folder, not under a file, in a folder that exists or can be created
    and that this user may write into."""
    if path is None or str(path) == "none":
        return
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option} {path} is a folder; expected a file name")
    _check_parent(option, path)


def check_output_dir(option: str, path: str | Path) -> Path:
    """An output folder: not an existing file, not under a file, creatable and writable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} is an existing file; expected a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(13, f"permission denied ({option}: cannot write into it)", str(path))
        return path
    _check_parent(option, path)
    return path


def _check_parent(option: str, path: Path) -> None:
    parent = path.parent
    while not parent.exists():  # the first ancestor that exists must be a writable folder
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {path} is under {parent}, which is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(13, f"permission denied ({option}: cannot write into {parent})", str(path))
    if path.exists() and not os.access(path, os.W_OK):
        if not os.access(path.parent, os.W_OK):
            raise PermissionError(13, f"permission denied ({option}: cannot replace it)", str(path))


def check_dataset_target(option: str, path: str | Path, force: bool) -> Path:
    """A dataset folder to write: absent, empty, or (with ``--force``) an existing dataset, which is
    replaced whole. A folder that holds other things is never replaced: ``--force`` on ``~`` must
    not delete a home folder."""
    path = check_output_dir(option, path)
    if path.is_dir() and any(path.iterdir()):
        if not (path / "truth.json").is_file():
            raise ValueError(
                f"{option} {path} is a folder that is not empty and holds no truth.json (not a dataset); "
                "choose a new or empty folder"
            )
        if not force:
            raise ValueError(f"{option} {path} already holds a dataset; pass --force to replace it whole")
    return path


# --- memory and disk ----------------------------------------------------------------------------


def available_memory() -> int | None:
    """``MemAvailable`` of /proc/meminfo in bytes (Linux), else physical memory, else ``None``."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _gib(b: float) -> str:
    return f"{b / 2**30:.3g} GiB"


def check_memory(what: str, need: float) -> None:
    avail = available_memory()
    if avail is not None and need > avail:
        raise ValueError(
            f"{what} needs at least {_gib(need)} of memory; {_gib(avail)} is available "
            "(ask for fewer samples or a shorter --duration)"
        )


def check_disk(what: str, folder: Path, need: float) -> None:
    while not folder.exists():
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if need > free:
        raise ValueError(f"{what} writes about {_gib(need)}; {_gib(free)} is free on {folder}")


def check_simulation(out: Path, imu, freq, duration, n, formats: str, clean: bool, scene: str | None) -> None:
    """The size of a simulation against memory and disk, before anything is simulated."""
    from sim.dataset import samples_for
    from sim.imu_spec import load_spec

    finite_positive("--freq", freq)
    finite_positive("--duration", duration)
    spec = load_spec(imu)
    freq = spec.freq if freq is None else freq
    if freq is None:
        return  # the command says a frequency is needed
    try:
        n = samples_for(freq, spec.duration if duration is None and n is None else duration, n)
    except ValueError:
        return  # the command reports the length with its own words
    imus = 1
    if scene is not None:
        try:
            from sim.scene import load_scene

            imus = max(1, len(load_scene(scene).imus))
        except (ValueError, OSError):
            return  # the command reports a bad scene
    what = f"simulating {n:,} samples ({n / freq:g} s at {freq:g} Hz) of {imus} IMU(s)"
    check_memory(what, float(n) * imus * SIM_BYTES_PER_SAMPLE)
    cols = 7 + (6 if clean else 0)
    csv_bytes = float(n) * cols * CSV_BYTES_PER_VALUE if ("csv" in formats or formats == "auto") else 0.0
    npz_bytes = float(n) * cols * 8 if "npz" in formats else 0.0
    if formats == "auto":
        from faces.sim_cmd import AUTO_CSV_ROWS

        csv_bytes = csv_bytes if n <= AUTO_CSV_ROWS else 0.0
        npz_bytes = 0.0 if n <= AUTO_CSV_ROWS else float(n) * cols * 8
    check_disk(what, out, imus * (csv_bytes + npz_bytes))


# --- one command line ---------------------------------------------------------------------------


def _check_recording_args(args: argparse.Namespace, argv: list[str]) -> None:
    files = args.file if isinstance(args.file, list) else [args.file]  # gmwm fit takes replicates
    for f in files:
        check_input_file(f)
    if isinstance(args.file, list) and len(args.file) == 1:
        args.file = args.file[0]  # one file: today's single fit
    freq = getattr(args, "freq", None)
    if freq is not None and not (math.isfinite(freq) and freq > 0):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz, got {freq!r}")
    eff = getattr(args, "eff", None)
    if eff is not None and not 0.0 < eff < 1.0:
        raise ValueError(f"--eff must be a Gaussian efficiency in (0, 1), got {eff!r}")
    if given(argv, "--eff") and not args.robust:
        warn(f"--eff {eff:g} does nothing without --robust (the classic wavelet variance has no efficiency)")
    levels = getattr(args, "levels", None)
    if levels is not None and levels < 1:
        raise ValueError(f"--levels must be a number of scales >= 1, got {levels}")
    for opt in ("out", "plot"):
        check_output_file(f"--{opt}", getattr(args, opt, None))


def precheck(args: argparse.Namespace, argv: list[str]) -> None:
    """The checks of one parsed command line that need no JAX work (see the module docstring)."""
    cmd = args.command
    if cmd in ("fit", "wv", "select"):
        _check_recording_args(args, argv)
        if cmd == "fit":
            if given(argv, "--seed") and args.ci != "bootstrap":
                warn(f"--seed {args.seed} does nothing without --ci bootstrap")
            if given(argv, "--unit") and args.json:
                warn("--unit does nothing with --json (the JSON's units keep ◇ for the signal's unit)")
        if cmd == "select":
            if given(argv, "--seed") and args.criterion != "bootstrap":
                warn(f"--seed {args.seed} does nothing without --criterion bootstrap")
            for opt in ("--unit", "--top"):
                if given(argv, opt) and args.json:
                    warn(f"{opt} does nothing with --json (it shapes the printed report)")
    elif cmd == "simulate":
        if args.seed < 0:
            raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
        out = check_dataset_target("--out", args.out, getattr(args, "force", False))
        check_simulation(out, args.imu, args.freq, args.duration, args.n, args.format, args.clean, args.scene)
    elif cmd == "datasets" and getattr(args, "datasets_command", None) == "generate":
        from sim.imu_spec import library_grades

        if args.name not in library_grades():
            raise ValueError(f"unknown dataset {args.name!r}; the library has {', '.join(library_grades())}")
        if args.seed < 0:
            raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
        out = Path(args.out) if args.out else Path("datasets") / args.name
        out = check_dataset_target("--out", out, getattr(args, "force", False))
        check_simulation(out, args.name, None, args.duration, None, args.format, False, "static_bench")
    elif cmd == "validate":
        check_output_dir("--out", args.out)
        if args.study is not None and Path(args.study).suffix.lower() in (".toml", ".yaml", ".yml", ".json"):
            check_input_file(args.study)
    elif cmd == "bench":
        check_output_file("--out-md", args.out_md)
        check_output_file("--out-png", args.out_png)
        if args.reps < 1:
            raise ValueError(f"--reps must be a number of replications >= 1, got {args.reps}")
    elif cmd == "run":
        if args.n < RUN_MIN_SAMPLES:
            raise ValueError(f"--n must be at least {RUN_MIN_SAMPLES} samples, got {args.n}")
        if args.seed < 0:
            raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
        check_memory(f"gmwm run --n {args.n}", float(args.n) * RUN_BYTES_PER_SAMPLE)


# --- reading a column ---------------------------------------------------------------------------

_SEP_NAMES = {",": "comma", ";": "semicolon", "\t": "tab"}


def sep_hint(path: Path, sep: str | None) -> str:
    """`` (the file looks X-separated: pass --sep X)`` when a line of the file splits on another
    separator than the one given, else ``""``."""
    if path.suffix == ".npz":
        return ""
    from faces.columns import peek

    try:
        names, rows = peek(path, sep, False, nrows=3)
    except (ValueError, OSError):
        return ""
    cells = [c for r in rows for c in r]
    for char, name in _SEP_NAMES.items():
        if char != sep and any(char in c for c in cells):
            return f" (the file looks {name}-separated: pass --sep {name})"
    if sep is not None and any(len(c.split()) > 1 for c in cells):
        return " (the file looks whitespace-separated: pass --sep whitespace)"
    return ""


def read_checked(args: argparse.Namespace):
    """The column chosen by ``--column`` (or by :func:`faces.columns.default_column`, said on stderr
    and written back to ``args.column`` so that the JSON names it), read by
    :func:`faces.io.read_column_array` (a float64 numpy array); refuses fewer than
    :data:`MIN_SAMPLES` values and a constant column
    (its wavelet variance is zero at every scale: no noise model, and no WIC, describes it)."""
    from faces.columns import default_column
    from faces.io import SEPARATORS, read_column_array

    path = check_input_file(args.file)
    check_read_memory(path)
    sep, header = SEPARATORS[args.sep], not args.no_header
    chosen = args.column is None
    if chosen:
        try:
            args.column, msg = default_column(path, sep, header)
        except UnicodeDecodeError:
            raise ValueError(f"{path} is a binary file, not a CSV/text recording") from None
        if msg:
            note(msg)
    try:
        values = read_column_array(path, args.column, sep=sep, header=header)
    except UnicodeDecodeError:
        raise ValueError(f"{path} is a binary file, not a CSV/text recording") from None
    except ValueError as err:
        text = str(err)
        if "is not a number" in text or "is missing" in text or "no column" in text:
            text += sep_hint(path, sep)
        raise ValueError(text) from None
    check_values(path, args.column if args.column is not None else 0, values)
    if not chosen:
        from faces.columns import PEEK_ROWS, constant_step, is_time_name

        if is_time_name(str(args.column)) or constant_step(values[:PEEK_ROWS]):
            warn(
                f"column {args.column!r} of {path.name} looks like a time stamp, not a signal "
                "(named t/time/timestamp or increasing by a constant step)"
            )
    return values


def check_read_memory(path: Path) -> None:
    """A text recording's size against the available memory, before it is read: its lines are
    counted from the average length of the first :data:`SNIFF_BYTES` (a ``.gz`` or ``.npz`` is not
    estimated), at :data:`READ_BYTES_PER_VALUE` each."""
    if path.suffix in (".gz", ".npz"):
        return
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
    lines = max(1, head.count(b"\n"))
    rows = size * lines / max(1, len(head))
    check_memory(f"reading {path} (about {rows:,.0f} rows)", rows * READ_BYTES_PER_VALUE)


def check_values(path, column, values: list[float]) -> None:
    """Refuse fewer than :data:`MIN_SAMPLES` values and a constant series (its wavelet variance is zero
    at every scale: no noise model, and no WIC, describes it)."""
    if len(values) < MIN_SAMPLES:
        raise ValueError(
            f"{path}: column {column!r} has {len(values)} value(s); at least {MIN_SAMPLES} are needed for one Haar scale"
        )
    import numpy as np

    lo, hi = float(np.min(values)), float(np.max(values))
    if lo == hi:
        raise ValueError(
            f"{path}: column {column!r} is constant (every value is {lo!r}): its wavelet variance is "
            "zero at every scale, so there is no noise to model"
        )


def check_chain_range(op, values, column) -> None:
    """A declared chain whose full-scale range is below the recording's own scale (its largest
    absolute value) cannot be the chain the data came through: an error naming both."""
    chain = getattr(op, "chain", None)
    if chain is None or chain.range is None or len(values) == 0:
        return
    import numpy as np

    top = float(np.max(np.abs(values)))
    if top > chain.range * (1.0 + 1e-9):
        raise ValueError(
            f"--chain: the chain's range {chain.range:g} is below the signal's scale: "
            f"{'column ' + repr(column) if column is not None else 'the data'} reach "
            f"max|value| = {top:g} (a recording through this chain stays within +/- {chain.range:g})"
        )
