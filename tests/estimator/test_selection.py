"""Model selection by the WIC: the candidate set, the optimism's closed form, the ordering rules."""

import jax
import jax.numpy as jnp
import pytest

from estimator.inference import masked_wv, model_covariance
from estimator.layout import layout_of
from estimator.selection import (
    default_candidates,
    objective_sensitivity,
    parse_candidates,
    select,
    union_of,
)
from sim.imu_models import NoiseModel

CANDIDATES = ["WN", "RW", "QN", "WN+RW", "QN+RW", "WN+QN+RW"]


def test_default_candidates_and_their_union():
    cands = default_candidates()
    assert len(cands) == 2**4 * 4 - 1 == len(set(cands))
    assert union_of(cands) == ("WN", "QN", "GM", "GM", "GM", "RW", "DR")
    assert parse_candidates(["RW+WN", "WN+RW", "wn+gm+rw"]) == [("WN", "RW"), ("WN", "GM", "RW")]
    assert parse_candidates("WN+RW,WN+2GM") == [("WN", "RW"), ("WN", "GM", "GM")]
    with pytest.raises(ValueError, match="unknown model term 'FOO'"):
        parse_candidates(["WN+FOO"])


def test_optimism_is_2p_for_the_efficient_weighting_at_an_exact_fit():
    """With Omega = V^-1 and a zero residual (nu_hat = nu(theta)), d theta/d nu = (G'V^-1 G)^-1 G'V^-1
    and 2 tr(Omega G (d theta/d nu) V) = 2 tr(projector of rank p) = 2p exactly; to 1e-8."""
    model = NoiseModel.from_continuous(
        "WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 0.15, "tau": 0.05}, {"sqrt_q": 0.025}], 100.0
    )
    layout = layout_of(model.kinds)
    u = jnp.concatenate([c.to_unconstrained() for c in model.components])
    tau = 2.0 ** jnp.arange(1, 14)

    @jax.jit
    def trace(u):
        mask = jnp.ones(3)
        nu = masked_wv(layout, u, tau, mask)
        v = model_covariance(layout, u, mask, nu, 2**15, 1.0)
        whiten = jnp.linalg.inv(jnp.linalg.cholesky(v))
        sens, rank = objective_sensitivity(layout, u, mask, nu, tau, whiten)
        g = jax.jacfwd(lambda w: masked_wv(layout, w, tau, mask))(u)
        return jnp.trace(whiten.T @ whiten @ g @ sens @ v), rank

    tr, rank = trace(u)
    assert int(rank) == 4
    assert float(tr) == pytest.approx(4.0, abs=1e-8)


def test_selection_rules_and_determinism(wn_rw_series):
    """On WN+RW data: the ranking is reproducible; the penalty is the optimism except for dominated candidates; no candidate
    with more parameters and a strictly larger objective than another has a smaller WIC; WN alone
    and RW alone are rejected by their goodness of fit (p < 0.05); the true model WN+RW is chosen (a fixed series: with
    the penalty ~ 2 per parameter a larger candidate needs an objective drop of 2+ to win)."""
    sel = select(wn_rw_series, 100.0, CANDIDATES, criterion="asymptotic")
    again = select(wn_rw_series, 100.0, list(reversed(CANDIDATES)), criterion="asymptotic")
    assert sel.best == again.best == "WN+RW"
    assert {c: sel.wic[i] for i, c in enumerate(sel.candidates)} == {c: again.wic[i] for i, c in enumerate(again.candidates)}
    for i, c in enumerate(sel.candidates):  # the penalty is the optimism unless the candidate is dominated
        dominated = any(
            sel.n_params[j] < sel.n_params[i] and sel.objective[j] < sel.objective[i] for j in range(len(sel.candidates))
        )
        assert sel.penalty[i] >= sel.optimism[i] - 1e-9 * (1 + abs(sel.wic[i]))
        if not dominated:
            assert sel.penalty[i] == pytest.approx(sel.optimism[i], rel=1e-9, abs=1e-9), c
    for a in range(len(sel.candidates)):
        for b in range(len(sel.candidates)):
            if sel.n_params[a] > sel.n_params[b] and sel.objective[a] > sel.objective[b]:
                assert sel.wic[a] > sel.wic[b], (sel.candidates[a], sel.candidates[b])
    for name in ("WN", "RW"):
        assert sel.p_value[sel.candidates.index(name)] < 0.05
    best = sel.components[sel.order[0]]
    assert [c["kind"] for c in best] == ["WN", "RW"]
    for c in best:
        lo, hi = c["ci"]["sqrt_q"]
        assert 0 < lo < c["kf"]["sqrt_q"] < hi


def test_dominance_rule_on_a_constructed_case():
    """A noisy optimism cannot make a dominated model win: M2 (p = 4) has a larger objective than
    M1 (p = 2) but a tiny optimism; its WIC is raised to M1's, and it ranks after it."""
    from estimator.selection import dominance_wic

    wic = dominance_wic([2, 4, 3], [10.0, 10.5, 5.0], [4.0, 0.1, 6.0])
    assert wic == [14.0, 14.0, 11.0]


def test_too_many_parameters_for_the_scales_is_refused():
    x = jax.random.normal(jax.random.key(1), (64,))
    with pytest.raises(ValueError, match="has 10 parameters but the wavelet variance has only 5 scales"):
        select(x, 100.0)
    with pytest.raises(ValueError, match="criterion must be one of"):
        select(x, 100.0, ["WN"], criterion="aic")


@pytest.mark.slow
def test_bootstrap_criterion_runs_and_is_reproducible(wn_rw_series):
    """The bootstrap optimism (B = 30 refits of the union) is positive, reproducible for a key, and
    ranks WN+RW first as the asymptotic one does."""
    a = select(wn_rw_series, 100.0, CANDIDATES, criterion="bootstrap", b=30, key=4)
    b = select(wn_rw_series, 100.0, CANDIDATES, criterion="bootstrap", b=30, key=4)
    assert a.wic == b.wic and a.best == "WN+RW"
    assert all(o > 0 for o in a.optimism)
