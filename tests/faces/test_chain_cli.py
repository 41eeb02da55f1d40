"""``gmwm fit --chain SPEC --scales JMIN:JMAX``: bad input is one clear line and exit code 2."""

from __future__ import annotations

import json

import pytest

from faces.cli import main


@pytest.fixture
def series(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("gyro_x,other\n" + "".join(f"{(i * 7919) % 13 - 6},{i % 3}\n" for i in range(512)))
    return path


def _fit(series, *extra):
    return main(["fit", str(series), "--freq", "100", "--model", "WN", *extra])


def test_chain_needs_a_channel_column(series, capsys):
    assert _fit(series, "--column", "other", "--chain", "adis16405") == 2
    err = capsys.readouterr().err
    assert "gmwm: error: --chain adis16405: the column 'other' is not a channel name; expected one of gyro_x" in err


def test_chain_that_does_not_divide_the_rate(series, capsys):
    assert main(["fit", str(series), "--freq", "300", "--model", "WN", "--column", "gyro_x", "--chain", "adis16405"]) == 2
    assert "800 / 300 = 2.66667 is not an integer" in capsys.readouterr().err


def test_truth_file_without_chain(series, tmp_path, capsys):
    truth = tmp_path / "truth.json"
    truth.write_text(json.dumps({"channels": {"gyro_x": {"model": "WN"}}}))
    assert _fit(series, "--column", "gyro_x", "--chain", str(truth)) == 2
    assert "channel 'gyro_x' has no chain; channels with one: none" in capsys.readouterr().err


def test_bad_scales(series, capsys):
    assert _fit(series, "--column", "gyro_x", "--scales", "7:3") == 2
    assert "scales 7:3 are not available: expected 1 <= JMIN <= JMAX <= 8" in capsys.readouterr().err
