"""The suite's work units for xdist (tests/conftest.py): modules that share compiled programs are one
unit, and every module the schedule names exists (a renamed module would silently fall back to
xdist's defaults)."""

from __future__ import annotations

from pathlib import Path

from tests import conftest

ROOT = Path(__file__).resolve().parent.parent


def test_shared_modules_are_one_unit_and_others_their_module_or_class():
    for unit, modules in conftest.UNITS.items():
        assert {conftest.work_unit(f"{m}::test_x[a-b]") for m in modules} == {unit}
    assert sum(map(len, conftest.UNITS.values())) == len(conftest.SHARED)  # a module in one unit only
    assert conftest.work_unit("tests/test_house.py::test_x[1]") == "tests/test_house.py"
    assert conftest.work_unit("tests/sim/test_x.py::TestY::test_z") == "tests/sim/test_x.py::TestY"


def test_every_named_module_exists():
    missing = sorted(m for m in conftest.SHARED if not (ROOT / m).is_file())
    assert not missing, missing
