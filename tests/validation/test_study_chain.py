"""The naive vs chain-aware Monte Carlo (validation/study_chain.py) on one small case: the naive fit
of the filtered, decimated, rounded grade loses its white noise, the chain-aware one recovers it."""

from __future__ import annotations

import math

import pytest

from validation.study_chain import run_study, summarise


def test_summarise_against_hand_figures():
    # estimates 1, 2, 3 of a truth 1: mean 2, bias 1, sd 1, SE 1/sqrt(3), RMSE sqrt(5/3)
    (row,) = summarise([[1.0], [2.0], [3.0]], [1.0])
    assert row["mean"] == 2.0 and row["bias"] == 1.0
    assert row["z"] == pytest.approx(math.sqrt(3.0), rel=1e-12)
    assert row["rmse"] == pytest.approx(math.sqrt(5.0 / 3.0), rel=1e-12)


@pytest.mark.slow
def test_naive_fit_loses_white_noise_chain_aware_keeps_it():
    res = run_study("adis16405", "gyro_x", 100.0, 2**16, 4, 4, 0)
    (wn_label, wn_name, wn_true) = res["truth"][0]
    assert (wn_label, wn_name) == ("WN", "sqrt_q")
    naive, chain = res["stats"]["naive"][0], res["stats"]["chain"][0]
    # the naive model fits the filtered first scales with a fast GM and drops the WN (issue 15)
    assert naive["rmse"] / wn_true > 0.5
    # chain-aware: WN within 1% (its relative sd at N = 2^16 is ~0.5%), and no significant bias
    assert chain["rmse"] / wn_true < 0.01
    assert abs(chain["z"]) < 4.0
