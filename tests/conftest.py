import pytest

from sim.imu_models import x64  # noqa: F401  (the project's one float64 switch)

# How `pytest -n auto --dist loadscope` (pyproject.toml) hands the suite to its workers. Each worker
# is one process with its own compiled programs, and a test module's first call of a program pays
# its trace and compile (seconds to tens of seconds on 2 cores), so two changes to xdist's defaults:
#
# 1. SHARED: modules that fit the same models to the same series length (WN+RW at 100 Hz, N = 4096,
#    key 0; "shared compiled functions" in their fixtures) are one work unit, so they run in one
#    process and compile once. Under plain loadscope each module went to whichever worker was free.
# 2. COST: work units start longest first (the longest-processing-time order), by the seconds each
#    took in the last full run (`pytest -q -n 2 --durations=80`, 856 s, loaded 2-core machine; the
#    slowest tests' sums, a lower bound). xdist's own order is by number of tests, which sent the
#    two-test regression study (135 s) and report pin (66-117 s) to the end of the queue, where one
#    worker ran them while the other had nothing left. Units not listed follow, in collection order.
# With `-n 0` neither applies: the order of the tests is pytest's.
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
COST = {
    "wn-rw-4096": 170,
    "tests/validation/test_regression.py": 135,
    "tests/estimator/test_gmwm.py": 120,
    "tests/estimator/test_inference.py": 90,
    "tests/estimator/test_wavelet_variance.py": 80,
    "tests/estimator/test_fast_paths.py": 65,
    "tests/estimator/test_r_reference.py": 60,
    "tests/faces/test_select_replicates_cli.py": 55,
    "tests/estimator/test_chain.py": 55,
    "tests/sim/imu_models/test_simulate.py": 45,
    "tests/estimator/test_crlb_mle.py": 35,
    "tests/validation/test_stress.py": 35,
    "tests/faces/test_replicates_cli.py": 33,
    "tests/estimator/test_boundary.py": 30,
    "tests/estimator/test_gmwm_robust.py": 30,
    "tests/estimator/test_trend.py": 30,
    "tests/sim/test_chain_draw.py": 25,
    "tests/app/test_app_replicates.py": 24,
    "tests/faces/test_run_marks.py": 24,
    "tests/estimator/test_wv_cumulants.py": 22,
    "tests/sim/test_noise.py": 22,
    "tests/estimator/test_adis16405.py": 20,
    "tests/estimator/test_replicates.py": 20,
    "tests/test_registry_toy.py": 20,
    "tests/sim/imu_models/test_model.py": 14,
    "tests/estimator/test_covariance.py": 12,
    "tests/faces/test_truth_components.py": 11,
}


def work_unit(nodeid: str) -> str:
    """The xdist work unit of a test: its module (its class, for a method: xdist's loadscope), or the
    shared unit of its module (SHARED)."""
    scope = nodeid.rsplit("::", 1)[0]
    return SHARED.get(scope.split("::")[0], scope)


def pytest_collection_modifyitems(config, items):
    if hasattr(config, "workerinput"):  # an xdist worker: its collection order is the work queue's
        items.sort(key=lambda item: -COST.get(work_unit(item.nodeid), 0))  # stable: ties keep their order


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    if config.getvalue("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class SharedScopeScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return work_unit(nodeid)

    config.option.loadscopereorder = False  # the collection's order: longest first (above)
    return SharedScopeScheduling(config, log)
