"""The plain one-shot ``gmwm fit`` (one CSV column, ``--model``, no ``--ci``/``--chain``/``--scales``/
``--plot``, GMWM), served without importing JAX when its compiled program is stored.

Why (issue 18, aim 1): in a warm process the fit itself is about 0.3 s of CPU, but ``import jax`` cost
0.5-0.7 s, equinox and the estimator 0.2-0.45 s, and calling the stored ``jax.export`` program another
0.3 s of lowering (an MLIR context, the inlined module, the compilation cache's key) before XLA:CPU
loaded the executable. Here the executable itself is stored, and a warm process needs only
``jaxlib``'s C++ client (0.03-0.07 s to import):

- **key** (one file per program, ``$GMWM_CACHE_DIR/programs/oneshot-KEY.pkl``): the model string, the
  options (robust, eff, weighting, levels), N and the dtype, whether the lag-one diagnostic is
  computed, a SHA-256 of every ``.py`` file of ``estimator``, ``sim`` and ``faces`` and the versions of
  jax, jaxlib, equinox, optimistix, lineax (:func:`faces.programs.code_fingerprint`), and the machine
  (CPU model and flags, ``XLA_FLAGS``, ``JAX_PLATFORMS``, the XLA client's platform version). A changed
  file, library, machine or flag is another key, so a stale program is never loaded.
- **entry**: the XLA executable (``LoadedExecutable.serialize``, as JAX's persistent cache keeps it),
  its compile options, the shapes and dtypes of its outputs (the leaves of ``(fit, fit.kf(),
  lag_one)``), and where in them each number of the JSON object is, with the object's static values
  (kinds, units, ``dof``, ...).
- **warm** (:func:`_run_stored`): the executable is deserialised by the CPU client with its compile
  options (as JAX's cache does), called on the column (``batched_device_put``, no copy), and its
  outputs read by DLPack; :func:`object_from_outputs` builds the JSON object from them and
  :func:`notes` adds the diagnostics of ``estimator.chain.honest_notes``.
- **cold** (:func:`_run_traced`): the program is traced (inside
  ``estimator.wavelet_variance.without_intervals``: the WV intervals, which the object never holds, are
  not computed, so no eager chi-square programs compile) and compiled by JAX once (``jax.jit``), run,
  and its outputs unflattened into the :class:`estimator.gmwm.GMWMFit`; the object is made by the
  estimator's own code (``estimator.report.fit_object``, ``estimator.chain.honest_notes``). The entry
  is written only when :func:`object_from_outputs` and :func:`notes` give that very object, byte for
  byte; otherwise nothing is stored and every run takes the cold path (slower, never different).

Anything unexpected in the warm path (an entry that does not load, an XLA error) falls back to the cold
path, which rewrites the entry. ``GMWM_PROGRAM_CACHE=0`` turns the store off (the cold path then runs
every time and stores nothing). The executable is for the CPU: nothing is stored when JAX's default
device is not a CPU, or when a JAX plugin (a GPU) is installed.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import sys
from pathlib import Path

from faces.jaxlib_runtime import CompileCapture, run_executable

FORMAT = 1
MARK = None
"""A callback ``MARK(name)`` called between the warm path's stages (``faces/stage_timer.py`` sets it)."""


def _mark(name: str) -> None:
    if MARK is not None:
        MARK(name)


def plain(args) -> bool:
    """Whether ``gmwm fit ARGS`` is the plain fit that this module serves."""
    files = args.file if isinstance(args.file, list) else [args.file]
    return (
        len(files) == 1
        and getattr(args, "method", "gmwm") == "gmwm"
        and args.ci is None
        and args.B is None
        and getattr(args, "chain", None) is None
        and getattr(args, "scales", None) is None
        and args.plot is None
    )


def _enabled() -> bool:
    from faces.programs import enabled

    return enabled()


def _folder() -> Path:
    from faces.programs import cache_dir

    return cache_dir()


def _machine() -> str:
    """The CPU (model name and flags: XLA:CPU compiles for the host's features), the flags that change
    XLA's compile, and jaxlib's version."""
    import platform

    from jaxlib import version

    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            cpu = [ln for ln in fh.read().splitlines() if ln.startswith(("model name", "flags"))][:2]
    except OSError:
        cpu = [platform.processor()]
    env = [os.environ.get(k, "") for k in ("XLA_FLAGS", "JAX_PLATFORMS", "JAX_ENABLE_X64", "JAX_NUM_CPU_DEVICES")]
    return repr((platform.machine(), cpu, env, version.__version__))


