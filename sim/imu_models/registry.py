"""The registry of noise processes: every list of process kinds in the testbed derives from it.

A process is a :class:`~sim.imu_models.NoiseProcess` subclass in a file of its own in this package,
made known with the :func:`register` decorator::

    @register
    class Flicker(NoiseProcess):
        kind: ClassVar[str] = "FN"
        order: ClassVar[int] = 35
        ...

Every module of ``sim/imu_models/`` is imported with the package, so that file is all a new process
needs: model strings (:func:`sim.imu_models.parse_model`), IMU specifications, the estimator's
intervals and selection candidates, the app's model boxes and help cards, the study tables and the
reports all read :data:`PROCESSES`. :func:`registered` registers a process for the span of a
``with`` block (tests).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from ._base import NoiseProcess

PROCESSES: dict[str, type[NoiseProcess]] = {}
"""Process classes by their model-string name, in canonical order (by ``order``)."""
ON_CHANGE: list[Callable[[], None]] = []
"""Called after every change of the registry (the estimator clears its cached layouts there)."""


def register(cls: type[NoiseProcess]) -> type[NoiseProcess]:
    """Add ``cls`` to :data:`PROCESSES` (a class decorator); the registry stays sorted by ``order``.

    Raises ``ValueError`` if the kind is taken by another class, is not an upper-case name (it is
    read from model strings, where ``+``, ``*`` and digits have a meaning) or if its parameters
    are incomplete."""
    kind = getattr(cls, "kind", None)
    if not (isinstance(kind, str) and kind.isalpha() and kind.isupper()):
        raise ValueError(f"a process kind must be an upper-case name such as 'WN', got {kind!r} for {cls.__name__}")
    if kind in PROCESSES and PROCESSES[kind] is not cls:
        raise ValueError(f"process kind {kind!r} is already registered by {PROCESSES[kind].__name__}")
    for attr in ("order", "title", "summary", "param_units", "kf_units", "help_card"):
        if not hasattr(cls, attr):
            raise ValueError(f"process {kind}: {cls.__name__} must declare {attr!r}")
    missing = [n for n in list(cls.param_links) + list(cls.kf_links) if n not in cls.param_units and n not in cls.kf_units]
    if missing:
        raise ValueError(f"process {kind}: links given for unknown parameters {missing}")
    PROCESSES[kind] = cls
    ordered = sorted(PROCESSES.values(), key=lambda c: (c.order, c.kind))
    PROCESSES.clear()
    PROCESSES.update((c.kind, c) for c in ordered)
    _changed()
    return cls


def unregister(kind: str) -> None:
    """Remove ``kind`` from :data:`PROCESSES` (and the estimator's cached layouts of it)."""
    PROCESSES.pop(kind, None)
    _changed()


@contextlib.contextmanager
def registered(cls: type[NoiseProcess]) -> Iterator[type[NoiseProcess]]:
    """``with registered(Toy): ...``: ``Toy`` is a registered process inside the block only."""
    register(cls)
    try:
        yield cls
    finally:
        unregister(cls.kind)


def _changed() -> None:
    for hook in ON_CHANGE:
        hook()


def kinds() -> tuple[str, ...]:
    """The registered kinds in canonical order."""
    return tuple(PROCESSES)


def single_kinds() -> tuple[str, ...]:
    """The kinds that may appear at most once in a model."""
    return tuple(k for k, c in PROCESSES.items() if not c.repeatable)
