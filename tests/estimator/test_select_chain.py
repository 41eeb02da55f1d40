"""select(..., chain=, scales=) (issue 15): every candidate is ranked through the declared chain.
Filtered white noise + a slow RW, the truth WN+RW: through the chain the true model fits (its
goodness of fit is not rejected) and is chosen; a GM faster than two sampling intervals never wins."""

from __future__ import annotations

import jax
import pytest

from estimator.selection import select
from sim.chain import Chain, draw_channel_literal
from sim.imu_models import NoiseModel

FREQ = 100.0
CHAIN = Chain(800.0, "bartlett", taps=7)


def _series(n: int):
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 2e-6}], CHAIN.internal_freq)
    return draw_channel_literal(model, CHAIN, jax.random.key(11), n, CHAIN.decimation(FREQ))[0]


@pytest.mark.slow  # two chain-aware selections: about 2 minutes of compilation on 2 loaded cores
def test_select_through_the_chain_chooses_the_truth():
    y = _series(2**13)
    sel = select(y, FREQ, ["WN+RW", "GM+RW"], chain=CHAIN)
    d = sel.to_dict()
    assert sel.best == "WN+RW"
    best = d["ranking"][0]
    assert best["p_value"] is not None and best["p_value"] > 1e-3  # the chain-aware WN+RW is not rejected
    for r in d["ranking"]:
        if r.get("white_in_disguise"):
            assert r["rank"] == len(d["ranking"])
    # the scale range is the levels asked for
    sub = select(y, FREQ, ["WN+RW", "GM+RW"], chain=CHAIN, scales="2:8")
    assert sub.levels == 7 and sub.best == "WN+RW"