def _key(model: str, options: dict, n: int, with_rho: bool) -> str:
    from faces.programs import code_fingerprint

    text = repr((FORMAT, model, tuple(sorted(options.items())), n, "float64", with_rho, code_fingerprint(), _machine()))
    return hashlib.sha256(text.encode()).hexdigest()


def _model_file(model: str) -> Path:
    """A marker that ``model`` passed ``sim.imu_models.parse_model`` with this code (it holds the number
    of terms), so that a warm process checks the model string before reading the file without
    importing the models; a string that never passed has none."""
    from faces.programs import code_fingerprint

    return _folder() / f"oneshot-model-{hashlib.sha256(repr((model, code_fingerprint())).encode()).hexdigest()}.txt"


def n_terms(model: str) -> int:
    """The number of terms of ``model`` (``len(parse_model(model))``), a bad string raising
    ``parse_model``'s own message; from the marker file when there is one (no JAX import)."""
    if _enabled() and _no_plugin():
        try:
            return int(_model_file(model).read_text())
        except (OSError, ValueError):
            pass
    from sim.imu_models import parse_model

    return len(parse_model(model))


def _no_plugin() -> bool:
    """No JAX accelerator plugin is installed (JAX would then not run on the CPU)."""
    import importlib.util

    return importlib.util.find_spec("jax_plugins") is None and importlib.util.find_spec("jax_cuda12_plugin") is None


def run_plain(args) -> int:
    """``gmwm fit`` for the plain case (:func:`plain`): the stages, errors and output of
    ``faces.fit_cmd.run``; the fit from the stored executable when there is one."""
    from faces.fit_cmd import not_converged_reason
    from faces.io import dumps, read_input_array, write_atomic
    from faces.progress import Stages

    terms = n_terms(args.model)  # a bad model string fails before the file is read
    if isinstance(args.file, list):
        args.file = args.file[0]
    bar = Stages("gmwm fit", 3)
    bar.step(f"reading {args.file}")
    values = read_input_array(args)
    bar.step(f"fitting {args.model} to N = {values.shape[0]} (all {2**terms - 1} sub-models)")
    options = dict(robust=args.robust, eff=args.eff, weighting=args.weighting, levels=args.levels)
    obj, result = None, None
    stored = _enabled() and _no_plugin() and values.ndim == 1 and bool(_all_finite(values))
    with_rho = values.shape[0] >= 64
    if stored:
        path = _folder() / f"oneshot-{_key(args.model, options, values.shape[0], with_rho)}.pkl"
        obj = _run_stored(path, values, args.freq, str(args.file), args.column)
    if obj is None:
        obj, result = _run_traced(args, values, options, with_rho, path if stored else None)
    bar.step("output")
    text = dumps(obj)
    bar.close()
    if not obj["converged"]:
        print(f"gmwm: warning: {not_converged_reason(obj)}", file=sys.stderr)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        from faces.fit_cmd import summary

        print(summary(result, args.unit, obj))
    return 0


def _all_finite(values) -> bool:
    import numpy as np

    return np.isfinite(values).all()


# --- the warm path: jaxlib only ------------------------------------------------------------------


def _run_stored(path: Path, values, freq: float, file: str, column):
    """The JSON object from the stored executable at ``path``; None when there is none or it fails."""
    try:
        with open(path, "rb") as fh:
            entry = pickle.load(fh)
        if entry.get("format") != FORMAT:
            return None
    except Exception:  # no entry, or a broken one: the cold path writes it again
        return None
    try:
        outs = run_executable(entry, values, freq, _mark)
    except Exception:  # an executable that does not load here: set aside, never written again
        try:
            path.replace(path.with_suffix(".failed"))
        except OSError:
            pass
        return None
    _mark("fit: run (stored executable)")
    obj = notes(object_from_outputs(entry["meta"], outs, file, column), freq, entry["meta"]["rho1"], outs, len(values))
    _mark("fit: JSON object")
    return obj


