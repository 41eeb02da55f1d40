"""The one boundary of every ``gmwm`` command: expected failures become one line on stderr.

Every subcommand runs inside :func:`run_guarded`. A failure the user can fix (a bad value, a
missing, unreadable or binary file, a folder where a file was expected, a permission, a size that
cannot fit in memory) is printed as ``gmwm: error: ...`` with exit code 2, never a traceback;
Ctrl-C prints ``gmwm: interrupted`` and exits 130 (128 + SIGINT), SIGTERM ``gmwm: terminated``
and 143 (128 + SIGTERM). SIGTERM is turned into an exception so that the ``except BaseException``
clean-ups of :func:`sim.files.open_atomic` and :func:`sim.files.staged_dir` run and no temporary
file or folder is left behind (the default handler kills the process where it stands).

A genuine bug (``TypeError``, ``AssertionError``, ...) still prints its traceback: hiding it would
hide the bug.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator

EXIT_USAGE = 2
EXIT_SIGINT = 128 + signal.SIGINT
EXIT_SIGTERM = 128 + signal.SIGTERM


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM (a ``BaseException``, like ``KeyboardInterrupt``, so
    that ``except Exception`` does not swallow it and ``except BaseException`` clean-ups run)."""


def _on_sigterm(signum, frame):  # noqa: ARG001
    raise Terminated()


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Terminated`; the previous handler comes back after
    (so that an in-process caller, a test, keeps its own). Outside the main thread: no change."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def one_line(text: str) -> str:
    """Messages are one line: newlines (chained reports, YAML errors) become ``; ``."""
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return "; ".join(parts) or "unknown error"


def message(err: BaseException) -> str:
    """The user's message for an expected failure, naming the file or value involved."""
    if isinstance(err, UnicodeDecodeError):
        return f"the input is not UTF-8 text (byte {err.object[err.start : err.start + 1]!r} at offset {err.start})"
    if isinstance(err, MemoryError):
        return "out of memory: " + (one_line(str(err)) if str(err) else "ask for fewer samples or a shorter recording")
    if isinstance(err, FileNotFoundError | FileExistsError):
        return f"{err.filename}: {err.strerror}" if err.filename is not None else one_line(str(err))
    if isinstance(err, OSError):
        what = {
            IsADirectoryError: "is a folder, not a file",
            NotADirectoryError: "is under a file, not a folder",
            PermissionError: "permission denied",
        }
        reason = next((v for k, v in what.items() if isinstance(err, k)), err.strerror or str(err))
        if isinstance(err, PermissionError) and (err.strerror or "").startswith("permission denied ("):
            reason = err.strerror  # our own checks say which option and why
        if err.filename is not None:
            target = f"{err.filename}" + (f" -> {err.filename2}" if err.filename2 else "")
            return f"{target}: {reason}"
        return one_line(str(err)) if str(err) else reason
    return one_line(str(err))


EXPECTED = (ValueError, OSError, MemoryError)
"""Failures the user can fix (``FileNotFoundError``, ``PermissionError``, ``IsADirectoryError``
are ``OSError``; ``UnicodeDecodeError`` is a ``ValueError``)."""


def run_guarded(func: Callable[[], int]) -> int:
    """``func()``'s exit code, or 2/130/143 with a one-line message (see the module docstring)."""
    try:
        with sigterm_raises():
            return int(func() or 0)
    except KeyboardInterrupt:
        print("gmwm: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except Terminated:
        print("gmwm: terminated", file=sys.stderr)
        return EXIT_SIGTERM
    except EXPECTED as err:
        print(f"gmwm: error: {message(err)}", file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as err:  # XLA's out-of-memory (jaxlib's XlaRuntimeError) is a size, not a bug
        if "RESOURCE_EXHAUSTED" not in str(err):
            raise
        first = one_line(str(err)).split("; ")[0]
        print(f"gmwm: error: out of memory on the device ({first}); ask for fewer samples", file=sys.stderr)
        return EXIT_USAGE


def warn(text: str) -> None:
    """A one-line warning on stderr (an option that does nothing, a choice made for the user)."""
    print(f"gmwm: warning: {text}", file=sys.stderr)


def note(text: str) -> None:
    """A one-line note on stderr (stdout stays the result, e.g. exactly one JSON object)."""
    print(f"gmwm: {text}", file=sys.stderr)
