"""The bootstrap's fast path (estimator.bootstrap_fast) against the estimator's own pieces: the
blocked recurrence against a sequential one, the blocked simulation against NoiseModel.simulate
(same draws), the innovations sampler against the model's closed-form covariance (same law), the
pilot variances against the covariance's diagonal, the warm refits against the full estimator,
and the fast bootstrap's refits against the full estimator on its own series."""

import jax
import jax.numpy as jnp
import pytest

from estimator.bootstrap_fast import (
    ar1_recurrence,
    innovation_gains,
    innovations_series,
    model_wv_variances,
    simulate_blocked,
    simulate_innovations,
    simulate_wv_innovations,
    state_space,
    warm_refit,
)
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


def model_covariance_matrix(model, n):
    """The closed-form covariance of n samples: WN sigma2 I, GM P phi^|i-j|, RW gamma2 min(i, j) (r_0 = 0)."""
    i = jnp.arange(n)
    cov = jnp.zeros((n, n))
    for c in model.components:
        if c.kind == "WN":
            cov = cov + c.sigma2 * jnp.eye(n)
        elif c.kind == "GM":
            cov = cov + c.stationary_variance * c.phi ** jnp.abs(i[:, None] - i[None, :])
        elif c.kind == "RW":
            cov = cov + c.gamma2 * jnp.minimum(i[:, None], i[None, :])
    return cov


@pytest.mark.parametrize(
    "kinds,kf",
    [
        ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 0.2}, {"sqrt_q": 1e-3}]),
        ("WN+GM+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 0.05}, {"sqrt_q": 1e-2, "tau": 2.0}, {"sqrt_q": 1e-3}]),
        ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-3}]),
        ("WN+GM", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-2, "tau": 0.5}]),
    ],
)
def test_innovations_sampler_has_the_models_law(kinds, kf):
    """The innovations form is linear in its normals e, x = L e: L L^T must be the model's covariance
    (closed form, brute force over n = 300 samples) to rounding, so the series have exactly the law of
    NoiseModel.simulate's (both Gaussian, mean zero). Also with Riccati chunks of 16 (early stop)."""
    model = NoiseModel.from_continuous(kinds, kf, 100.0)
    f, beta, q, p0, r2, others = state_space(model)
    assert others == ()
    n = 300
    want = model_covariance_matrix(model, n)
    gains = jax.jit(innovation_gains, static_argnums=(4, 5))

    @jax.jit
    def factor(w, coef):  # L = dx/de
        return jax.jacfwd(lambda e: innovations_series((w, coef), e, f, beta))(jnp.zeros(n))

    for chunk in (16, 4096):
        low = factor(*gains(f, q, p0, r2, n, chunk))
        assert float(jnp.max(jnp.abs(low @ low.T - want))) <= 1e-12 * float(jnp.max(jnp.abs(want)))


def test_riccati_early_stop_fills_the_steady_state():
    """The gains of a chunked Riccati recursion that stops early (a short GM: steady within a few
    chunks of 8) equal those of the full-length recursion, and the series built from them is the
    one simulate_innovations draws."""
    kf = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 0.02}, {"sqrt_q": 1e-2}]
    model = NoiseModel.from_continuous("WN+GM+RW", kf, 100.0)
    space = state_space(model)
    f, beta, q, p0, r2, _ = space
    n = 5000
    gains = jax.jit(innovation_gains, static_argnums=(4, 5))
    short, full = gains(f, q, p0, r2, n, 8), gains(f, q, p0, r2, n, 1024)
    for a, b in zip(short, full, strict=True):
        assert float(jnp.max(jnp.abs(a - b))) <= 1e-12 * float(jnp.max(jnp.abs(b)))
    assert float(jnp.abs(full[0][-1] - full[0][-2])) <= 1e-13 * float(full[0][-1])  # steady by the end

    @jax.jit
    def both(key):
        e = jax.random.normal(jax.random.split(key, 1)[0], (n,))
        return simulate_innovations(space, full, key, n), innovations_series(full, e, f, beta)

    x, want = both(jax.random.key(3))
    assert jnp.allclose(x, want, rtol=1e-12, atol=0.0)


