"""Closed-form Haar wavelet variances against independent 60-digit references.

Two layers: (1) each closed form equals the explicit double sum of the Haar filter against the
process covariance (exact, small tau; tolerance 1e-12, float64 rounding of the inputs only);
(2) the float64 implementation equals the closed form evaluated at 60 digits to a relative
1e-9 over tau = 2..2^30 and 1 - phi from 0.5 down to 1e-12 (the issue's accuracy target).
"""

import jax.numpy as jnp
import mpmath as mp
import pytest

from sim.imu_models import Drift, GaussMarkov, QuantizationNoise, RandomWalk, WhiteNoise, ar1_haar_wv

from .reference import ar1_closed_form, wv_from_cov

SMALL_TAUS = [2, 4, 8, 16, 32]


def _rel(a, b):
    return abs(mp.mpf(float(a)) - b) / abs(b)


@pytest.mark.parametrize("tau", SMALL_TAUS)
def test_wn_rw_dr_qn_match_explicit_sums(tau):
    sigma2, gamma2, mu, q2 = 0.7, 0.3, -0.05, 0.2
    cases = [
        (WhiteNoise(sigma2), lambda i, k: mp.mpf(sigma2) * (i == k)),
        # x_0 = 0, x_l = sum_{i<l} eta_i: Cov = gamma2 min(l, l')
        (RandomWalk(gamma2), lambda i, k: mp.mpf(gamma2) * min(i, k)),
        # deterministic: "covariance" is the product of the values, E[W^2] = W^2
        (Drift(mu), lambda i, k: mp.mpf(mu) ** 2 * i * k),
        # x_l = s (Y_l - Y_{l-1}), Var Y = 1/12: Cov = s^2/12 (2 delta_0 - delta_{|l-l'|=1})
        (
            QuantizationNoise(q2),
            lambda i, k: 12 * mp.mpf(q2) / 12 * (2 * (i == k) - (abs(i - k) == 1)),
        ),
    ]
    for proc, cov in cases:
        ref = wv_from_cov(tau, cov)
        got = proc.theoretical_wv(float(tau))
        assert _rel(got, ref) < 1e-12, (proc.kind, tau)


@pytest.mark.parametrize("tau", SMALL_TAUS)
@pytest.mark.parametrize("phi", [-0.9, -0.3, 0.0, 0.4, 0.9, 0.999])
def test_ar1_closed_form_matches_explicit_sum(tau, phi):
    sigma2 = 1.3
    gamma0 = mp.mpf(sigma2) / (1 - mp.mpf(phi) ** 2)
    ref = wv_from_cov(tau, lambda i, k: gamma0 * mp.mpf(phi) ** abs(i - k))
    assert abs(ar1_closed_form(phi, sigma2, tau) - ref) / ref < mp.mpf("1e-40")
    assert _rel(ar1_haar_wv(phi, sigma2, float(tau)), ref) < 1e-12


ONE_MINUS_PHI = [0.5, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]


@pytest.mark.parametrize("eps", ONE_MINUS_PHI)
def test_ar1_wv_stable_near_unit_root(eps):
    phi = 1.0 - eps  # the float64 value; the reference uses exactly this value
    sigma2 = 2.0e-3
    taus = 2.0 ** jnp.arange(1, 31)
    got = ar1_haar_wv(phi, sigma2, taus)
    worst = max(_rel(g, ar1_closed_form(phi, sigma2, int(t))) for g, t in zip(got, taus, strict=True))
    assert worst < 1e-9


@pytest.mark.parametrize("phi", [-0.999999, -0.9, -0.5, 0.0, 0.1, 0.3])
def test_ar1_wv_accurate_for_nonpositive_and_small_phi(phi):
    taus = 2.0 ** jnp.arange(1, 31)
    got = ar1_haar_wv(phi, 1.0, taus)
    worst = max(_rel(g, ar1_closed_form(phi, 1.0, int(t))) for g, t in zip(got, taus, strict=True))
    assert worst < 1e-9


def test_ar1_branches_agree_at_switch():
    # The series branch (m b <= 1) and the direct branch must join continuously: evaluate both
    # sides of x = m b = 1 for m = 2^10 and check against the 60-digit closed form.
    m = 2**10
    for x in (0.999999, 1.0, 1.000001):
        b = x / m
        phi = float(mp.exp(-b))
        got = float(ar1_haar_wv(phi, 1.0, 2.0 * m))
        assert _rel(got, ar1_closed_form(phi, 1.0, 2 * m)) < 1e-12


def test_gm_limits():
    # phi -> 0: white noise of variance sigma2; tau << correlation time: random walk gamma2 = sigma2.
    taus = 2.0 ** jnp.arange(1, 12)
    assert jnp.allclose(GaussMarkov(0.0, 0.5).theoretical_wv(taus), WhiteNoise(0.5).theoretical_wv(taus), rtol=1e-14)
    gm = GaussMarkov(1.0 - 1e-12, 0.5).theoretical_wv(taus)
    rw = RandomWalk(0.5).theoretical_wv(taus)
    # relative deviation is O(m (1 - phi)) ~ 1e-9 at tau = 2^11
    assert jnp.allclose(gm, rw, rtol=1e-8)