def object_from_outputs(meta: dict, outs: list, file: str, column) -> dict:
    """The JSON object of ``gmwm fit --json`` from the program's outputs: what
    ``estimator.report.fit_object`` makes of the fit (``GMWMFit.fit_dict``, ``estimator.core.components_json``),
    with the numbers taken from ``outs`` at the positions ``meta`` records and the static values from
    ``meta``. Checked against the estimator's object before an entry is stored."""
    edges = outs[meta["at_boundary"]].tolist()
    comps = [
        {
            "kind": c["kind"],
            "estimated": {k: float(outs[i]) for k, i in c["estimated"]},
            "kf": {k: float(outs[i]) for k, i in c["kf"]},
            "units": dict(c["units"]),
            "at_boundary": bool(edge),
        }
        for c, edge in zip(meta["components"], edges, strict=True)
    ]
    p_value = float(outs[meta["p_value"]])
    obj = {
        "model": meta["model"],
        "freq": float(outs[meta["freq"]]),
        "n": meta["n"],
        "levels": meta["levels"],
        "robust": meta["robust"],
        "weighting": meta["weighting"],
        "objective": float(outs[meta["objective"]]),
        "dof": meta["dof"],
        "p_value": p_value if math.isfinite(p_value) else None,
        "converged": bool(outs[meta["converged"]]),
        "num_steps": int(outs[meta["num_steps"]]),
        "components": comps,
    }
    return obj | {"file": file, "column": column}


def notes(obj: dict, freq: float, rho1_at, outs: list, n: int) -> dict:
    """``estimator.chain.honest_notes(obj, freq, rho1, n)`` without importing the estimator (the same
    rules and sentences: a GM faster than two sampling intervals is white noise in disguise, a lag-one
    autocorrelation above ``max(0.05, 5 / sqrt(n))`` points to an output filter); ``rho1_at`` is the
    output holding the lag-one autocorrelation (None below 64 samples). Checked against
    ``honest_notes`` before an entry is stored, and by ``tests/faces/test_oneshot_store.py``."""
    rho1 = None if rho1_at is None else float(outs[rho1_at])
    said = []
    for c in obj["components"]:
        if c["kind"] != "GM" or c.get("at_boundary"):
            continue
        kf = c["kf"]
        if kf["tau"] < 2.0 / freq:
            eq = float(kf["sqrt_q"] * kf["tau"])
            c["white_equivalent"] = {"sqrt_q": eq, "unit": "◇/√Hz"}
            said.append(
                f"GM with tau = {kf['tau']:.3g} s < 2 sampling intervals ({2 / freq:.3g} s) is white noise in "
                f"disguise: equivalent WN density sqrt_q * tau = {eq:.4e} ◇/√Hz; the data cannot tell it from WN "
                "(or from an output filter's smoothing of WN)"
            )
    if rho1 is not None:
        se = 1.0 / math.sqrt(max(n, 1))
        if abs(rho1) > max(0.05, 5 * se):
            obj["lag_one"] = rho1
            said.append(
                f"the lag-one autocorrelation of the detrended data is {rho1:.3f} (none is expected of white noise): "
                "this points to an output filter (averaging longer than the output interval); fit with --chain, "
                "or drop the first scales with --scales"
            )
    if said:
        obj["notes"] = said
    return obj


# --- the cold path: JAX traces and compiles once --------------------------------------------------


