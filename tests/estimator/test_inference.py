"""Inference: link coordinates, the sandwich covariance, the QN cumulant term, asymptotic and
bootstrap intervals (calibration against the estimator's own Monte Carlo spread)."""

import math

import jax
import jax.numpy as jnp
import pytest

from estimator.gmwm import fit, fit_many
from estimator.inference import (
    asymptotic_intervals,
    bootstrap,
    link_names,
    links,
    model_covariance,
    sandwich,
    simulate_wv,
)
from estimator.inference import make_intervals as _intervals
from estimator.layout import layout_of
from sim.imu_models import GaussMarkov, NoiseModel, QuantizationNoise

WN_RW = ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3}], 100.0)


def _u_of(model):
    return jnp.concatenate([c.to_unconstrained() for c in model.components])


def test_links_match_the_process_conversions():
    """The link coordinates are logs of the processes' own KF conversions and discrete
    parameters (phi's link is log(beta dt) = log(-log phi)); to 1e-12 relative, float64 rounding."""
    spec = "WN+QN+GM+RW+DR"
    kf = [{"sqrt_q": 2e-4}, {"Q": 3e-3}, {"sqrt_q": 1e-5, "tau": 300.0}, {"sqrt_q": 4e-6}, {"omega": 2e-7}]
    freq = 250.0
    model = NoiseModel.from_continuous(spec, kf, freq)
    layout = layout_of(model.kinds)
    l_est, l_kf = links(layout, _u_of(model), freq)
    est_names, kf_names = link_names(layout)
    for (i, name), value in zip(kf_names, l_kf, strict=True):
        ref = float(model.to_continuous(freq)[i][name])
        assert math.exp(float(value)) == pytest.approx(ref, rel=1e-12), name
    for (i, name), value in zip(est_names, l_est, strict=True):
        ref = float(model.components[i].params[name])
        got = math.exp(-math.exp(float(value))) if name == "phi" else math.exp(float(value))
        assert got == pytest.approx(abs(ref), rel=1e-12), name


def test_sandwich_is_the_gmm_formula_and_reduces_for_the_efficient_weighting():
    """A^+ (W V W^T) A^+T equals (G'OG)^-1 G'O V O G (G'OG)^-1 (explicit inverses), and with
    O = V^-1 it equals (G' V^-1 G)^-1; to 1e-9 relative (conditioning of the explicit inverses)."""
    model = NoiseModel.from_continuous(
        "WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 0.15, "tau": 0.05}, {"sqrt_q": 0.025}], 100.0
    )
    layout = layout_of(model.kinds)
    tau = 2.0 ** jnp.arange(1, 14)

    @jax.jit
    def both(u):
        mask = jnp.ones(3)
        v = model_covariance(layout, u, mask, jnp.sum(layout.component_wv(u, tau), axis=0), 2**15, 1.0)
        g = jax.jacfwd(lambda w: jnp.sum(layout.component_wv(w, tau), axis=0))(u)
        w_diag = jnp.diag(1 / jnp.sqrt(jnp.diagonal(v)))
        omega = w_diag.T @ w_diag
        bread = jnp.linalg.inv(g.T @ omega @ g)
        ref = bread @ g.T @ omega @ v @ omega @ g @ bread
        w_full = jnp.linalg.inv(jnp.linalg.cholesky(v))
        eff = jnp.linalg.inv(g.T @ jnp.linalg.inv(v) @ g)
        return ref, sandwich(layout, u, mask, tau, w_diag, v), eff, sandwich(layout, u, mask, tau, w_full, v)

    for ref, got in zip(*[iter(both(_u_of(model)))] * 2, strict=True):
        scale = jnp.sqrt(jnp.outer(jnp.diagonal(ref), jnp.diagonal(ref)))
        assert float(jnp.max(jnp.abs(got - ref) / scale)) < 1e-9


def test_quantization_noise_covariance_has_its_fourth_cumulant():
    """Pure QN: the variance of nu_hat_j over R = 4000 simulations agrees with the model covariance
    (Gaussian part + the uniform's fourth cumulant) within 4 Monte Carlo SE at the four smallest
    scales (SE of a sample variance ~ var sqrt(2 / R) = 2.2%, nu_hat being nearly normal), while
    the Gaussian part alone is 45% too large at scale 1 (the closed form: (140/144) / (140/144 - 36/120))."""
    n, reps, levels = 2**10, 4000, 4
    qn = QuantizationNoise(1e-2)
    layout = layout_of(("QN",))
    u = qn.to_unconstrained()
    nu = jax.jit(
        lambda k: simulate_wv(NoiseModel((qn,)), jax.random.split(k, reps), n, levels, False, jnp.float64(jnp.inf))
    )(jax.random.key(5))
    emp = jnp.var(nu, axis=0, ddof=1)
    tau = 2.0 ** jnp.arange(1, levels + 1)
    v = jnp.diagonal(model_covariance(layout, u, jnp.ones(1), qn.theoretical_wv(tau), n, 1.0))
    se = math.sqrt(2.0 / reps)
    assert float(jnp.max(jnp.abs(emp / v - 1.0))) < 4 * se
    gaussian_only = v[0] - (-1.2) * float(qn.theoretical_wv(2.0)) ** 2 / (n - 1)
    assert float(gaussian_only / v[0]) == pytest.approx((140 / 144) / (140 / 144 - 36 / 120), rel=1e-2)


