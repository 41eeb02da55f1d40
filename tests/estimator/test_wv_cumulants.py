"""The cumulants of a contrast of the wavelet variance (estimator/wv_cumulants.py) and the
skewness-calibrated Feldman-Cousins set (estimator/boundary.py): against the covariance of the WV,
the exact traces of the quadratic form at small N, and Monte Carlo laws with SE-derived tolerances."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from estimator.boundary import skewed_critical
from estimator.core import scales
from estimator.covariance import model_wv_covariance
from estimator.wavelet_variance import wv_core
from estimator.wv_cumulants import contrast_cumulants, pearson_cdf
from sim.imu_models import NoiseModel

WN_RW = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4}], 100.0)


def _spectra(model):
    wn, rw = model.components
    return wn.difference_spectrum, rw.difference_spectrum


def test_second_cumulant_is_the_contrast_variance():
    """kappa_2(a) = c^T V(a) c with V the WV covariance of the spectrum S0 + a S1, at a = 0, 1, 2.5
    (the same spectral sum; agreement to rounding)."""
    n, levels = 2**12, 10
    s0, s1 = _spectra(WN_RW)
    c = jnp.sin(jnp.arange(1.0, levels + 1)) * scales(levels)
    k2, k3 = contrast_cumulants(c, s0, s1, n)
    for a in (0.0, 1.0, 2.5):
        v = model_wv_covariance(lambda f, a=a: s0(f) + a * s1(f), n, levels)
        assert math.isclose(float(k2[0] + a * k2[1] + a**2 * k2[2]), float(c @ v @ c), rel_tol=1e-9)
    # the cubic in a against a direct evaluation at a = 2.5 (spec0 = S0 + 2.5 S1, spec1 = 0)
    k3_direct = contrast_cumulants(c, lambda f: s0(f) + 2.5 * s1(f), lambda f: 0.0 * f, n)[1][0]
    k3_poly = k3[0] + 2.5 * (k3[1] + 2.5 * (k3[2] + 2.5 * k3[3]))
    assert math.isclose(float(k3_poly), float(k3_direct), rel_tol=1e-9)


def test_third_cumulant_against_exact_trace():
    """kappa_3 = 8 tr((Q Sigma)^3) of the quadratic form z = c^T nu_hat(x) = x^T Q x, with Q the
    dense Haar coefficient matrices (checked against wv_core) and Sigma the covariance of a WN+RW path, at
    N = 1024: within 3% (the spectral form approximates the sums' ends, error O(tau_J / M_J) = 1.6%)."""
    n, levels = 1024, 4
    sigma2 = float(WN_RW.components[0].sigma2)
    gamma2 = float(WN_RW.components[1].gamma2)
    t = jnp.arange(n)
    sigma = sigma2 * jnp.eye(n) + gamma2 * (jnp.minimum(t[:, None], t[None, :]) + 1.0)
    # Q_j = B_j^T B_j / M_j, B_j the M_j x N Haar MODWT coefficient matrix: (second half sum - first
    # half sum) / tau_j over each window of tau_j samples; checked against wv_core on a random series
    qj = []
    for j in range(1, levels + 1):
        tau, m = 2**j, 2 ** (j - 1)
        rows = jnp.arange(n - tau + 1)[:, None]
        off = t[None, :] - rows
        b = (jnp.where((off >= m) & (off < tau), 1.0, 0.0) - jnp.where((off >= 0) & (off < m), 1.0, 0.0)) / tau
        qj.append(b.T @ b / (n - tau + 1))
    qj = jnp.stack(qj)
    x = jax.random.normal(jax.random.key(0), (n,))
    nu = wv_core(x, levels, False, jnp.float64(jnp.inf), jnp.float64)
    assert jnp.allclose(jnp.einsum("a,jab,b->j", x, qj, x), nu, rtol=1e-10)
    s0, s1 = _spectra(WN_RW)
    for c in (jnp.asarray([0.0, 0.0, 0.0, 1.0]), jnp.asarray([2.0, -1.0, -3.0, 5.0])):
        qs = jnp.einsum("j,jab->ab", c, qj) @ sigma
        k2, k3 = contrast_cumulants(c, s0, s1, n)
        exact3 = 8.0 * jnp.trace(qs @ qs @ qs)
        exact2 = 2.0 * jnp.trace(qs @ qs)
        assert abs(float(k3[0] + k3[1] + k3[2] + k3[3]) / float(exact3) - 1.0) < 0.03
        assert abs(float(k2[0] + k2[1] + k2[2]) / float(exact2) - 1.0) < 0.03


def test_pearson_law_predicts_the_tail_of_a_wv_contrast():
    """z = c^T nu_hat for white noise, c the contrast of a WN+RW fit's random-walk amplitude (N = 2^12,
    R = 4000 series): the share of z above mean + q sd, q the 95% quantile of the three-moment law of
    the predicted skewness, is 5% within 4 binomial SE (0.34%), where the Gaussian q = 1.645 is rejected."""
    n, levels, reps = 2**12, 10, 4000
    model = NoiseModel.from_continuous("WN", [{"sqrt_q": 1e-3}], 100.0)
    wn = model.components[0]
    # the diagonally weighted least-squares contrast of a random walk's amplitude beside the white noise
    tau = scales(levels)
    h = jnp.stack([1.0 / tau, (tau * tau + 2.0) / (12.0 * tau)], axis=1)  # unit WN and RW wavelet variances
    whiten = jnp.diag(1.0 / jnp.sqrt(jnp.diagonal(model_wv_covariance(wn.difference_spectrum, n, levels))))
    c = (jnp.linalg.pinv(whiten @ h) @ whiten)[1]
    x = jax.vmap(lambda k: model.simulate(k, n))(jax.random.split(jax.random.key(3), reps))
    nu = jax.vmap(lambda s: wv_core(s, levels, False, jnp.float64(jnp.inf), jnp.float64))(x)
    z = nu @ c
    k2, k3 = contrast_cumulants(c, wn.difference_spectrum, lambda f: 0.0 * f, n)
    skew = float(k3[0] / k2[0] ** 1.5)
    assert skew > 0.5  # the largest scales' few degrees of freedom
    # the 95% quantile of the standardised law by bisection of its CDF
    lo, hi = -5.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if float(pearson_cdf(mid, skew)) < 0.95 else (lo, mid)
    mean = float(jnp.asarray(wn.theoretical_wv(scales(levels))) @ c)
    x_std = (z - mean) / math.sqrt(float(k2[0]))
    se = math.sqrt(0.05 * 0.95 / reps)
    assert abs(float(jnp.mean(x_std > lo)) - 0.05) < 4 * se
    assert float(jnp.mean(x_std > 1.645)) - 0.05 > 4 * se


def test_skewed_set_covers_under_its_law():
    """The Feldman-Cousins set calibrated by the three-moment law of skewness 1.5 covers 95% when
    x - m has that law (m = 0, 1, 3; R = 4000, within 4 SE), and its critical value at m = 0 is the
    law's 95% quantile squared; skewness 0 gives the Gaussian table's c(0) = 1.645^2."""
    g, reps = 1.5, 4000
    nu = 8.0 / g**2
    c0 = float(skewed_critical(jnp.asarray(0.0), jnp.asarray(g), 0.95))
    assert abs(float(pearson_cdf(math.sqrt(c0), g)) - 0.95) < 1e-9
    assert abs(float(skewed_critical(jnp.asarray(0.0), jnp.asarray(0.0), 0.95)) - 1.6448536**2) < 1e-5
    for i, m in enumerate((0.0, 1.0, 3.0)):
        e = (2.0 * jax.random.gamma(jax.random.key(i), nu / 2, (reps,)) - nu) / math.sqrt(2 * nu)
        x = m + e
        c = float(skewed_critical(jnp.asarray(m), jnp.asarray(g), 0.95))
        lam = jnp.where(x >= 0, jnp.square(x - m), m * m - 2 * x * m)
        rate = float(jnp.mean(lam <= c))
        assert abs(rate - 0.95) < 4 * math.sqrt(0.95 * 0.05 / reps), (m, rate)
