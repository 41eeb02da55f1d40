import os
from pathlib import Path

import jax
import pytest

from sim.imu_models import x64  # noqa: F401  (the project's one float64 switch)

COMPILE_CACHE = "GMWM_TEST_COMPILE_CACHE"
"""The environment variable naming the session's JAX persistent compilation cache (see
:func:`pytest_configure`): unset, the folder of ``gmwm``'s own cache (``$GMWM_CACHE_DIR``, default
``~/.cache/gmwm/jax``, as :func:`faces.fit_cmd.enable_compile_cache`); a path, that folder (a fresh one
gives a cold run); ``0``, none."""


def pytest_configure(config):
    """One JAX persistent compilation cache for the whole session, opened in every process (the
    controller and each xdist worker) before any test runs: a program that two workers, or two modules,
    compile alike (the same HLO: shapes, static arguments and code; not file paths) is compiled once
    and loaded the second time. On 2 cores most of the suite's time is XLA compiling (``gmwm fit --ci
    asymptotic`` of WN+GM+RW at N = 4096: about 45 s of CPU cold). Before, a worker used the cache only
    from its first in-process ``gmwm`` call on (``enable_compile_cache``), and so only for what came
    after it. The executables are XLA's own: a loaded program computes exactly what the compiled one
    does. Opened here, the folder cannot move later (JAX opens its cache once per process), so a CLI
    test's own ``$GMWM_CACHE_DIR`` changes only where ``gmwm`` keeps its programs."""
    path = os.environ.get(COMPILE_CACHE)
    if path == "0":
        return
    if not path:
        path = os.environ.get("GMWM_CACHE_DIR") or str(Path.home() / ".cache" / "gmwm" / "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.jit(lambda x: x + 1.0).lower(1.0).compile()  # opens the cache now, at this folder


@pytest.fixture(scope="session")
def wn_rw_series():
    """The series of the "wn-rw-4096" work unit (SHARED below): WN+RW at 100 Hz, both ``sqrt_q`` 1e-2,
    N = 4096, key 0. One definition, so that the unit's modules fit the very same data (and so the
    same compiled programs); ``tests/faces/conftest.py`` writes it as a CSV (``series_file``)."""
    from sim.imu_models import NoiseModel

    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)
    return model.simulate(jax.random.key(0), 4096)


# How `pytest -n auto --dist loadscope` (pyproject.toml) hands the suite to its workers. Each worker
# is one process with its own compiled programs, and a test module's first call of a program pays
# its trace and compile (seconds to tens of seconds on 2 cores: `gmwm fit --ci asymptotic` of WN+RW
# at N = 4096 took 19.8 s cold and 0.85 s warm in one process, `gmwm select` 11.1 s and 0.37 s).
# Modules that fit the same models to the same series length (WN+RW at 100 Hz, N = 4096, key 0: the
# "shared compiled functions" of their fixtures) are one work unit, so that they run in one process
# and compile once; under plain loadscope each module went to whichever worker was free, and compiled
# them again. With `-n 0` nothing changes. "quick-study": the quick study's regression test and the
# restatement of its shipped figures both compute the CRLB of its WN+GM+RW model (one program for every
# N and rate, about 20 s to compile on 2 cores).
UNITS = {
    "wn-rw-4096": [
        "tests/estimator/test_selection.py",
        "tests/estimator/test_criteria.py",
        "tests/faces/test_select_cli.py",
        "tests/faces/test_report_pin.py",
        "tests/faces/test_mle_cli.py",
        "tests/faces/test_cli.py",
        "tests/faces/test_select_progress.py",
    ],
    "quick-study": [
        "tests/validation/test_regression.py",
        "tests/validation/test_study_crlb.py",
    ],
}
SHARED = {module: unit for unit, modules in UNITS.items() for module in modules}


def work_unit(nodeid: str) -> str:
    """The xdist work unit of a test: its module (its class, for a method: xdist's loadscope), or the
    shared unit of its module (SHARED)."""
    scope = nodeid.rsplit("::", 1)[0]
    return SHARED.get(scope.split("::")[0], scope)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    if config.getvalue("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class SharedScopeScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return work_unit(nodeid)

    return SharedScopeScheduling(config, log)
