"""The CRLB (Whittle information of the differences) against the exact Gaussian Fisher information
of the dense covariance, and the Whittle ML estimator's Monte Carlo variance against the CRLB."""

import math

import jax
import jax.numpy as jnp
import pytest

from estimator.crlb import NOT_IDENTIFIABLE_REL_SD, crlb, exact_fisher, whittle_information
from estimator.layout import layout_of
from estimator.mle import MLEFit, fit_mle, mle_core
from sim.imu_models import NoiseModel

FREQ = 10.0
CASES = {
    "WN+RW": [{"sqrt_q": 1e-2}, {"sqrt_q": 3e-2}],
    "WN+QN+RW": [{"sqrt_q": 1e-2}, {"Q": 1e-2}, {"sqrt_q": 3e-2}],
    "QN+GM": [{"Q": 1e-2}, {"sqrt_q": 2e-2, "tau": 1.0}],
    "WN+DR": [{"sqrt_q": 1e-2}, {"omega": 1e-3}],
    "RW+DR": [{"sqrt_q": 1e-2}, {"omega": 1e-3}],
}


def _u(model):
    return jnp.concatenate([c.to_unconstrained() for c in model.components])


def _variances_ratio(spec, kf, n):
    model = NoiseModel.from_continuous(spec, kf, FREQ)
    fw = whittle_information(layout_of(model.kinds), _u(model), n)
    fe = exact_fisher(model, n)
    return jnp.diagonal(jnp.linalg.inv(fw)) / jnp.diagonal(jnp.linalg.inv(fe))


@pytest.mark.parametrize("spec", sorted(CASES))
def test_whittle_bound_matches_exact_fisher(spec):
    """The CRLB variances (diagonal of F^-1) agree with the exact Gaussian ones at N = 1024 within
    2% (the Whittle approximation's error is O(1/N) relative for well-identified parameters)."""
    ratio = _variances_ratio(spec, CASES[spec], 1024)
    assert bool(jnp.all(jnp.abs(ratio - 1.0) < 0.02)), ratio


@pytest.mark.slow
def test_whittle_bound_matches_exact_fisher_gm_2048():
    """N = 2048 with a GM of 5 samples' correlation time (seen: within 1.9%; a GM of 20 samples at this
    length is 2.4-3.7% off, the O(1) edge terms of the exact information not yet small)."""
    ratio = _variances_ratio("WN+GM+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-1, "tau": 0.5}, {"sqrt_q": 3e-2}], 2048)
    assert bool(jnp.all(jnp.abs(ratio - 1.0) < 0.02)), ratio


def test_crlb_closed_forms():
    """White noise alone: Var(log sigma2) = 2 / M exactly for the Whittle information over the M - 1
    non-zero ordinates (S = 4 sigma2 sin^2, d log S / d log sigma2 = 1), so the KF sqrt_q has relative
    SD sqrt(1 / (2 (M - 1))). RW + DR: Var(mu) = gamma2 / M (the mean of white differences)."""
    n = 4096
    c = crlb("WN", FREQ, n, [{"sqrt_q": 1e-3}])
    assert math.isclose(float(c.kf_rel_sd[0]), math.sqrt(0.5 / (n - 2)), rel_tol=1e-9)
    c = crlb("RW+DR", FREQ, n, [{"sqrt_q": 1e-2}, {"omega": 1e-3}])
    gamma2, mu = 1e-4 / FREQ, 1e-3 / FREQ
    assert math.isclose(float(c.kf_sd[1]), FREQ * math.sqrt(gamma2 / (n - 1)), rel_tol=1e-9)
    assert math.isclose(float(c.kf[1]), mu * FREQ, rel_tol=1e-12)


def test_crlb_scales_and_identifiability():
    """The relative SD falls like 1/sqrt(N) for a white-noise-dominated parameter, and a tiny RW under a
    large WN at a short length is flagged as not identifiable."""
    kf = [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-5}]
    a, b = crlb("WN+RW", FREQ, 2**12, kf), crlb("WN+RW", FREQ, 2**16, kf)
    assert math.isclose(float(a.kf_rel_sd[0] / b.kf_rel_sd[0]), 4.0, rel_tol=0.01)
    assert not bool(a.identifiable()[1]) and float(a.kf_rel_sd[1]) > NOT_IDENTIFIABLE_REL_SD
    assert bool(a.identifiable()[0])


