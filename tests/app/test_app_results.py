"""``app.results.run_fit`` forwards the page's options to the one report layer
(:func:`estimator.report.fit_with_intervals`, or :func:`estimator.report.fit_through_chain` with a
chain or a scale range) as they are, so the page's fit is ``gmwm fit``'s, with one parameter list.
The report functions are replaced by spies that bind the call to the real signature (a keyword the
real function lacks fails as it would) and record it; no fit runs."""

import functools
import inspect

import pytest

from app import results
from estimator import report


@pytest.fixture
def seen(monkeypatch):
    calls = {}

    def spy(name):
        real = getattr(report, name)

        @functools.wraps(real)
        def fake(*args, **kwargs):
            inspect.signature(real).bind(*args, **kwargs)  # TypeError on a keyword the real one lacks
            calls[name] = (args, kwargs)
            return "result", {"model": args[1]}

        return fake

    for name in ("fit_with_intervals", "fit_through_chain"):
        monkeypatch.setattr(report, name, spy(name))
    return calls


def test_run_fit_forwards_the_options_to_fit_with_intervals(seen):
    stages = []
    opts = dict(robust=True, eff=0.8, weighting="full", ci="bootstrap", seed=3, file="f.csv", column="gyro_x")
    out = results.run_fit([1.0, 2.0], "WN+RW", 100.0, B=7, progress=stages.append, **opts)
    assert out == ("result", {"model": "WN+RW"})
    args, kwargs = seen["fit_with_intervals"]
    assert args == ([1.0, 2.0], "WN+RW", 100.0)
    assert kwargs == opts | {"b": 7, "progress": stages.append}  # the page's B is the report's b
    assert stages[0].startswith("compiling") and stages[-1] == "plotting"
    results.run_fit([1.0], "WN", 10.0)
    assert seen["fit_with_intervals"][1] == {}  # the report layer's own defaults
    assert "fit_through_chain" not in seen


def test_run_fit_with_a_scale_range_goes_through_the_chain_fit_without_the_bootstrap_options(seen):
    stages = []
    results.run_fit(
        [1.0], "WN+RW", 100.0, ci="asymptotic", B=7, seed=3, scales="1:4", chain_spec="x", column="c", progress=stages.append
    )
    args, kwargs = seen["fit_through_chain"]
    assert args == ([1.0], "WN+RW", 100.0)
    assert kwargs == {"chain": None, "scales": "1:4", "spec": "x", "ci": "asymptotic", "column": "c"}
    assert stages[-1] == "plotting" and "fit_with_intervals" not in seen


def test_run_fit_refuses_a_keyword_the_report_layer_lacks(seen):
    with pytest.raises(TypeError, match="levles"):
        results.run_fit([1.0], "WN", 10.0, levles=3)
    with pytest.raises(TypeError, match="levles"):
        results.run_fit([1.0], "WN", 10.0, scales="1:3", levles=3)
    with pytest.raises(ValueError, match="sampling frequency"):
        results.run_fit([1.0], "WN", 0.0)
