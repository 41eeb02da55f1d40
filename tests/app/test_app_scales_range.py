"""The app's scale range is checked against the recording's own levels once its length is known
(``results.resolve_chain(..., n=)``), as ``gmwm fit --scales`` does after reading the file; before,
it was checked against a placeholder of 10^6 levels, so a range beyond the data passed the page's
check and failed only in the fit."""

from __future__ import annotations

import pytest

from app import results


def test_range_beyond_the_levels_of_n_samples_is_refused_before_the_fit():
    # N = 4096: J = floor(log2 4096) - 1 = 11 levels
    with pytest.raises(ValueError) as err:
        results.resolve_chain(results.NO_CHAIN, "gyro_x", 100.0, "2:25", None, n=4096)
    msg = str(err.value)
    assert "scales 2:25 are not available: expected 1 <= JMIN <= JMAX <= 11" in msg and "\n" not in msg
    assert results.resolve_chain(results.NO_CHAIN, "gyro_x", 100.0, "2:11", None, n=4096) == (None, "2:11")


def test_without_the_length_only_the_syntax_is_checked():
    assert results.resolve_chain(results.NO_CHAIN, "gyro_x", 100.0, "2:25") == (None, "2:25")
    with pytest.raises(ValueError, match="scales must be JMIN:JMAX"):
        results.resolve_chain(results.NO_CHAIN, "gyro_x", 100.0, "a:b")
