"""A progress bar on stderr for the long one-shot commands (``gmwm select``, ``gmwm fit``).

The work of a fit or a selection is one compiled XLA call per stage, so the bar advances by
stages (reading, fitting, output) and shows the current stage and the elapsed time, refreshed
once a second by a background thread while a stage runs (XLA releases the GIL). It is tqdm's
bar, written to stderr only when stderr is a terminal (tqdm's ``disable=None``), so pipes, the
``--json`` output and the tests see nothing; ``GMWM_PROGRESS=1`` forces it on, ``0`` off.
"""

from __future__ import annotations

import os
import sys
import threading

_OPEN: list[Stages] = []


def close_all() -> None:
    """Close every open bar (before an error message is printed)."""
    for bar in list(_OPEN):
        bar.close()


class _NoBar:
    """The bar when none is shown (what ``tqdm(disable=True)`` does, without importing tqdm)."""

    disable = True

    def update(self, n: int = 1) -> None:
        pass

    def set_description_str(self, desc: str, refresh: bool = True) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


def _tqdm_bar(desc: str, total: int):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        file=sys.stderr,
        disable=False,
        leave=False,
        bar_format="{desc} [{n}/{total}, {elapsed}]",
    )


class Stages:
    """``bar = Stages("gmwm select", 3); bar.step("reading"); ...; bar.close()`` (or ``with``)."""

    def __init__(self, desc: str, total: int):
        force = os.environ.get("GMWM_PROGRESS")
        disable = None if force is None else force in ("0", "", "off", "no")
        if disable is None:  # tqdm's rule for disable=None: no bar unless stderr is a terminal
            disable = not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
        # No bar: tqdm is not even imported (its import and its multiprocessing lock cost a
        # one-shot command about 0.05 s of CPU for nothing).
        self._bar = _NoBar() if disable else _tqdm_bar(desc, total)
        self._desc = desc
        self._started = False
        self._stop = threading.Event()
        self._thread = None
        if not self._bar.disable:
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()
        _OPEN.append(self)

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            self._bar.refresh()

    def step(self, what: str) -> None:
        """Start stage ``what`` (the previous one, if any, is done)."""
        if self._started:
            self._bar.update(1)
        self._started = True
        self._bar.set_description_str(f"{self._desc}: {what}", refresh=True)

    def __enter__(self) -> Stages:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self not in _OPEN:
            return
        _OPEN.remove(self)
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._bar.close()
