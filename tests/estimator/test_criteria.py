"""Selection criteria (estimator/criteria.py): prices, the rules on known objective values, the
select() wiring and a small Monte Carlo (slow) of the consistent criterion against the WIC."""

import math

import jax
import pytest

from estimator.criteria import (
    CRITERIA,
    DEFAULT_CRITERION,
    RW_DISGUISE_BIAS,
    UNIT_ROOT_BIAS,
    choose,
    criterion_values,
    dominance,
    price,
    ranking,
    rw_in_disguise,
)
from estimator.selection import select

CANDIDATES = ["WN", "RW", "QN", "WN+RW", "QN+RW", "WN+QN+RW"]


def test_prices_are_the_closed_forms():
    n = 2**18
    assert price("asymptotic", n) == price("bootstrap", n) == 2.0
    assert price("hq", n) == pytest.approx(2 * math.log(18 * math.log(2)), rel=1e-15)  # 5.0 at 2^18
    assert price("bic", n) == pytest.approx(18 * math.log(2), rel=1e-15)  # 12.5
    assert price("hq", 2**20) > price("hq", 2**18)  # grows without bound: consistent
    with pytest.raises(ValueError, match=r"criterion must be one of \('asymptotic', 'bootstrap', 'hq', 'bic'\), got 'aic'"):
        price("aic", n)
    with pytest.raises(ValueError, match="N >= 16, got 8"):
        price("bic", 8)


def test_a_spurious_term_wins_under_the_wic_and_loses_under_the_consistent_criteria():
    """WN+RW (p = 2, Q = 20, optimism 4) against WN+GM+RW (p = 4, Q = 12, optimism 8): a drop of 8
    for 2 effective parameters beats the WIC's price (2 each: 24 > 20) but not 2 log log N = 5.05
    (30.1 < 32.2) nor log N = 12.5 at N = 2^18. A drop of 60 (a true term) wins under all three."""
    n, p, opt = 2**18, [2, 4], [4.0, 8.0]
    assert choose("asymptotic", p, [20.0, 12.0], opt, [False, False], n=n) == 1
    assert choose("hq", p, [20.0, 12.0], opt, [False, False], n=n) == 0
    assert choose("bic", p, [20.0, 12.0], opt, [False, False], n=n) == 0
    c = price("hq", n)
    assert criterion_values("hq", p, [20.0, 12.0], opt, n) == pytest.approx([20 + 2 * c, 12 + 4 * c], rel=1e-15)
    for crit in ("asymptotic", "hq", "bic"):
        assert choose(crit, p, [72.0, 12.0], opt, [False, False], n=n) == 1, crit


def test_the_wic_is_unchanged_by_the_refactor():
    """criterion "asymptotic" is Q + optimism with the old dominance rule, bit for bit."""
    from estimator.selection import dominance_wic

    p, q, o = [2, 4, 3], [10.0, 10.5, 5.0], [4.0, 0.1, 6.0]
    assert criterion_values("asymptotic", p, q, o, 4096) == dominance_wic(p, q, o) == [14.0, 14.0, 11.0]


def test_dominance_ties_and_white_noise_in_disguise():
    # a dominated candidate (more parameters, larger objective) is raised to its dominator's value
    assert dominance([2, 4], [10.0, 11.0], [30.0, 11.1]) == [30.0, 30.0]
    # a tie goes to fewer parameters, then to the name
    assert ranking([5.0, 5.0, 5.0], [4, 2, 2], ["a", "c", "b"], [False] * 3) == [2, 1, 0]
    # a candidate with a GM faster than 2 dt ranks after every candidate without, whatever its value
    assert ranking([1.0, 9.0, 5.0], [2, 2, 3], ["x", "y", "z"], [True, False, False]) == [2, 1, 0]
    assert choose("hq", [2, 2], [0.0, 50.0], [4.0, 4.0], [True, False], n=4096) == 1


def test_select_uses_the_criterion(wn_rw_series):
    """select(): the default is the consistent criterion, its value Q + c(N) optimism / 2 (dominance
    aside), its name in the JSON; the WIC path gives Q + optimism on the same fits."""
    hq = select(wn_rw_series, 100.0, CANDIDATES)
    wic = select(wn_rw_series, 100.0, CANDIDATES, criterion="asymptotic")
    assert hq.criterion == DEFAULT_CRITERION == "hq" and hq.to_dict()["criterion"] == "hq"
    assert hq.objective == wic.objective and hq.optimism == wic.optimism
    c = price("hq", 4096)
    want = criterion_values("hq", hq.n_params, hq.objective, hq.optimism, 4096)
    assert hq.wic == want
    assert wic.wic == criterion_values("asymptotic", hq.n_params, hq.objective, hq.optimism, 4096)
    raw = [q + 0.5 * c * o for q, o in zip(hq.objective, hq.optimism, strict=True)]
    assert all(w >= r - 1e-12 for w, r in zip(hq.wic, raw, strict=True))
    assert hq.best == "WN+RW"
    from estimator.report import selection_header

    assert f"c = 2 log log N = {c:.3f}" in selection_header(hq.to_dict())


def test_the_cli_lists_the_criteria_of_the_estimator():
    from faces import select_cmd

    assert select_cmd.CRITERIA == CRITERIA and select_cmd.DEFAULT_CRITERION == DEFAULT_CRITERION


