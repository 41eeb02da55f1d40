"""The app's signal-chain choice and scale range (issue 15): the choices offered, and the same
checks and messages as ``gmwm fit --chain --scales`` before any fit starts."""

from __future__ import annotations

import json

import pytest

from app import results


def test_chain_choices_offer_the_grades_with_a_chain_and_the_dataset_truth(tmp_path):
    choices = results.chain_choices()
    assert results.NO_CHAIN in choices and "adis16405" in choices
    assert "industrial-mems" not in choices  # a grade without a chain is no chain to choose
    (tmp_path / "truth.json").write_text(json.dumps({"channels": {"gyro_x": {"chain": {"internal_freq": 800.0}}}}))
    assert choices.keys() < results.chain_choices(tmp_path).keys()
    assert results.chain_choices(tmp_path)[str(tmp_path / "truth.json")] == results.TRUTH_CHAIN


def test_resolve_chain_gives_the_operator_of_the_channel():
    op, scales = results.resolve_chain("adis16405", "gyro_x", 100.0, " 3:12 ")
    assert op.d == 8 and op.length == 13 and scales == "3:12"
    assert results.resolve_chain(results.NO_CHAIN, "gyro_x", 100.0, "") == (None, None)


@pytest.mark.parametrize(
    ("choice", "column", "freq", "scales", "ci", "message"),
    [
        ("adis16405", "gyro_x", 300.0, "", None, "800 / 300 = 2.66667 is not an integer"),
        ("industrial-mems", "gyro_x", 100.0, "", None, "has no chain"),
        ("adis16405", "temp", 100.0, "", None, "'temp' is not a channel name"),
        (results.NO_CHAIN, "gyro_x", 100.0, "5", None, "scales must be JMIN:JMAX"),
        (results.NO_CHAIN, "gyro_x", 100.0, "0:4", None, "scales 0:4 are not available"),
        ("adis16405", "gyro_x", 100.0, "", "bootstrap", "bootstrap intervals are not available with a chain"),
    ],
)
def test_resolve_chain_bad_input_names_the_value(choice, column, freq, scales, ci, message):
    with pytest.raises(ValueError) as err:
        results.resolve_chain(choice, column, freq, scales, ci, n=4096)
    assert message in str(err.value) and "\n" not in str(err.value)
