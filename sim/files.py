"""Writing outputs: never a half-written file. Everything goes to a temporary file in the same
folder and is renamed into place once complete (a rename is atomic on one file system).

This is the project's one atomic writer and its one permission policy: a finished file gets the
permissions of a plain ``open`` (``0o666`` less the umask), never the ``0o600`` of the temporary
file. Text (:func:`write_atomic`), binary streams (:func:`open_atomic`) and figures
(:func:`save_figure`) all go through :func:`open_atomic`; the faces and the validation reports call
these, so they write files the same way."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w") -> Iterator[IO]:
    """``with open_atomic(p, "wb") as fh: ...`` writes ``p`` only if the block completes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": ""})) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`open_atomic`)."""
    with open_atomic(path, "w") as fh:
        fh.write(text)


def save_figure(fig, path: str | Path, *, dpi: int = 120) -> None:
    """Save a matplotlib figure atomically (see :func:`open_atomic`), in the format of the path's
    suffix (``.png``, ``.pdf``, ``.svg``), cropped to its contents. matplotlib is not imported here:
    ``fig`` brings it."""
    path = Path(path)
    with open_atomic(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", dpi=dpi, bbox_inches="tight")


def read_config(path: Path):
    """A configuration file parsed by its suffix (``.json``, ``.toml``, ``.yaml``/``.yml``); a
    syntax error raises ``ValueError`` naming the file and the format."""
    text = path.read_text()
    suffix = path.suffix.lower()
    try:
        if suffix == ".json":
            import json

            return json.loads(text)
        if suffix == ".toml":
            import tomllib

            return tomllib.loads(text)
        import yaml

        return yaml.safe_load(text)
    except Exception as err:
        raise ValueError(f"{path}: not valid {path.suffix[1:].upper()}: {err}") from err


RENAME_EXCHANGE = 2
"""``renameat2`` flag (Linux >= 3.15): swap two paths in one atomic step."""


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system or the file system cannot, and the caller falls back to two renames."""
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), RENAME_EXCHANGE) == 0


@contextlib.contextmanager
def staged_dir(path: str | Path, *, replace: bool = False) -> Iterator[Path]:
    """``with staged_dir(out) as tmp: write everything into tmp`` makes ``out`` complete or absent.

    The block writes into a new hidden sibling folder (same file system); when it completes, the
    folder is renamed to ``path``. An existing non-empty ``path`` is replaced only with
    ``replace=True``, whole: the two folders are swapped atomically (``renameat2``; elsewhere two
    renames, with a moment where ``path`` is absent, never mixed), then the old one is removed, so
    no file of the old folder survives beside the new ones. If the block fails or is interrupted
    (``KeyboardInterrupt``, or SIGTERM made an exception by :mod:`faces.errors`), the temporary
    folder is removed and ``path`` is left as it was.
    """
    import shutil

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FileExistsError(17, "exists and is not a folder", str(path))
    if path.is_dir() and any(path.iterdir()) and not replace:
        raise FileExistsError(17, "exists and is not empty (pass replace=True to replace it)", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    old: Path | None = None
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp creates 0700
        if not path.exists():
            os.rename(tmp, path)
        elif _exchange(tmp, path):
            old = tmp  # tmp now holds the old folder
        else:
            old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".old"))
            os.rmdir(old)
            os.rename(path, old)
            try:
                os.rename(tmp, path)
            except BaseException:
                os.rename(old, path)  # put the old one back
                old = None
                raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        try:
            shutil.rmtree(old, ignore_errors=True)
        except BaseException:  # a signal while removing the old folder: finish, then stop
            shutil.rmtree(old, ignore_errors=True)
            raise