def test_crlb_bad_input():
    with pytest.raises(ValueError, match="n must be"):
        crlb("WN", FREQ, 3, [{"sqrt_q": 1e-3}])
    with pytest.raises(ValueError, match="KF table"):
        crlb("WN", FREQ, 1024)


def _mc_ratio(spec, kf, n, reps, seed=1):
    model = NoiseModel.from_continuous(spec, kf, FREQ)
    layout = layout_of(spec)
    keys = jax.random.split(jax.random.key(seed), reps)
    xs = jax.vmap(lambda k: model.simulate(k, n))(keys)
    # started at the truth: the test is about the ML estimator's spread, not about its start
    fits = jax.vmap(lambda x: mle_core(x, _u(model), layout, FREQ))(xs)
    assert float(jnp.mean(fits.converged)) > 0.95
    bound = crlb(model, FREQ, n)
    vals = jnp.stack([v for d in fits.kf() for v in d.values()], axis=1)
    err = vals / bound.kf - 1.0
    return jnp.var(err, axis=0) / jnp.square(bound.kf_rel_sd)


def test_mle_variance_attains_crlb_fast():
    """Cheap version: WN+RW at N = 2^12, R = 256; the variance ratio's SE is sqrt(2/R) = 8.8%, the
    tolerance 3.5 SE."""
    reps = 256
    ratio = _mc_ratio("WN+RW", CASES["WN+RW"], 2**12, reps)
    assert bool(jnp.all(jnp.abs(ratio - 1.0) < 3.5 * math.sqrt(2.0 / reps))), ratio


def test_mle_variance_attains_crlb_without_random_walk():
    """WN+DR at N = 2^12, R = 200: fitted on x less its line (on the differences the edge term cost the
    WN 1.45x the bound's variance); the drift by the least-squares slope. Tolerance 3.5 SE, SE = 10%."""
    reps = 200
    ratio = _mc_ratio("WN+DR", CASES["WN+DR"], 2**12, reps)
    assert bool(jnp.all(jnp.abs(ratio - 1.0) < 3.5 * math.sqrt(2.0 / reps))), ratio


@pytest.mark.slow
def test_mle_variance_attains_crlb_2_16():
    """WN+GM+RW at N = 2^16, R = 800 (SE of the variance ratio sqrt(2/R) = 5%): within 10% (seen with the
    plain-spectrum Whittle: 1.057, 0.985, 1.016, 0.995; 22 min on the shared 2-core machine)."""
    kf = [{"sqrt_q": 1e-2}, {"sqrt_q": 5e-2, "tau": 2.0}, {"sqrt_q": 2e-2}]
    ratio = _mc_ratio("WN+GM+RW", kf, 2**16, 800)
    print("variance ratio MC / CRLB:", ratio.tolist())
    assert bool(jnp.all(jnp.abs(ratio - 1.0) < 0.10)), ratio


def test_fit_mle_from_gmwm_start():
    """The public API: started from the GMWM fit, the ML fit reaches a likelihood at least as high as the
    start's and as the truth's, and returns a KF table of the GMWM shape."""
    kf = CASES["WN+RW"]
    model = NoiseModel.from_continuous("WN+RW", kf, FREQ)
    n = 2**12
    x = model.simulate(jax.random.key(3), n)
    f = fit_mle(x, "WN+RW", FREQ)
    assert isinstance(f, MLEFit) and bool(f.converged)
    assert float(f.objective) <= float(f.start_objective)
    from estimator.mle import periodogram, whittle_objective

    truth = whittle_objective(layout_of("WN+RW"), _u(model), periodogram(jnp.diff(x)), n - 1, jnp.full(2, -jnp.inf))
    assert float(f.objective) <= float(truth) + 1e-12
    assert [set(d) for d in f.kf()] == [{"sqrt_q"}, {"sqrt_q"}]
    d = f.to_dict()
    assert d["method"] == "mle" and [c["kind"] for c in d["components"]] == ["WN", "RW"]
    for c, row in zip(d["components"], kf, strict=True):
        for k, v in row.items():
            assert abs(c["kf"][k] / v - 1) < 0.3
