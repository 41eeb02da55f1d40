"""``run_frequency``'s interval branch (``intervals = true``, the studies' default): each replication's
asymptotic 95% interval of every KF parameter, and the coverage that ``summarize`` makes of them. Small
and fast (white noise, N = 512, 3 replications), so that the quick study's regression test, which asserts
nothing about intervals, need not compute them (tests/validation/test_regression.py)."""

import math

from validation.study import run_frequency, study_from_dict, summarize

WN = {"name": "iv", "freqs": [100.0], "samples": 512, "replications": 3, "terms": [{"kind": "WN", "sqrt_q": 1e-3}]}


def test_every_replication_gets_an_interval_around_its_estimate():
    st = study_from_dict(WN)
    assert st.intervals  # the default
    fr = run_frequency(st, 100.0)
    (est,), (lo,), (hi,) = fr.estimates, fr.ci_low, fr.ci_high
    assert len(est) == len(lo) == len(hi) == 3
    assert all(a < e < b for a, e, b in zip(lo, est, hi, strict=True))
    # a WN sqrt_q from N = 512 samples: relative SE about 1 / sqrt(2 N) = 3%, so a 95% interval is about
    # +-6% wide; a broken link or standard error would be far off
    assert all(0.02 < (b - a) / (2 * e) < 0.2 for a, e, b in zip(lo, est, hi, strict=True))
    (s,) = summarize(st, fr)
    assert s.interval_share == 1.0 and 0.0 <= s.coverage <= 1.0 and not math.isnan(s.coverage_se)
