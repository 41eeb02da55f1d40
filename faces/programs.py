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


def code_fingerprint() -> str:
    """The SHA-256 of the code a program is traced from (every ``.py`` file of ``estimator``, ``sim``,
    ``faces``) and of the library versions (jax, jaxlib, equinox, optimistix, lineax); see the module
    docstring."""
    return _code_fingerprint()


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


def preload_lapack() -> None:
    """Load scipy's ``cython_blas`` and ``cython_lapack`` extension modules without importing
    ``scipy.linalg`` itself.

    Why: on the CPU, calling a stored (``jax.export``) program initialises jaxlib's LAPACK
    kernels, which takes their function pointers from those two modules
    (``import scipy.linalg.cython_blas``). That import first runs ``scipy/linalg/__init__.py``,
    which imports all of ``scipy.linalg`` (array-API helpers, f2py, ...): about 0.3-0.45 s of CPU
    of a one-shot ``gmwm fit``, for two modules that take 0.03 s on their own. They are loaded by
    file under their full names, so jaxlib's import finds them in ``sys.modules``; a later
    ``import scipy.linalg`` runs its ``__init__`` as usual and reuses them. Any failure leaves the
    ordinary import path to jaxlib (nothing is lost but the time)."""
    import importlib.util
    import sys

    if "scipy.linalg" in sys.modules or "scipy.linalg.cython_lapack" in sys.modules:
        return
    try:
        spec = importlib.util.find_spec("scipy")
        folder = Path(next(iter(spec.submodule_search_locations))) / "linalg"
        loaded = {}
        for name in ("cython_blas", "cython_lapack"):
            (path,) = folder.glob(f"{name}.*.so")
            full = f"scipy.linalg.{name}"
            mspec = importlib.util.spec_from_file_location(full, path)
            module = importlib.util.module_from_spec(mspec)
            mspec.loader.exec_module(module)
            loaded[full] = module
    except Exception:  # another layout of scipy: jaxlib imports it the ordinary way
        return
    sys.modules.update(loaded)


def _device_array(arr):
    """A numpy array (or scalar) as a JAX array by ``jax.device_put``: the same values as
    ``jnp.asarray`` without the small compiled copy program that ``jnp.asarray`` runs (one
    fewer program to trace and load in a one-shot process)."""
    import jax

    return jax.device_put(arr)


def fit_report(x, model: str, freq: float, **options):
    """``(result, kf, rho1)``: :func:`fit`'s result, its KF table (``result.kf()``) and the lag-one
    autocorrelation of the series (``estimator.chain.lag_one``; None below 64 samples), all from
    one stored program.

    Why: a one-shot ``gmwm fit`` otherwise runs about 25 small eager JAX operations after the fit
    (the KF table, the frequency checks inside it, the lag-one diagnostic), each traced, lowered
    and loaded from the compilation cache in the process: about 0.3-0.5 s of CPU. Inside the
    program they are the same XLA operations on the same inputs (the same float64 values:
    ``tests/faces/test_programs.py``). A KF value that is not finite (which the eager path would
    report with its own error) sends the call to the eager path; so does a series that
    :func:`fit` would not hand to a stored program.
    """
    import numpy as np

    from estimator.chain import lag_one, lag_one_core
    from estimator.gmwm import fit as gmwm_fit

    arr = np.asarray(x)
    good_freq = isinstance(freq, int | float) and math.isfinite(freq) and freq > 0
    plain = not enabled() or not good_freq or arr.ndim != 1 or not np.issubdtype(arr.dtype, np.floating)
    with_rho = arr.ndim == 1 and arr.shape[0] >= 64
    if plain or not np.isfinite(arr).all():
        result = fit(x, model, freq, **options)
        return result, result.kf(), lag_one(arr) if with_rho else None
    opts = tuple(sorted(options.items()))

    def program(series, f):
        result = gmwm_fit(series, model, f, **options)
        return result, result.kf(), lag_one_core(series) if with_rho else None

    preload_lapack()
    result, kf, rho1 = call(
        program, "faces.programs.fit_report", (model, opts, with_rho), _device_array(arr), _device_array(np.float64(freq))
    )
    kf = [{k: float(v) for k, v in row.items()} for row in kf]
    if not all(math.isfinite(v) for row in kf for v in row.values()):
        return result, result.kf(), None if rho1 is None else float(rho1)
    return result, kf, None if rho1 is None else float(rho1)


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
