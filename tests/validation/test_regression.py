"""The estimator's regression test: the fixed-seed quick study against its committed summary.

It fails when any parameter's relative RMSE at any frequency gets worse than the golden one by
more than 3 Monte Carlo standard errors (validation/regression.py), or a share of boundary or
non-converged fits grows beyond its binomial noise. After a reviewed change that moves the
figures, regenerate with ``python -m validation.regression --update``.
"""

import dataclasses
import json

from validation.regression import GOLDEN, compare, golden_summary
from validation.study import load_study, run_study


def test_quick_study_has_not_regressed():
    # Without the per-replication intervals: neither the golden summary nor the recovery check reads them,
    # and their compile was about 40 s of CPU of this test's ~100 s (tests/validation/test_study_intervals.py
    # runs that branch of run_frequency); the estimates are the same fits.
    res = run_study(dataclasses.replace(load_study("quick"), intervals=False))
    problems = compare(golden_summary(res), json.loads(GOLDEN.read_text()))
    assert not problems, "\n".join(problems)
    assert res.passed, "the quick study's recovery check failed"


def test_compare_flags_a_worse_rmse_and_lost_identifiability():
    golden = {
        "replications": 64,
        "parameters": {
            "WN.sqrt_q@100": {
                "rmse": 0.10,
                "rmse_se": 0.01,
                "bias": 0.0,
                "bias_se": 0.01,
                "boundary": 0.0,
                "converged": 1.0,
                "identifiable": True,
            }
        },
    }
    same = json.loads(json.dumps(golden))
    assert compare(same, golden) == []
    # Within noise: +0.04 < 3 * sqrt(2) * 0.01 = 0.042.
    same["parameters"]["WN.sqrt_q@100"]["rmse"] = 0.14
    assert compare(same, golden) == []
    worse = json.loads(json.dumps(golden))
    worse["parameters"]["WN.sqrt_q@100"].update(rmse=0.15, identifiable=False, converged=0.8)
    problems = compare(worse, golden)
    assert len(problems) == 3 and "relative RMSE 0.1500 vs golden 0.1000" in problems[0]