@pytest.mark.slow
def test_small_monte_carlo_the_consistent_criterion_finds_wn_rw():
    """R = 25 WN+RW series (N = 2^16, 100 Hz; CRLB relative SD of the RW 9%) ranked among the 7
    sub-models of WN+GM+RW: the default picks the truth in at least 20 (if its rate were 80%, fewer
    than 20 has probability 0.38; the study measures ~95%, where fewer than 20 has probability 0.007),
    and at least as often as the WIC, which adds the spurious GM."""
    from estimator.selection import count_params, equivalent_masks
    from sim.imu_models import PROCESSES
    from validation.study_selection import candidates_of, selection_records, union_u

    union = ("WN", "GM", "RW")
    cands = candidates_of(union)

    eq = equivalent_masks(union, cands)
    counts = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
    n = 2**16
    u = union_u("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 2e-4}], union)
    obj, opt, dis, _ = selection_records(jax.random.key(3), u, union, n, 25, eq, counts)
    p = [count_params(c) for c in cands]
    truth = ["+".join(c) for c in cands].index("WN+RW")
    hits = {}
    for crit in ("asymptotic", DEFAULT_CRITERION):
        hits[crit] = sum(
            choose(crit, p, o.tolist(), g.tolist(), d.tolist(), n=n) == truth for o, g, d in zip(obj, opt, dis, strict=True)
        )
    assert hits[DEFAULT_CRITERION] >= 20, hits
    assert hits[DEFAULT_CRITERION] >= hits["asymptotic"], hits


def test_rw_in_disguise_is_the_unit_root_threshold():
    """``N (1 - phi) < 26`` with ``phi = exp(-1 / (f tau))``: the threshold correlation time is
    ``tau* = -1 / (f log(1 - 26 / N))`` (about T / 26); just above it the GM is an RW in disguise; the
    GMWM threshold is above the Dickey-Fuller floor."""
    assert RW_DISGUISE_BIAS >= UNIT_ROOT_BIAS == 14.1
    n, f = 2**18, 100.0
    star = -1.0 / (f * math.log1p(-RW_DISGUISE_BIAS / n))
    assert star == pytest.approx(n / f / RW_DISGUISE_BIAS, rel=1e-4)  # 100.8 s
    assert rw_in_disguise(1.001 * star, n, f) and not rw_in_disguise(0.999 * star, n, f)
    assert rw_in_disguise(math.inf, n, f)  # phi = 1
    assert not rw_in_disguise(None, n, f) and not rw_in_disguise(math.nan, n, f)
    assert not rw_in_disguise(10.0, n, f)  # the harness's 10 s GM at 44 min
    assert rw_in_disguise(150.0, n, f) and not rw_in_disguise(150.0, n, f, bias=UNIT_ROOT_BIAS)


def test_a_slow_gm_has_the_wv_of_the_rw_of_its_innovation_variance():
    """The docstring's formula: for dt << t << tau the GM's Haar WV is the RW's (gamma2 = sigma2)
    times ``1 - 3 t / (8 tau)`` (closed forms of sim.imu_models); at tau = T / 14.1 the largest
    dyadic scale T / 4 still holds about a third of the RW's WV."""
    import jax.numpy as jnp

    from sim.imu_models.gauss_markov import ar1_haar_wv

    n, f = 2**18, 100.0
    m = jnp.asarray([2.0**j for j in range(10, 17)])  # scales in samples: 10 s to 11 min, >> dt
    rw = (m * m + 2.0) / (12.0 * m)  # RW of gamma2 = 1
    tau = 100.0 * n / f
    b = 1.0 / (f * tau)
    ratio = ar1_haar_wv(math.exp(-b), 1.0, m, b) / rw
    first = 3.0 * (m / f) / (8.0 * tau)
    assert jnp.all(jnp.abs((1.0 - ratio) / first - 1.0) < 5e-3)
    b = UNIT_ROOT_BIAS / n  # N (1 - phi) = 14.1 to first order
    top = float(ar1_haar_wv(math.exp(-b), 1.0, m[-1:], b)[0] / rw[-1])
    assert 0.25 < top < 0.4


def test_a_candidate_with_an_rw_in_disguise_ranks_after_those_without():
    # best by value, but holding an RW in disguise: after every candidate without; white noise in disguise last
    assert ranking([1.0, 9.0, 5.0], [3, 2, 2], ["x", "y", "z"], [False] * 3, [True, False, False]) == [2, 1, 0]
    assert ranking([1.0, 9.0, 5.0], [3, 2, 2], ["x", "y", "z"], [False, False, True], [True, False, False]) == [1, 0, 2]
    assert choose("hq", [3, 2], [0.0, 50.0], [6.0, 4.0], [False, False], n=4096, rw_disguised=[True, False]) == 1
    assert choose("hq", [3, 2], [0.0, 50.0], [6.0, 4.0], [False, False], n=4096) == 0  # without the flag


@pytest.mark.slow  # compiles the WN+GM+RW union's select (27 min on the loaded 2-core machine)
def test_select_flags_a_gm_standing_in_for_the_rw(wn_rw_series):
    """WN+RW data (N = 4096, 41 s) offered WN+RW and WN+GM: the GM's fitted tau runs far beyond
    T / 26 = 1.6 s, so WN+GM is flagged (JSON key ``rw_in_disguise``) and ranks after WN+RW."""
    from estimator.report import ranking_table

    sel = select(wn_rw_series, 100.0, ["WN+RW", "WN+GM"])
    d = sel.to_dict()
    gm = next(r for r in d["ranking"] if r["model"] == "WN+GM")
    tau = next(c["kf"]["tau"] for c in gm["components"] if c["kind"] == "GM")
    assert tau > 4096 / 100.0 / RW_DISGUISE_BIAS and gm.get("rw_in_disguise") is True
    assert d["best"] == "WN+RW" and gm["rank"] == 2
    assert "rw_in_disguise" not in d["ranking"][0]
    assert "random walk in disguise" in ranking_table(d)[1][1][-1]
