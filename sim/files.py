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
