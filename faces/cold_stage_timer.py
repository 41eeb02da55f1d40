"""The child process of ``validation/bench_cli.py``'s empty-cache stage table, run by path
(``python -P faces/cold_stage_timer.py ARGS...``; ``-P``: its own folder, faces/ with an io.py, must not
shadow the standard library): one fresh process of the real ``gmwm`` command (``faces.cli.main(ARGS)``)
of whatever tree is on PYTHONPATH, with an empty compile cache (``$GMWM_CACHE_DIR`` a new folder),
timed stage by stage.

The stages are nested intervals (a stack of labels): each interval of wall (``perf_counter``) and CPU
(``process_time``: all the process's threads) time is given to the innermost stage open then, so
that the rows add up to the whole. Hooks (each guarded, so that an older tree is timed as far as it
has them): ``faces.io.read_input_array`` (the CSV parse), ``jax.stages.Traced.lower`` (before it: the
trace of the fit program; inside it: the lowering to MLIR), ``estimator.wavelet_variance._ci_factors``
(the eager chi-square quantiles run while tracing), JAX's ``backend_compile_and_load`` (XLA's compile,
the fit program's (``jit_flat``, ``jit__fit_one``) apart from the small eager programs), the persistent
cache's writes, ``faces.oneshot._store`` (the one-shot entry). Prints one JSON line:
``{"t_first": ..., "rows": [[label, wall, cpu], ...], "compiles": [[name, wall, cpu], ...]}``.
"""

import sys


class Timeline:
    """Wall and CPU seconds per label, each interval to the innermost open label."""

    def __init__(self):
        import time

        self.time = time
        self.stack = ["Python start-up and numpy"]
        self.last = (time.perf_counter(), time.process_time())
        self.rows: dict[str, list[float]] = {}

    def _close(self):
        t, c = self.time.perf_counter(), self.time.process_time()
        row = self.rows.setdefault(self.stack[-1], [0.0, 0.0])
        row[0] += t - self.last[0]
        row[1] += c - self.last[1]
        self.last = (t, c)

    def push(self, label):
        self._close()
        self.stack.append(label)

    def pop(self):
        self._close()
        self.stack.pop()

    def switch(self, label):
        """End the current outermost-level stage and start ``label`` (the stack's bottom)."""
        self._close()
        self.stack[0] = label

    def wrap(self, owner, name, label):
        """Replace ``owner.name`` by a wrapper that runs it as stage ``label`` (a str, or a function of the
        call's arguments giving one)."""
        fn = getattr(owner, name, None)
        if fn is None:
            return

        def wrapped(*a, **k):
            self.push(label(*a, **k) if callable(label) else label)
            try:
                return fn(*a, **k)
            finally:
                self.pop()

        setattr(owner, name, wrapped)


FIT_PROGRAMS = ("jit_flat", "jit__fit_one", "jit_fit_report", "jit_call_exported")


def time_cold(args: list[str]) -> None:
    import json
    import time

    t_first = time.time()
    tl = Timeline()
    import numpy  # noqa: F401

    tl.switch("import faces")
    import faces.cli
    import faces.io

    tl.switch("import jax (ml_dtypes, jaxlib)")
    import jax  # noqa: F401

    tl.switch("import estimator (equinox, optimistix, lineax)")
    import estimator.gmwm  # noqa: F401
    import estimator.report  # noqa: F401
    import sim.imu_models  # noqa: F401

    tl.switch("CLI parser, checks, the rest")
    compiles = []
    tl.wrap(faces.io, "read_input_array", "CSV parsing (numpy array)")
    try:
        import faces.oneshot

        tl.wrap(faces.oneshot, "_store", "store the one-shot entry (serialise, pickle, write)")
    except ImportError:
        pass
    wvmod = sys.modules["estimator.wavelet_variance"]  # not ``import ... as``: the package's attribute is the function

    tl.wrap(wvmod, "_ci_factors", "ci_factors: eager chi2_ppf (trace, dispatch, run)")
    from jax._src import compilation_cache, compiler, stages

    lower = stages.Traced.lower

    def timed_lower(self, *a, **k):
        tl.push("lower (MLIR)")
        try:
            return lower(self, *a, **k)
        finally:
            tl.pop()

    stages.Traced.lower = timed_lower
    backend_compile = compiler.backend_compile_and_load

    def timed_compile(backend, module, *a, **k):
        try:
            name = str(module.operation.attributes["sym_name"]).strip('"')
        except Exception:
            name = "?"
        label = "XLA compile: the fit program" if name.startswith(FIT_PROGRAMS) else "XLA compile: small eager programs"
        tl.push(label)
        t, c = time.perf_counter(), time.process_time()
        try:
            return backend_compile(backend, module, *a, **k)
        finally:
            compiles.append((name, time.perf_counter() - t, time.process_time() - c))
            tl.pop()

    compiler.backend_compile_and_load = timed_compile
    tl.wrap(compilation_cache, "put_executable_and_time", "compile cache writes")
    import faces.progress

    step = faces.progress.Stages.step

    def patched(self, what):
        if what.startswith("fitting"):
            tl.switch("fit: trace (the rest), run, object")
        elif what.startswith("output"):
            tl.switch("output (JSON object, text)")
        step(self, what)

    faces.progress.Stages.step = patched
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = faces.cli.main(args)
    tl.switch("end")
    assert code == 0
    rows = [[k, v[0], v[1]] for k, v in tl.rows.items()]
    print(json.dumps({"t_first": t_first, "rows": rows, "compiles": compiles, "stdout": out.getvalue()}))


if __name__ == "__main__":
    time_cold(sys.argv[1:])
