"""``select``'s Levenberg-Marquardt (issue 18): the fused LM for large unions, optimistix for small ones,
and the same ranking and figures from both where every sub-model converges."""

from __future__ import annotations

import jax
import pytest

from estimator.layout import layout_of
from estimator.selection import SELECT_LM, default_candidates, select, select_lm, union_of
from sim.imu_models import NoiseModel


def test_select_lm_fused_for_the_default_union_optimistix_for_small_ones():
    assert len(union_of(default_candidates())) == 7
    assert select_lm(layout_of(union_of(default_candidates()))) == SELECT_LM == "fused"
    assert select_lm(layout_of("QN+WN+RW")) == "optimistix"  # tests/faces/test_report_pin.py's union
    assert select_lm(layout_of("WN+GM+GM+RW")) == "optimistix"


@pytest.mark.slow
def test_select_fused_and_optimistix_agree_on_converged_fits():
    """Both LMs on one series: the same chosen model and order, every candidate's objective to 1e-9
    and criterion to 1e-6 relative (an independent reference: optimistix's LM, which solves by QR, not normal equations)."""
    model = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 3.0}, {"sqrt_q": 1e-4}], 100.0)
    x = model.simulate(jax.random.key(1), 2**15)
    cands = "WN,RW,WN+RW,GM+RW,WN+GM,WN+GM+RW"
    a = select(x, 100.0, cands, lm="optimistix")
    b = select(x, 100.0, cands, lm="fused")
    assert a.best == b.best
    assert a.order == b.order
    for name, tol in (("objective", 1e-9), ("wic", 1e-6)):  # measured: 3e-15 and 1.5e-8 (the optimism's Hessian)
        rel = [abs(u - v) / abs(u) for u, v in zip(getattr(a, name), getattr(b, name), strict=True)]
        assert max(rel) <= tol, (name, rel)