@pytest.fixture(scope="module")
def wn_rw_batch():
    spec, kf, freq = WN_RW
    model = NoiseModel.from_continuous(spec, kf, freq)
    reps = 200
    xs = jax.vmap(lambda k: model.simulate(k, 2**12))(jax.random.split(jax.random.key(2), reps))
    return model, xs, fit_many(xs, spec, freq)


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_asymptotic_intervals_are_calibrated(wn_rw_batch):
    """Over R = 200 fits of WN+RW at N = 2^12: the mean delta-method se of each log KF parameter
    matches the Monte Carlo sd of the estimates within 4 SE of a sample sd (SE ~ sd / sqrt(2R) = 5%),
    and the 95% intervals cover the truth at a rate within 4 binomial SE (4 x 1.5%) of 95%."""
    model, xs, res = wn_rw_batch
    freq = WN_RW[2]
    ci = asymptotic_intervals(res)
    truth = jnp.exp(links(layout_of(model.kinds), _u_of(model), freq)[1])
    reps = xs.shape[0]
    for j in range(truth.shape[0]):
        sd = float(jnp.std(jnp.log(ci.kf[:, j]), ddof=1))
        assert float(jnp.mean(ci.kf_se[:, j])) / sd == pytest.approx(1.0, abs=4 / math.sqrt(2 * reps))
        rate = float(jnp.mean((ci.kf_low[:, j] <= truth[j]) & (truth[j] <= ci.kf_high[:, j])))
        assert abs(rate - 0.95) < 4 * math.sqrt(0.95 * 0.05 / reps), rate
    assert bool(jnp.all(ci.kf_low > 0)) and bool(jnp.all(ci.est_low > 0))


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_boundary_component_has_one_sided_interval():
    """A component at its boundary gets the one-sided [0, upper] of its amplitude (issue 17;
    estimator/boundary.py), the others one around their estimate, above zero."""
    x = GaussMarkov(0.5, 1e-4).simulate(jax.random.key(4), 2**12)
    res = fit(x, "WN+QN", 100.0)
    table = asymptotic_intervals(res).table()
    assert [bool(b) for b in res.at_boundary] == [False, True]
    q_lo, q_hi = table[1]["kf"]["Q"]
    assert q_lo == 0.0 and q_hi is not None and 0.0 < q_hi < math.inf
    lo, hi = table[0]["kf"]["sqrt_q"]
    assert 0 < lo < float(res.kf()[0]["sqrt_q"]) < hi


def test_phi_interval_stays_inside_the_unit_interval():
    """phi's interval is built on log(beta dt) and mapped by phi = exp(-exp(l)), decreasing: even a
    huge se gives 0 < low < phi < high < 1 (checked at phi = 0.999, se = 3 on the link scale)."""
    layout = layout_of(("GM",))
    l_est = jnp.array([math.log(-math.log(0.999)), math.log(1e-4)])
    ci = _intervals(layout, l_est, jnp.array([3.0, 0.1]), jnp.zeros(2), jnp.ones(2), jnp.array([True]), 0.95, "x")
    assert 0 < float(ci.est_low[0]) < 0.999 < float(ci.est_high[0]) < 1


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_bootstrap_agrees_with_the_delta_method_and_is_reproducible(wn_rw_batch):
    """B = 40 bootstrap refits of one WN+RW fit: the bootstrap sd of each log KF parameter is the
    delta-method se within 4 SE of a sample sd from B draws (4 / sqrt(2B) = 45%); the same key gives
    the same result; the bootstrap p-value is (1 + #{Q* >= Q}) / (B + 1)."""
    _, _, batch = wn_rw_batch
    res = jax.tree.map(lambda a: a[0], batch)  # one fit of the batch (no new compilation of fit)
    b = 40
    boot = bootstrap(res, 3, b)
    again = bootstrap(res, 3, b)
    assert jnp.array_equal(boot.kf_links, again.kf_links)
    asym = asymptotic_intervals(res)
    ratio = boot.intervals.kf_se / asym.kf_se
    assert float(jnp.max(jnp.abs(ratio - 1.0))) < 4 / math.sqrt(2 * b), ratio
    assert float(boot.p_value) == pytest.approx((1 + int(jnp.sum(boot.objective >= res.objective))) / (b + 1))
    assert bool(jnp.all(boot.converged))
    pct = bootstrap(res, 3, b, method="percentile").intervals
    assert bool(jnp.all(pct.kf_low < pct.kf)) and bool(jnp.all(pct.kf < pct.kf_high))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"b": 1}, "B must be an integer >= 2"),
        ({"method": "bca"}, "bootstrap method must be one of"),
        ({"level": 95}, "confidence level must be a float"),
    ],
)
def test_bootstrap_bad_arguments_are_named(wn_rw_batch, kwargs, match):
    res = jax.tree.map(lambda a: a[0], wn_rw_batch[2])
    with pytest.raises(ValueError, match=match):
        bootstrap(res, **kwargs)
