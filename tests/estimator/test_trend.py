"""The trend's cross term in the covariance of the WV (estimator/trend.py): against the dense
quadratic form of the telescoped coefficient means, and against a Monte Carlo of WN+DR series."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import pytest

from estimator.core import scales
from estimator.crlb import difference_autocov
from estimator.inference import model_covariance
from estimator.layout import layout_of
from estimator.trend import trend_kernel
from estimator.wavelet_variance import wv_core
from sim.imu_models import NoiseModel


def _dense_kernel(model, n, levels):
    """``4 Cov(Wbar_i, Wbar_j)`` written out: Wbar_j = mean_t W_{j,t} as explicit weights on x
    (the Haar filter summed over t, no telescoping used), Cov from the dense covariance of x built
    from the differences' closed-form autocovariances (x_0 = 0)."""
    lag = jnp.abs(jnp.arange(n - 1)[:, None] - jnp.arange(n - 1)[None, :]).astype(jnp.float64)
    sig_d = sum(difference_autocov(c, lag) for c in model.components if c.kind != "DR")
    # x_t = x_0 + sum_{s<=t} d_s with x_0 independent of d: use x - x_0 (the weights sum to zero)
    lower = jnp.tril(jnp.ones((n - 1, n - 1)))
    sig_x = jnp.zeros((n, n)).at[1:, 1:].set(lower @ sig_d @ lower.T)
    rows = []
    s = jnp.arange(n)[None, :]
    for tau in [2**j for j in range(1, levels + 1)]:
        m = tau // 2
        t = jnp.arange(tau - 1, n)[:, None]  # W_t = (sum_(t-m, t] x - sum_(t-tau, t-m] x) / tau
        filt = ((s > t - m) & (s <= t)).astype(float) - ((s > t - tau) & (s <= t - m)).astype(float)
        rows.append(jnp.sum(filt, axis=0) / tau / (n - tau + 1))
    wmat = jnp.stack(rows)
    return 4.0 * (wmat @ sig_x @ wmat.T)  # 4 c_i c_j Cov(Wbar_i, Wbar_j) / sqrt(nu_i^DR nu_j^DR)


@pytest.mark.parametrize(
    "spec,kf",
    [
        ("WN+DR", [{"sqrt_q": 1e-2}, {"omega": 1e-3}]),
        ("RW+DR", [{"sqrt_q": 1e-3}, {"omega": 1e-3}]),
        ("QN+GM+DR", [{"Q": 1e-2}, {"sqrt_q": 1e-2, "tau": 0.05}, {"omega": 1e-3}]),
    ],
)
def test_kernel_matches_dense_quadratic_form(spec, kf):
    n, levels, freq = 96, 5, 100.0
    model = NoiseModel.from_continuous(spec, kf, freq)

    def spectrum(f):
        return sum(c.difference_spectrum(f) for c in model.components)

    got = trend_kernel(spectrum, n, levels)
    want = _dense_kernel(model, n, levels)
    # the GM's autocovariance is truncated at lag N by the 2N-point rule: phi^N = exp(-96/5) ~ 5e-9
    assert jnp.allclose(got, want, rtol=1e-7, atol=1e-12 * float(jnp.max(jnp.abs(want))))


def test_wv_covariance_with_trend_matches_monte_carlo():
    """Var(nu_hat_j) of WN+DR: the model covariance with the trend term against R = 1000 simulated
    series, at the scales the trend dominates. The sample variance of R draws has a relative SE of
    about sqrt(2 / R) = 4.5% (Gaussian nu_hat: the trend's cross term is Gaussian), so 4 SE
    is 18%; without the trend term the model variance at the largest scale is
    70 times too small."""
    n, reps, freq = 2**11, 1000, 100.0
    model = NoiseModel.from_continuous("WN+DR", [{"sqrt_q": 1e-2}, {"omega": 5e-2}], freq)
    levels = 9
    nu = jax.vmap(lambda k: wv_core(model.simulate(k, n), levels, False, jnp.inf, jnp.float64))(
        jax.random.split(jax.random.key(3), reps)
    )
    layout = layout_of(model.kinds)
    u = jnp.concatenate([c.to_unconstrained() for c in model.components])
    cov = model_covariance(layout, u, jnp.ones(2), jnp.mean(nu, 0), n, 1.0)
    mc = jnp.var(nu, axis=0, ddof=1)
    dr_share = model.components[1].theoretical_wv(scales(levels)) / jnp.mean(nu, 0)
    big = dr_share > 0.5
    assert int(jnp.sum(big)) >= 3
    ratio = jnp.diagonal(cov)[big] / mc[big]
    assert jnp.all(jnp.abs(ratio - 1.0) < 0.18), ratio
    stationary = model_covariance(layout, u, jnp.asarray([1.0, 0.0]), jnp.mean(nu, 0), n, 1.0)
    assert jnp.diagonal(stationary)[-1] < 0.05 * mc[-1]  # what the trend term mends


@pytest.mark.parametrize("n", [2**10, 3001])
def test_kernels_of_many_models_equal_one_at_a_time(n):
    """trend_kernels (the kernel products shared by all models, chunked over the frequencies, the
    last chunk padded) against trend_kernel per model: equal up to the rounding of a reordered sum."""
    from estimator.trend import trend_kernels

    models = [
        NoiseModel.from_continuous("WN+DR", [{"sqrt_q": 1e-2}, {"omega": 1e-3}], 100.0),
        NoiseModel.from_continuous("QN+GM+RW", [{"Q": 1e-2}, {"sqrt_q": 1e-2, "tau": 0.05}, {"sqrt_q": 1e-3}], 100.0),
        NoiseModel.from_continuous("GM", [{"sqrt_q": 1e-3, "tau": 2.0}], 100.0),
    ]
    levels = 8

    def spectra(f):
        return jnp.stack([m.difference_spectrum(f) for m in models])

    got = trend_kernels(spectra, n, levels, chunk=128)
    for i, m in enumerate(models):
        want = trend_kernel(m.difference_spectrum, n, levels)
        scale = float(jnp.max(jnp.abs(want)))
        assert jnp.allclose(got[i], want, rtol=1e-12, atol=1e-13 * scale), i
