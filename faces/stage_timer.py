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


def time_stages(args: list[str]) -> None:
    import json
    import sys
    import time

    t_first = time.time()
    marks = [("start", time.perf_counter(), time.process_time())]

    def mark(name):
        marks.append((name, time.perf_counter(), time.process_time()))

    import numpy  # noqa: F401  (each import is a timed stage)

    mark("import numpy")
    import jax  # noqa: F401

    mark("import jax (ml_dtypes, jaxlib)")
    import estimator  # noqa: F401
    import faces.cli
    import faces.fit_cmd  # noqa: F401
    import faces.progress
    import sim.imu_models  # noqa: F401

    mark("import estimator, faces (equinox, ...)")
    step = faces.progress.Stages.step

    def patched(self, what):
        mark(what.split(" ")[0])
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
            }
        )
    )


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
    else:
        time_stages(sys.argv[2:])
