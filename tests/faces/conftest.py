import pytest


@pytest.fixture(scope="session")
def series_file(tmp_path_factory, wn_rw_series):
    """``wn_rw_series`` (tests/conftest.py) as a one-column CSV ``gyro`` at full precision (``%.17e``):
    the input of ``gmwm fit``/``select`` in the "wn-rw-4096" work unit (tests/faces/test_report_pin.py's
    golden file was written from it)."""
    f = tmp_path_factory.mktemp("data") / "gyro.csv"
    f.write_text("gyro\n" + "\n".join(f"{float(v):.17e}" for v in wn_rw_series) + "\n")
    return f