def test_innovations_form_applies_only_with_a_white_noise():
    """Without a WN term (an innovation variance could be 0) or with a batched parameter the
    components' own draws are used; a QN term is simulated by its own simulate and added."""
    assert state_space(NoiseModel.from_continuous("GM+RW", [{"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 100.0)) is None
    model = NoiseModel.from_continuous("WN+QN+RW", [{"sqrt_q": 1e-3}, {"Q": 1e-3}, {"sqrt_q": 1e-4}], 100.0)
    space = state_space(model)
    assert [c.kind for c in space[-1]] == ["QN"]
    keys = jax.random.split(jax.random.key(1), 2)
    w = simulate_wv_innovations(model, keys, 4096, 8, False, jnp.inf)
    assert w.shape == (2, 8) and bool(jnp.all(jnp.isfinite(w)))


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
    """Under the same per-replication pilot weighting, every refit is the full estimator's: a kept
    warm answer reaches its optimum, and so does a fall-back (the same solve_submodels, one
    replication at a time instead of vmapped in chunks: the LM steps differ at rounding and stop
    within the solver's rtol = 1e-8), both to 1e-9 in the objective and 1e-6 in the parameters; the
    convergence flags are the estimator's. At this N = 4096 most replications fall back (an optimum
    at a boundary, or the two warm runs disagree), so both kinds are checked where they occur."""
    res, nus, n = replicates
    layout, tau = layout_of(res.kinds), scales(nus.shape[1])
    core, _, _ = refit_wv(nus, tau, layout, weighting, n, 1.0)
    u, obj, conv, kept = warm_refit(nus, res.u, tau, layout, weighting, n, 1.0)
    want_obj, want_u, want_conv = core.objective[:, -1], core.u[:, -1], core.converged[:, -1]
    assert jnp.array_equal(conv, want_conv)
    assert bool(jnp.all(conv[kept]))  # a warm answer is kept only where it converged
    k = kept
    assert jnp.allclose(obj[k], want_obj[k], rtol=1e-9, atol=1e-12)
    assert jnp.allclose(u[k], want_u[k], rtol=0.0, atol=1e-6)
    assert jnp.allclose(obj[~k], want_obj[~k], rtol=1e-9, atol=1e-12)
    assert jnp.allclose(u[~k], want_u[~k], rtol=0.0, atol=1e-6)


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
    """bootstrap (fast) draws its series in the innovations form (simulate_wv_innovations, other
    draws than bootstrap(fast=False)); on those series its refits are the full estimator's (to 1e-6 in
    the links), and its p-value is (1 + #{Q* >= Q}) / (B + 1) of the estimator's objectives."""
    from estimator.inference import links

    res, _, n = replicates
    b = 12
    fast = bootstrap(res, 2, b)
    layout = layout_of(res.kinds)
    want_nu = simulate_wv_innovations(res.model, jax.random.split(jax.random.key(2), b), n, res.wv.levels, False, jnp.inf)
    assert jnp.allclose(fast.nu_star, want_nu, rtol=1e-12, atol=0.0)
    core, _, _ = refit_wv(fast.nu_star, scales(res.wv.levels), layout, res.weighting, n, 1.0)
    kf = jax.vmap(lambda v: links(layout, v, res.freq)[1])(core.u[:, -1])
    assert jnp.allclose(fast.kf_links, kf, rtol=0.0, atol=1e-6)
    assert jnp.array_equal(fast.converged, core.converged[:, -1])
    want_p = (1.0 + jnp.sum(core.objective[:, -1] >= res.objective)) / (b + 1.0)
    assert float(fast.p_value) == float(want_p)


def test_innovations_wavelet_variances_blocked_or_not():
    """The bootstrap's blocked pyramid (the default from N = WV_BLOCKED_FROM on) gives the
    full-length pyramid's wavelet variances up to the order of the sums."""
    model = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)
    keys = jax.random.split(jax.random.key(4), 2)
    a = simulate_wv_innovations(model, keys, 5000, 10, False, jnp.inf, True)
    b = simulate_wv_innovations(model, keys, 5000, 10, False, jnp.inf, False)
    assert jnp.allclose(a, b, rtol=1e-12, atol=0.0)
