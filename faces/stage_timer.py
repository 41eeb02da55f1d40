"""The child processes of ``validation/bench_cli.py`` and ``validation/bench_memory.py``, run by path
(``python -P faces/stage_timer.py time ARGS...`` / ``write PATH N SEED``; ``-P``: its own folder, faces/ with
an io.py, must not shadow the standard library), so that the benchmarks in
validation/ import neither numpy nor the faces.

- ``time ARGS``: one fresh process of the real ``gmwm`` command (``faces.cli.main(ARGS)``) of whatever
  tree is on PYTHONPATH, timed between its own progress stages (``faces.progress.Stages.step``, the
  same in both trees) after importing numpy, jax and the packages; prints one JSON line of marks
  (wall ``perf_counter`` and ``process_time``: all the process's threads).
- ``write PATH N SEED``: a WN+RW gyro at 100 Hz (1e-2 white noise plus a 1e-4 random walk per sample) and a
  second white column, as CSV with a time stamp column.
"""

import sys


def write(path: str, n: int, seed: int) -> None:
    import numpy as np

    rng = np.random.default_rng(seed)
    x = 1e-2 * rng.standard_normal(n) + np.cumsum(1e-4 * rng.standard_normal(n))
    y = rng.standard_normal(n)
    np.savetxt(path, np.c_[np.arange(n) / 100.0, x, y], delimiter=",", header="time,gyro_x,gyro_y", comments="", fmt="%.9g")


FIT_REST = "fit: trace, lower, run (the rest of the fit)"


def _split_fit_stage(mark) -> None:
    """Marks inside the fit stage, where the tree has the hooks (both guarded, so an older tree is
    timed as before): after ``faces.programs._load`` (the program store's key and unpickle), and
    around JAX's ``compile_or_get_cached`` (the executable: a compile-cache hit in a warm process,
    XLA's compile in a cold one); what lies between is tracing, lowering and running, labelled
    ``FIT_REST`` (the interval that ends at the command's "output" stage gets that label too)."""
    import faces.programs

    load = getattr(faces.programs, "_load", None)
    if load is not None:

        def timed_load(*a, **k):
            out = load(*a, **k)
            mark("fit: program store (key, unpickle)")
            return out

        faces.programs._load = timed_load
    try:
        from jax._src import compiler
    except ImportError:
        return
    compile_ = getattr(compiler, "compile_or_get_cached", None)
    if compile_ is None:
        return

    def timed_compile(*a, **k):
        mark(FIT_REST)
        out = compile_(*a, **k)
        mark("fit: executable (compile-cache hit or compile)")
        return out

    compiler.compile_or_get_cached = timed_compile


def time_stages(args: list[str]) -> None:
    import json
    import sys
    import time

    t_first = time.time()
    marks = [("start", time.perf_counter(), time.process_time())]

    def mark(name):
        marks.append((name, time.perf_counter(), time.process_time()))

    import importlib.util

    import numpy  # noqa: F401  (each import is a timed stage)

    mark("import numpy")
    # A tree with faces/oneshot.py serves a warm plain fit without JAX: import only what it imports
    # (its warm path marks its own stages through faces.oneshot.MARK).
    oneshot = importlib.util.find_spec("faces.oneshot") is not None
    if not oneshot:
        import jax  # noqa: F401

        mark("import jax (ml_dtypes, jaxlib)")
        import estimator  # noqa: F401
        import sim.imu_models  # noqa: F401
    import faces.cli
    import faces.fit_cmd  # noqa: F401
    import faces.progress

    mark("import faces" if oneshot else "import estimator, faces (equinox, ...)")
    step = faces.progress.Stages.step

    def patched(self, what):
        mark(what.split(" ")[0])
        if what.startswith("fitting"):
            if oneshot:
                import faces.oneshot

                faces.oneshot.MARK = mark
            else:
                _split_fit_stage(mark)  # from here on only: the stages before keep their own marks
        step(self, what)

    faces.progress.Stages.step = patched
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = faces.cli.main(args)
    mark("end")
    assert code == 0
    print(
        json.dumps(
            {
                "t_first": t_first,
                "marks": marks,
                "scipy.linalg": "scipy.linalg" in sys.modules,
                "tqdm": "tqdm" in sys.modules,
                "ml_dtypes": __import__("ml_dtypes").__version__,
                "jax": "jax" in sys.modules,
            }
        )
    )


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
    else:
        time_stages(sys.argv[2:])
