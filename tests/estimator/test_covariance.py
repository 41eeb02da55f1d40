"""The model covariance of the wavelet variance, against closed forms and Monte Carlo."""

import math

import jax
import jax.numpy as jnp
import pytest

from estimator import wavelet_variance
from estimator.covariance import model_wv_covariance
from estimator.wavelet_variance import integrate_kernels
from sim.imu_models import NoiseModel

MODELS = {
    "WN+RW": ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-3}], 100.0),
    "QN+GM": ("QN+GM", [{"Q": 1e-3}, {"sqrt_q": 1e-2, "tau": 0.2}], 100.0),
}


@pytest.mark.parametrize("case", list(MODELS))
def test_kernel_integral_of_the_spectrum_is_the_theoretical_wv(case):
    """int G_j df over the grid (plus its f = 0 ordinate) must equal the closed-form WV: an
    independent check of the spectra, the kernels and the quadrature (to 1e-3 with N = 2^16,
    where the largest scale has 4 grid points per kernel lobe)."""
    spec, kf, freq = MODELS[case]
    model = NoiseModel.from_continuous(spec, kf, freq)
    n, levels = 2**16, 14
    f = jnp.arange(n // 2 + 1) / n
    s_d = model.difference_spectrum(f)
    tau = 2.0 ** jnp.arange(1, levels + 1)
    # int G_j df on the same grid and f = 0 ordinate as the covariance, written out directly
    sf2 = jnp.sin(jnp.pi * f[1:]) ** 2
    integral = []
    for t in tau:
        m = t / 2
        g = jnp.sin(jnp.pi * f[1:] * m) ** 4 / (t**2 * sf2**2) * s_d[1:]
        g0 = t**2 / 16 * s_d[0]
        integral.append((2 * jnp.sum(g[: (n - 1) // 2]) + g0) / n)
    rel = jnp.abs(jnp.array(integral) / model.theoretical_wv(tau) - 1)
    assert float(jnp.max(rel)) < 1e-3
    cov = integrate_kernels(s_d, n, levels)
    assert bool(jnp.all(jnp.linalg.eigvalsh(cov) > 0))


def test_difference_spectra_integrate_to_the_difference_variance():
    """int_{-1/2}^{1/2} S_d = Var(x_k - x_{k-1}): WN 2 sigma2, RW gamma2, QN 6 q2,
    GM 2 sigma2 / (1 + phi); midpoint rule on 2^16 points, spectrally accurate for these periodic
    analytic spectra (GM at phi = 0.999 has a dip of width 1e-3 at f = 0, 65 points wide)."""
    from sim.imu_models import GaussMarkov, QuantizationNoise, RandomWalk, WhiteNoise

    f = (jnp.arange(2**16) + 0.5) / 2**16 - 0.5
    cases = [
        (WhiteNoise(2.0), 4.0),
        (RandomWalk(3.0), 3.0),
        (QuantizationNoise(0.5), 3.0),
        (GaussMarkov(0.9, 1.0), 2.0 / 1.9),
        (GaussMarkov(0.999, 1.0), 2.0 / 1.999),
    ]
    for proc, var in cases:
        assert float(jnp.mean(proc.difference_spectrum(f))) == pytest.approx(var, rel=1e-9), proc.kind


def test_model_covariance_matches_monte_carlo():
    """Var(nu_hat_j) over R = 400 replications of WN+RW (N = 2^14) against the model covariance:
    the ratio is within 4 standard errors of 1, SE = sqrt(2 / R) x sqrt(1 + kurtosis excess / 2)
    taken as sqrt(2 / R) x 2 for the heavy-tailed largest scales (eta < 8) and sqrt(2 / R) x 1.2
    elsewhere."""
    spec, kf, freq = MODELS["WN+RW"]
    model = NoiseModel.from_continuous(spec, kf, freq)
    n, reps = 2**14, 400
    xs = jax.vmap(lambda k: model.simulate(k, n))(jax.random.split(jax.random.key(3), reps))
    nu = jax.jit(jax.vmap(lambda x: wavelet_variance(x).nu2))(xs)
    levels = nu.shape[1]
    var = jnp.diagonal(model_wv_covariance(model.difference_spectrum, n, levels))
    ratio = jnp.var(nu, axis=0, ddof=1) / var
    tau = 2.0 ** jnp.arange(1, levels + 1)
    eta = (n - tau + 1) / tau
    se = math.sqrt(2 / reps) * jnp.where(eta < 8, 2.0, 1.2)
    assert bool(jnp.all(jnp.abs(ratio - 1) < 4 * se)), ratio