def _run_traced(args, values, options: dict, with_rho: bool, path: Path | None):
    """``(obj, result)``: the fit traced and compiled by JAX, its object made by the estimator's code;
    the entry written at ``path`` when the warm path's builder gives the same object."""
    import gc

    import jax
    import numpy as np

    from estimator.chain import honest_notes, lag_one_core
    from estimator.gmwm import fit as gmwm_fit
    from estimator.report import fit_object
    from estimator.wavelet_variance import without_intervals
    from faces.fit_cmd import enable_compile_cache
    from faces.programs import fit_report, preload_lapack

    enable_compile_cache()
    model = args.model
    trees = []

    def flat(series, f):
        result = gmwm_fit(series, model, f, **options)
        leaves, treedef = jax.tree.flatten((result, result.kf(), lag_one_core(series) if with_rho else None))
        trees.append(treedef)
        return leaves

    storable = path is not None and jax.devices()[0].platform == "cpu" and jax.device_count() == 1
    if not storable:  # the store is off, or not a CPU: the program store's path (faces.programs)
        result, kf, rho1 = fit_report(values, model, args.freq, **options)
        from estimator.report import fit_object as make

        obj = honest_notes(make(result, str(args.file), args.column, kf=kf), args.freq, rho1, len(values))
        return obj, result
    preload_lapack()
    x, f = jax.device_put(values), jax.device_put(np.float64(args.freq))
    captured = CompileCapture()
    try:
        captured.__enter__()
    except Exception:  # another JAX without these internals: compile, run and store nothing
        path, captured = None, None
    collect = gc.isenabled()
    gc.disable()  # the trace makes ~1e6 short-lived objects and no cycle that matters: ~10% of it was the collector's
    try:
        with without_intervals():  # the object holds no WV interval: no eager chi-square quantiles (see there)
            lowered = jax.jit(flat).lower(x, f)
        compiled = lowered.compile()
    finally:
        if collect:
            gc.enable()
        if captured is not None:
            captured.__exit__(None, None, None)
    outs = compiled(x, f)
    result, kf, rho1 = trees[-1].unflatten(outs)
    kf = [{k: float(v) for k, v in row.items()} for row in kf]
    finite = all(math.isfinite(v) for row in kf for v in row.values())
    if not finite:  # the eager path says what is wrong
        kf = result.kf()
    rho1 = None if rho1 is None else float(rho1)
    obj = honest_notes(fit_object(result, str(args.file), args.column, kf=kf), args.freq, rho1, len(values))
    if not finite:
        return obj, result
    if path is None:
        return obj, result
    try:
        _store(path, compiled, captured, trees[-1], result, [np.asarray(o) for o in outs], obj, args, values)
    except Exception:  # nothing stored: the next run takes this path again
        pass
    return obj, result


def _store(path, compiled, captured, treedef, result, outs, obj, args, values) -> None:
    """Write the entry when the builder reproduces ``obj`` exactly (see the module docstring)."""
    from faces.io import dumps

    xla = compiled._executable.xla_executable
    options = [o for exe, o in captured.options if exe is xla]
    if len(options) != 1:
        return
    meta = output_meta(treedef, result)
    if meta is None:
        return
    again = notes(object_from_outputs(meta, outs, str(args.file), args.column), args.freq, meta["rho1"], outs, len(values))
    if dumps(again) != dumps(obj):
        return
    data = captured.serialized(xla)
    if data is None or path.with_suffix(".failed").exists():
        return
    entry = {
        "format": FORMAT,
        "executable": data,
        "options": options[0],
        "outputs": [(tuple(o.shape), str(o.dtype)) for o in outs],
        "meta": meta,
    }
    from sim.files import open_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    with open_atomic(path, "wb") as fh:
        fh.write(pickle.dumps(entry, protocol=pickle.HIGHEST_PROTOCOL))
    marker = _model_file(args.model)
    if not marker.exists():
        from sim.imu_models import parse_model

        with open_atomic(marker, "w") as fh:
            fh.write(str(len(parse_model(args.model))))


def output_meta(treedef, result) -> dict | None:
    """Where each number of the JSON object is among the leaves of ``(fit, fit.kf(), lag_one)``
    (``treedef`` their tree), and the object's static values (from ``result``, the fit itself);
    None when the tree is not the shape this module knows."""
    fit_s, kf_s, rho_s = treedef.unflatten(list(range(treedef.num_leaves)))
    meta = {
        "model": "+".join(result.kinds),
        "n": result.wv.n,
        "levels": result.wv.levels,
        "robust": result.wv.robust,
        "weighting": result.weighting,
        "dof": result.dof,
        "freq": fit_s.freq,
        "objective": fit_s.objective,
        "p_value": fit_s.p_value,
        "converged": fit_s.converged,
        "num_steps": fit_s.num_steps,
        "at_boundary": fit_s.at_boundary,
        "rho1": rho_s,
        "components": [
            {
                "kind": comp.kind,
                "estimated": [(k, v) for k, v in comp_s.params.items()],
                "kf": [(k, v) for k, v in table.items()],
                "units": dict(comp.kf_units),
            }
            for comp, comp_s, table in zip(result.model.components, fit_s.model.components, kf_s, strict=True)
        ],
    }
    static = (meta["n"], meta["levels"], meta["dof"])
    leaves = (meta["freq"], meta["objective"], meta["p_value"], meta["at_boundary"], meta["converged"], meta["num_steps"])
    if not all(isinstance(v, int) for v in static + leaves):
        return None
    return meta
