"""The bootstrap's fast path (estimator.bootstrap_fast) against the estimator's own pieces: the
blocked recurrence against a sequential one, the simulation against NoiseModel.simulate (same
draws), the pilot variances against the covariance's diagonal, the warm refits against the full
estimator, and the fast bootstrap against bootstrap(..., fast=False)."""

import jax
import jax.numpy as jnp
import pytest

from estimator.bootstrap_fast import ar1_recurrence, model_wv_variances, simulate_blocked, warm_refit
from estimator.core import scales
from estimator.covariance import model_wv_covariances
from estimator.gmwm import fit
from estimator.inference import bootstrap, refit_wv, simulate_wv
from estimator.layout import layout_of
from sim.imu_models import NoiseModel


def sequential(b, phi):
    def step(x, bk):
        x = phi * x + bk
        return x, x

    return jax.lax.scan(step, jnp.zeros(()), b)[1]


@pytest.mark.parametrize("n", [1, 33, 1000, 40_000])
@pytest.mark.parametrize("beta_dt", [0.0, 1e-4, 0.1, 3.0, None])
def test_blocked_recurrence_is_the_sequential_one(n, beta_dt):
    """x_k = phi x_{k-1} + b_k by blocks equals the step-by-step recurrence (to 1e-12 of its scale),
    for the cumulative sum (phi = 1), phi near 1, phi small and a negative phi (None: phi = -0.7)."""
    b = jax.random.normal(jax.random.key(n), (n,))
    phi, bdt = (jnp.asarray(-0.7), jnp.asarray(jnp.nan)) if beta_dt is None else (jnp.exp(-beta_dt), jnp.asarray(beta_dt))
    got = ar1_recurrence(b, phi, bdt)
    want = sequential(b, phi)
    assert got.shape == (n,)
    assert float(jnp.max(jnp.abs(got - want))) <= 1e-12 * float(jnp.max(jnp.abs(want)) + 1.0)


def test_blocked_simulation_has_the_same_draws():
    """simulate_blocked is NoiseModel.simulate (same subkeys and normals) up to rounding, with a QN
    term (its own simulate), and so are the bootstrap's wavelet variances."""
    kf = [{"sqrt_q": 1e-3}, {"Q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]
    model = NoiseModel.from_continuous("WN+QN+GM+RW", kf, 100.0)
    key = jax.random.key(5)
    a, b = model.simulate(key, 5000), simulate_blocked(model, key, 5000)
    assert float(jnp.max(jnp.abs(a - b))) <= 1e-12 * float(jnp.max(jnp.abs(a)))
    keys = jax.random.split(key, 3)
    from estimator.bootstrap_fast import simulate_wv_blocked

    w1 = simulate_wv(model, keys, 5000, 10, False, jnp.inf)
    w2 = simulate_wv_blocked(model, keys, 5000, 10, False, jnp.inf)
    assert jnp.allclose(w1, w2, rtol=1e-10, atol=0.0)


def test_pilot_variances_are_the_covariance_diagonal():
    layout, n, levels = layout_of("WN+GM+RW"), 3000, 10
    us = jnp.asarray([[-6.0, -3.0, -10.0, -14.0], [-5.0, -1.0, -9.0, -12.0]])

    def spectra(f):
        return jax.vmap(lambda u: NoiseModel(layout.components(u)).difference_spectrum(f))(us)

    full = model_wv_covariances(spectra, n, levels)
    diag = model_wv_variances(spectra, n, levels)
    assert jnp.allclose(diag, jnp.diagonal(full, axis1=1, axis2=2), rtol=1e-12, atol=0.0)


@pytest.fixture(scope="module")
def replicates():
    model = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)
    n = 2**12
    res = fit(model.simulate(jax.random.key(0), n), "WN+GM+RW", 400.0)
    nus = simulate_wv(res.model, jax.random.split(jax.random.key(1), 6), n, res.wv.levels, False, jnp.inf)
    return res, nus, n


@pytest.mark.slow  # compiles the full estimator and the warm path (minutes on the loaded 2-core CPU)
@pytest.mark.parametrize("weighting", ["diag", "full"])
def test_warm_refits_are_the_estimators(replicates, weighting):
    """The warm refits reach the full estimator's optimum (objective to 1e-9, parameters to 1e-6),
    under the same per-replication pilot weighting."""
    res, nus, n = replicates
    layout, tau = layout_of(res.kinds), scales(nus.shape[1])
    core, _, _ = refit_wv(nus, tau, layout, weighting, n, 1.0)
    u, obj, conv, kept = warm_refit(nus, res.u, tau, layout, weighting, n, 1.0)
    assert bool(jnp.all(kept)) and bool(jnp.all(conv))
    assert jnp.allclose(obj, core.objective[:, -1], rtol=1e-9, atol=1e-12)
    assert jnp.allclose(u, core.u[:, -1], rtol=0.0, atol=1e-6)


@pytest.mark.slow  # compiles the full estimator and the warm path (minutes on the loaded 2-core CPU)
def test_a_warm_run_that_fails_falls_back_to_the_full_estimator(replicates):
    """With two LM steps from a start far away the warm runs do not converge: every replication is
    then the full estimator's (the same values as refit_wv with max_steps = 2)."""
    res, nus, n = replicates
    layout, tau = layout_of(res.kinds), scales(nus.shape[1])
    core, _, _ = refit_wv(nus, tau, layout, "diag", n, 1.0, max_steps=2)
    far = res.u + jnp.asarray([3.0, 4.0, -5.0, 6.0])
    u, obj, conv, kept = warm_refit(nus, far, tau, layout, "diag", n, 1.0, max_steps=2)
    assert not bool(jnp.any(kept))
    assert jnp.allclose(obj, core.objective[:, -1], rtol=1e-9, atol=0.0)
    assert jnp.allclose(u, core.u[:, -1], rtol=0.0, atol=1e-9)
    assert jnp.array_equal(conv, core.converged[:, -1])


@pytest.mark.slow  # compiles the full estimator and the warm path (minutes on the loaded 2-core CPU)
def test_the_fast_bootstrap_is_the_full_one(replicates):
    """bootstrap (fast) and bootstrap(fast=False): the same draws, the same refits (to 1e-6 in the
    links), the same standard errors and p-value."""
    res, _, _ = replicates
    fast, full = bootstrap(res, 2, 12), bootstrap(res, 2, 12, fast=False)
    assert jnp.allclose(fast.nu_star, full.nu_star, rtol=1e-10, atol=0.0)
    assert jnp.allclose(fast.kf_links, full.kf_links, rtol=0.0, atol=1e-6)
    assert jnp.allclose(fast.intervals.kf_se, full.intervals.kf_se, rtol=1e-5)
    assert float(fast.p_value) == float(full.p_value)
