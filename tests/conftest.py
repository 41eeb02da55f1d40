import pytest

from sim.imu_models import x64  # noqa: F401  (the project's one float64 switch)

# How `pytest -n auto --dist loadscope` (pyproject.toml) hands the suite to its workers. Each worker
# is one process with its own compiled programs, and a test module's first call of a program pays
# its trace and compile (seconds to tens of seconds on 2 cores: `gmwm fit --ci asymptotic` of WN+RW
# at N = 4096 took 19.8 s cold and 0.85 s warm in one process, `gmwm select` 11.1 s and 0.37 s).
# Modules that fit the same models to the same series length (WN+RW at 100 Hz, N = 4096, key 0: the
# "shared compiled functions" of their fixtures) are one work unit, so that they run in one process
# and compile once; under plain loadscope each module went to whichever worker was free, and compiled
# them again. With `-n 0` nothing changes.
SHARED = dict.fromkeys(
    [
        "tests/estimator/test_selection.py",
        "tests/estimator/test_criteria.py",
        "tests/faces/test_select_cli.py",
        "tests/faces/test_report_pin.py",
        "tests/faces/test_mle_cli.py",
        "tests/faces/test_cli.py",
    ],
    "wn-rw-4096",
)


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
