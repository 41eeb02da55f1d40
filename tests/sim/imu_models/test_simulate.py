"""Simulators: the empirical Haar WV of simulated series against the closed forms (Monte Carlo),
and the exact start conditions (stationary GM, RW from zero, QN from uniforms)."""

import jax
import jax.numpy as jnp
import pytest

from sim.imu_models import Drift, GaussMarkov, NoiseModel, QuantizationNoise, RandomWalk, WhiteNoise

N, R, LEVELS = 4096, 256, 8


def direct_haar_wv(x, levels):
    """Plain MODWT Haar WV: for each level, the explicit coefficient formula on a prefix sum."""
    c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(x)])
    out = []
    for j in range(1, levels + 1):
        tau, m = 2**j, 2 ** (j - 1)
        t = jnp.arange(tau, x.size + 1)  # windows x[t-tau : t]
        w = ((c[t] - c[t - m]) - (c[t - m] - c[t - tau])) / tau
        out.append(jnp.mean(w * w))
    return jnp.stack(out)


@pytest.mark.parametrize(
    "proc",
    [
        WhiteNoise(2.0),
        RandomWalk(0.01),
        GaussMarkov(0.95, 0.3),
        GaussMarkov(-0.6, 0.3),
        QuantizationNoise(0.5),
        NoiseModel((WhiteNoise(1.0), QuantizationNoise(0.2), GaussMarkov(0.99, 0.01), RandomWalk(1e-5))),
    ],
    ids=lambda p: getattr(p, "spec", None) or p.kind,
)
def test_empirical_wv_matches_theory(proc):
    keys = jax.random.split(jax.random.key(2024), R)
    wv = jax.vmap(lambda k: direct_haar_wv(proc.simulate(k, N), LEVELS))(keys)
    mean = wv.mean(0)
    se = wv.std(0, ddof=1) / jnp.sqrt(R)
    theory = proc.theoretical_wv(2.0 ** jnp.arange(1, LEVELS + 1))
    # The WV estimator is unbiased for every process here, so the replication mean must sit
    # within 4.5 standard errors of the theory at each of the 8 levels (family-wise ~1e-4).
    z = (mean - theory) / se
    assert bool(jnp.all(jnp.abs(z) < 4.5)), z


def test_drift_is_exact():
    x = Drift(0.25).simulate(jax.random.key(0), 100)
    assert jnp.array_equal(x, 0.25 * jnp.arange(100.0))
    wv = direct_haar_wv(x, 5)
    assert jnp.allclose(wv, Drift(0.25).theoretical_wv(2.0 ** jnp.arange(1, 6)), rtol=1e-12)


def test_gm_starts_stationary_and_rw_at_zero():
    gm = GaussMarkov(0.999, 1.0)  # stationary variance 500.25: a zero start would give ~1
    x0 = jax.vmap(lambda k: gm.simulate(k, 2)[0])(jax.random.split(jax.random.key(1), 20000))
    # Var estimate from 20000 normals has relative SE sqrt(2/20000) = 1%; allow 5%.
    assert abs(float(jnp.var(x0)) / float(gm.stationary_variance) - 1) < 0.05
    assert float(RandomWalk(1.0).simulate(jax.random.key(0), 10)[0]) == 0.0


def test_gm_recursion_is_exact():
    # The parallel scan must reproduce the sequential recursion x_{k+1} = phi x_k + eta_k.
    gm = GaussMarkov(0.97, 0.2)
    key = jax.random.key(5)
    x = gm.simulate(key, 300)
    z = jax.random.normal(key, (300,))
    ref = [float(jnp.sqrt(gm.stationary_variance) * z[0])]
    for k in range(1, 300):
        ref.append(0.97 * ref[-1] + float(jnp.sqrt(0.2) * z[k]))
    assert jnp.allclose(x, jnp.array(ref), rtol=1e-12, atol=1e-12)


def test_qn_increments_are_bounded():
    q2 = 0.5
    x = QuantizationNoise(q2).simulate(jax.random.key(0), 10000)
    assert float(jnp.max(jnp.abs(x))) <= float(jnp.sqrt(12 * q2))
    assert abs(float(jnp.sum(x))) <= float(jnp.sqrt(12 * q2))  # telescopes to Y_n - Y_0


def test_simulate_is_jittable_and_vmappable_over_parameters():
    sim = jax.jit(lambda s2, k: WhiteNoise(s2).simulate(k, 1000))
    out = jax.vmap(sim)(jnp.array([1.0, 4.0]), jax.random.split(jax.random.key(0), 2))
    assert out.shape == (2, 1000)
    assert float(jnp.std(out[1])) > 1.5 * float(jnp.std(out[0]))
