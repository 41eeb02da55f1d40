"""Study configurations and the per-parameter figures, against hand-computed values."""

import math

import pytest

from validation.study import FreqResult, StudyResult, load_study, study_from_dict, summarize

BASE = {
    "name": "t",
    "freqs": [100.0],
    "samples": 1024,
    "replications": 4,
    "terms": [
        {"kind": "WN", "sqrt_q": 1e-3},
        {"kind": "GM", "sqrt_q": 1e-4, "tau": 5.0},
        {"kind": "GM", "sqrt_q": 1e-4, "tau": 0.5},
    ],
}


def test_parameters_follow_the_estimators_order():
    st = study_from_dict(BASE)
    # GM terms by increasing correlation time, sqrt_q before tau, as estimator.gmwm reports them.
    assert [(i, label, name) for i, label, name, _ in st.parameters()] == [
        (0, "WN", "sqrt_q"),
        (1, "GM1", "sqrt_q"),
        (1, "GM1", "tau"),
        (2, "GM2", "sqrt_q"),
        (2, "GM2", "tau"),
    ]
    assert st.parameters()[2][3] == 0.5


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"freqs": [0]}, "freqs: 0 is not a positive"),
        ({"duration": 10.0}, "exactly one of duration"),
        ({"replications": 1}, "replications must be an integer >= 2"),
        ({"terms": [{"kind": "XX", "sqrt_q": 1.0}]}, "unknown kind 'XX'"),
        ({"terms": [{"kind": "WN", "sqrt_q": 0.0}]}, "needs a non-zero truth"),
        ({"estimator": {"speed": 3}}, "unknown setting 'speed'"),
        ({"channel": "mag_x"}, "channel 'mag_x' is not one of"),
        ({"colour": 1}, "unknown key 'colour'"),
    ],
)
def test_bad_studies_name_the_entry(patch, message):
    with pytest.raises(ValueError, match=message):
        study_from_dict({**BASE, **patch})


def test_shipped_studies_load():
    for name in ("quick", "gyro-mems", "gyro-mems-3h", "accel-mems"):
        st = load_study(name)
        assert st.replications >= 2 and st.freqs
    with pytest.raises(ValueError, match="unknown study 'nope'"):
        load_study("nope")


def test_summary_figures_by_hand():
    st = study_from_dict({**BASE, "terms": [{"kind": "WN", "sqrt_q": 2.0}]})
    # Estimates 1.8, 2.2, 2.4, 1.6: relative errors -0.1, 0.1, 0.2, -0.2.
    fr = FreqResult(100.0, 1024, [[1.8, 2.2, 2.4, 1.6]], [True] * 4, [[False]] * 4, [1.0] * 4, 0.1)
    (s,) = summarize(st, fr)
    e = [-0.1, 0.1, 0.2, -0.2]
    sd = math.sqrt(sum(x * x for x in e) / 3)
    assert s.bias == pytest.approx(0.0, abs=1e-15) and s.bias_se == pytest.approx(sd / 2)
    assert s.rmse == pytest.approx(math.sqrt(0.1 / 4))
    assert s.median == pytest.approx(0.0, abs=1e-15)
    assert s.identifiable and s.passed
    # A parameter with a 60% RMSE is reported as not identifiable, with the reason.
    bad = FreqResult(100.0, 1024, [[0.8, 3.2, 3.2, 0.8]], [True] * 4, [[False]] * 4, [1.0] * 4, 0.1)
    (b,) = summarize(st, bad)
    assert not b.identifiable and "relative RMSE 60% > 50%" in b.reason
    assert StudyResult(st, [fr, bad]).passed  # a non-identifiable parameter is not a failure


def test_coverage_among_replications_with_an_interval():
    st = study_from_dict({**BASE, "terms": [{"kind": "WN", "sqrt_q": 2.0}]})
    nan = float("nan")
    # Intervals hold 2.0 in reps 0 and 1, miss in rep 2, none (boundary) in rep 3: 2 of 3.
    fr = FreqResult(
        100.0,
        1024,
        [[1.8, 2.2, 2.4, 1.6]],
        [True] * 4,
        [[False]] * 3 + [[True]],
        [1.0] * 4,
        0.1,
        ci_low=[[1.5, 1.9, 2.1, nan]],
        ci_high=[[2.1, 2.5, 2.7, nan]],
    )
    (s,) = summarize(st, fr)
    assert s.coverage == pytest.approx(2 / 3) and s.interval_share == pytest.approx(0.75)
    assert s.coverage_se == pytest.approx(math.sqrt(2 / 9 / 3))


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_batching_does_not_change_the_results():
    """Replication r draws from fold_in(root, r) whatever the batch it falls in: one batch of 6
    and three batches of 2 (batch_elements = 2 x 1024 samples) fit the same series. The batch
    width changes only the order of floating-point reductions, so the estimates agree to the
    solver's tolerance (Levenberg-Marquardt's rtol 1e-8; seen 1.4e-11 relative)."""
    from validation.study import run_frequency

    st = study_from_dict(
        {
            "name": "b",
            "freqs": [100.0],
            "samples": 1024,
            "replications": 6,
            "terms": [{"kind": "WN", "sqrt_q": 1e-3}, {"kind": "RW", "sqrt_q": 1e-4}],
        }
    )
    one = run_frequency(st, 100.0)
    three = run_frequency(st, 100.0, batch_elements=2 * 1024)
    for a, b in zip(one.estimates, three.estimates, strict=True):
        assert len(a) == len(b) == 6
        for x, y in zip(a, b, strict=True):
            assert math.isclose(x, y, rel_tol=1e-8), (x, y)
