"""The damped oscillator (OS) through a declared chain (estimator.chain.os_chain_wv): explicit sums
over the combined Haar-and-filter coefficients (1e-10; both of its formulas, FIR and truncated IIR
filters) and Monte Carlo through the simulator's chain (3 SE at every scale)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.chain import chain_layout
from estimator.wavelet_variance import wavelet_variance
from sim.chain import Chain, apply_chain, internal_samples
from sim.imu_models import NoiseModel

FREQ = 100.0
MODEL = "WN+OS+RW"
CHAINS = [
    Chain(200.0, "bartlett", taps=2),
    Chain(800.0, "bartlett", taps=7),
    Chain(800.0, "butterworth", order=3, cutoff=45.0),
    Chain(200.0, "none"),
]


def _haar_c(h: np.ndarray, d: int, m: int) -> np.ndarray:
    tau = 2 * m
    a = np.zeros((tau - 1) * d + 1)
    a[0 : m * d : d] = 1.0 / tau
    a[m * d :: d] = -1.0 / tau
    return np.convolve(a, h)


def _explicit(b: float, om: float, s0: float, h: np.ndarray, d: int, m: int) -> float:
    """``c^T Gamma c`` with the internal-rate autocovariance written out in real arithmetic."""
    c = _haar_c(h, d, m)
    i = np.arange(c.size, dtype=float)
    k = np.abs(i[:, None] - i[None, :])
    gam = s0 * np.exp(-b * k) * (np.cos(om * k) + b / om * np.sin(om * k))
    return float(c @ gam @ c)


@pytest.mark.parametrize(
    ("chain", "beta_out", "omega_out"),
    [
        (CHAINS[0], 0.04, 1.25),
        (CHAINS[0], 2e-3, 0.1),
        (CHAINS[1], 0.04, 1.25),
        (CHAINS[2], 1.0, 2.5),
        (CHAINS[3], 0.04, 1.25),
    ],
    ids=["bartlett200-Q15", "bartlett200-slow", "bartlett800-Q15", "butterworth800-direct", "none200-Q15"],
)
def test_matches_explicit_sums(chain, beta_out, omega_out):
    """Per output sample: a 20 Hz resonance of Q 15, a heavily damped one (the direct-sum formula for
    the long Butterworth response), a slow one; levels 1-6."""
    layout = chain_layout(MODEL, FREQ, chain)
    d, h = layout.op.d, np.asarray(layout.op.h)
    u = jnp.array(
        [math.log(2e-2), math.log(beta_out / 0.05), math.log(omega_out / (math.pi - omega_out)), math.log(0.09), -14.0]
    )
    got = np.asarray(jax.jit(layout.component_wv)(u, 2.0 ** jnp.arange(1, 7)))
    os_int = layout.internal(layout.components(u)[1])
    b, om, s0 = float(os_int.beta_dt), float(os_int.omega), float(os_int.sigma2)
    assert b == pytest.approx(beta_out / d) and om == pytest.approx(omega_out / d)
    ref = [_explicit(b, om, s0, h, d, 2 ** (j - 1)) for j in range(1, 7)]
    np.testing.assert_allclose(got[1], ref, rtol=1e-10)


def test_monte_carlo_within_three_se():
    """Mean empirical WV of R series simulated at 200 Hz (WN + a 20 Hz OS + RW), filtered [1, 2, 1]/4
    and decimated by 2, against the chain-aware theory: |z| < 3 at every scale; the plain (unfiltered)
    theory of the same KF table is far off at the first scales."""
    chain = CHAINS[0]
    kf = [{"sqrt_q": 7e-4}, {"sigma": 5e-3, "f0": 20.0, "tau": 0.2}, {"sqrt_q": 1e-5}]
    model_int = NoiseModel.from_continuous(MODEL, kf, chain.internal_freq)
    model_out = NoiseModel.from_continuous(MODEL, kf, FREQ)
    n, r, levels = 2**11, 300, 9
    d = chain.decimation(FREQ)
    tau = 2.0 ** jnp.arange(1, levels + 1)
    layout = chain_layout(MODEL, FREQ, chain)
    u_out = jnp.concatenate([c.to_unconstrained() for c in model_out.components])

    @jax.jit
    def run(keys):
        def one(k):
            x = model_int.simulate(k, internal_samples(chain, n, d))
            return wavelet_variance(apply_chain(chain, x, n, d)[0], levels=levels).nu2

        nu = jax.vmap(one)(keys)
        theory = jnp.sum(layout.component_wv(u_out, tau), axis=0)
        return jnp.mean(nu, axis=0), jnp.std(nu, axis=0, ddof=1) / math.sqrt(r), theory, model_out.theoretical_wv(tau)

    mean, se, theory, plain = (np.asarray(a) for a in run(jax.random.split(jax.random.key(7), r)))
    z = (mean - theory) / se
    assert np.all(np.abs(z) < 3.0), z
    assert abs(mean[0] - plain[0]) > 10 * se[0]
