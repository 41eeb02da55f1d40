"""The stress sweep's must-hold cases (validation/stress.py): conversions and WV at the edges of
correlation time and rate, scale equivariance from 1e-20 to 1e4, a 1e4 offset, no NaN."""

import pytest

from validation.stress import gm_conversions, offset, scale_equivariance


def test_gm_conversions_and_wv_hold_from_1ms_to_1e5s_at_10hz_to_10khz():
    cases = gm_conversions()
    assert len(cases) == 36
    bad = [c for c in cases if not c.ok]
    assert not bad, bad


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_fit_is_scale_equivariant_from_1e_minus20_to_1e4():
    bad = [c for c in scale_equivariance() if not c.ok]
    assert not bad, bad


def test_constant_offset_does_not_move_the_estimates():
    (case,) = offset()
    assert case.ok, case
