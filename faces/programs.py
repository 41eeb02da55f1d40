"""Compiled programs kept between ``gmwm`` processes, so that a one-shot command loads instead of
tracing.

JAX's persistent compilation cache (``jax_compilation_cache_dir``) skips XLA's compile, but a
process must still trace and lower the program to compute the cache key: for ``gmwm fit`` at
2^20 samples that was about 1.8 s of the 2.4 s a warm process spent in the fit. This module
keeps the *traced* program (``jax.export``: its StableHLO, input and output shapes) under a key
built from everything it depends on; a warm process calls it without tracing, and its compile is
then an ordinary hit of JAX's persistent cache (the same executable, so the same numbers):

- the call: the function's name and its static arguments (model string, levels, robust, eff,
  weighting, ...), the shapes and dtypes of its array arguments;
- the code: a SHA-256 of every ``.py`` file of the packages the program is traced from
  (``estimator``, ``sim``, ``faces``), and the versions of jax, jaxlib, equinox, optimistix, lineax
  (so the export's custom calls, e.g. LAPACK's, need no cross-version guarantee: all are allowed);
- the machine: the backend's platform and version and the device kind.

A changed file, a new version or another machine gives another key; an entry that fails to load
is ignored and rewritten. Entries live in ``$GMWM_CACHE_DIR/programs`` (default
``~/.cache/gmwm/jax/programs``), one pickle each (the ``Exported`` object less its VJP closure,
which does not pickle; ``Exported.serialize`` would need the ``flatbuffers`` package), written
atomically. ``GMWM_PROGRAM_CACHE=0`` turns the store off (the plain jit path then runs).

Why not ``jax.experimental.serialize_executable`` (no lowering either): in jaxlib 0.10 an
executable deserialized that way on the CPU fails at random ("Function ..._fusion not found",
or a segmentation fault when the next program compiles), the bug of jax-ml/jax#28908.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import pickle
from pathlib import Path

PACKAGES = ("estimator", "sim", "faces")
LIBRARIES = ("jax", "jaxlib", "equinox", "optimistix", "lineax")
FORMAT = 1


def cache_dir() -> Path:
    """Where the executables are kept (beside JAX's compilation cache)."""
    base = os.environ.get("GMWM_CACHE_DIR") or str(Path.home() / ".cache" / "gmwm" / "jax")
    return Path(base) / "programs"


def enabled() -> bool:
    return os.environ.get("GMWM_PROGRAM_CACHE", "1") not in ("0", "", "off", "no")


@functools.cache
def _code_fingerprint() -> str:
    import importlib.metadata as md
    import importlib.util

    h = hashlib.sha256(f"format {FORMAT}".encode())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib}=={md.version(lib)};".encode())
        except md.PackageNotFoundError:
            h.update(f"{lib}==?;".encode())
    for pkg in PACKAGES:
        spec = importlib.util.find_spec(pkg)
        root = Path(next(iter(spec.submodule_search_locations)))
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


@functools.cache
def _machine_fingerprint() -> str:
    import platform

    import jax

    dev = jax.devices()[0]
    client = dev.client
    parts = [platform.machine(), client.platform, str(client.platform_version), dev.device_kind, str(len(jax.devices()))]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()


def _key(name: str, static: tuple, arrays: tuple) -> str:
    sig = [(tuple(a.shape), str(a.dtype)) for a in arrays]
    text = repr((name, static, sig, _code_fingerprint(), _machine_fingerprint()))
    return hashlib.sha256(text.encode()).hexdigest()


def call(fun, name: str, static: tuple, *arrays):
    """``jax.jit(fun)(*arrays)``, its traced program loaded from the store when there is one.

    ``fun`` takes only arrays (everything static is closed over and named in ``static``, a tuple
    of plain values whose ``repr`` identifies it) and returns a pytree of arrays (an equinox
    module is fine); ``name`` names the function. A first call traces, stores and runs; later
    processes load and run (no tracing; the compile is a hit of JAX's persistent cache when that
    is on). Only a successful trace is stored, so a call whose static arguments fail a check at
    trace time is never served from the store.
    """
    import jax

    if not enabled():
        return jax.jit(fun)(*arrays)
    program, _ = load_or_export(fun, name, static, *arrays)
    return program(*arrays)


def load_or_export(fun, name: str, static: tuple, *arrays):
    """``(program, how)``: :func:`call`'s program, a function of the arrays, loaded from the store
    (``how == "loaded"``) or traced now and stored (``"traced"``)."""
    path = cache_dir() / f"{_key(name, static, arrays)}.pkl"
    entry, how = _load(path), "loaded"
    if entry is None:
        entry, how = _export(fun, arrays), "traced"
        _store(path, entry)
    exported, treedef = entry

    def program(*args):
        return treedef.unflatten(exported.call(*args))

    return program, how


def _export(fun, arrays):
    import jax

    trees = []

    def flat(*args):
        leaves, treedef = jax.tree.flatten(fun(*args))
        trees.append(treedef)
        return leaves

    allow_all = [jax.export.DisabledSafetyCheck.custom_call("ALL")]  # same versions only: see the key
    exported = jax.export.export(jax.jit(flat), disabled_checks=allow_all)(*arrays)
    return exported, trees[-1]


def _load(path: Path):
    if not path.exists():
        return None
    try:
        import jax

        with open(path, "rb") as fh:
            exported, skeleton = pickle.load(fh)
        return exported, jax.tree.structure(skeleton)
    except Exception:  # a stale or broken entry: trace again and overwrite it
        return None


def _store(path: Path, entry) -> None:
    import dataclasses

    exported, treedef = entry
    try:
        # Tree definitions do not pickle reliably (equinox's field sentinels lose their identity);
        # the pytree itself does, with integers as leaves, and gives the definition back.
        skeleton = treedef.unflatten(list(range(treedef.num_leaves)))
        blob = pickle.dumps((dataclasses.replace(exported, _get_vjp=None), skeleton), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # a program that does not pickle: it runs, nothing is kept
        return
    from sim.files import open_atomic

    try:
        with open_atomic(path, "wb") as fh:
            fh.write(blob)
    except OSError:  # a read-only or full cache folder costs the next process a trace, nothing else
        pass


def fit(x, model: str, freq: float, **options):
    """``estimator.gmwm.fit(x, model, freq, **options)`` for a series ``x`` (numpy or JAX, 1-D),
    through :func:`call`: the same result, bit for bit, without tracing in a warm process.

    The checks that ``fit`` makes on concrete values at run time (a 1-D, finite series) are made
    here first: a series that fails them goes to ``fit`` itself, which raises its own message.
    The static checks (model string, levels against N, weighting) run when the program is traced,
    so a stored program has passed them for exactly these static arguments.
    """
    import jax.numpy as jnp
    import numpy as np

    from estimator.gmwm import fit as gmwm_fit

    arr = np.asarray(x)
    good_freq = isinstance(freq, int | float) and math.isfinite(freq) and freq > 0
    plain = not enabled() or not good_freq or arr.ndim != 1 or not np.issubdtype(arr.dtype, np.floating)
    if plain or not np.isfinite(arr).all():
        return gmwm_fit(jnp.asarray(x), model, freq, **options)
    opts = tuple(sorted(options.items()))

    def program(series, f):
        return gmwm_fit(series, model, f, **options)

    return call(program, "estimator.gmwm.fit", (model, opts), jnp.asarray(arr), jnp.asarray(freq, dtype=jnp.float64))
