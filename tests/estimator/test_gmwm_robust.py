"""Robust GMWM fits (Tukey-biweight wavelet variance): outliers that wreck the classic fit leave
the robust one near the truth; on clean data both agree within the robust estimator's spread."""

import jax
import jax.numpy as jnp
import pytest

from estimator.gmwm import fit_many
from sim.imu_models import NoiseModel

FREQ = 100.0
KF = [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}]


def _series(reps=4, n=2**14):
    model = NoiseModel.from_continuous("WN+RW", KF, FREQ)
    keys = jax.random.split(jax.random.key(42), reps)
    return jax.vmap(lambda k: model.simulate(k, n))(keys), model


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_robust_fit_resists_outliers():
    xs, model = _series()
    sigma = float(jnp.sqrt(model.components[0].sigma2))
    # 0.1% of the samples replaced by spikes of 100 sigma (alternating sign).
    n = xs.shape[1]
    idx = jnp.arange(7, n, 1000)
    spikes = 100 * sigma * jnp.where(jnp.arange(idx.size) % 2 == 0, 1.0, -1.0)
    dirty = xs.at[:, idx].add(spikes)
    classic = fit_many(dirty, "WN+RW", FREQ)
    robust = fit_many(dirty, "WN+RW", FREQ, robust=True)
    wn_classic = classic.kf()[0]["sqrt_q"] / KF[0]["sqrt_q"]
    wn_robust = robust.kf()[0]["sqrt_q"] / KF[0]["sqrt_q"]
    # The spikes add 1e-3 * 100^2 = 10 sigma^2 of variance: the classic WN sqrt_q is ~3.3x too big.
    assert bool(jnp.all(wn_classic > 2.5))
    # Robust: the relative SE of WN sqrt_q at N = 2^14 is ~ 1/sqrt(2 N eff) ~ 0.7% at eff 0.6;
    # 5% leaves room for the bias a 0.1% contamination still leaves (a few sigma-units of influence).
    assert bool(jnp.all(jnp.abs(wn_robust - 1) < 0.05)), wn_robust
    assert bool(jnp.all(robust.converged))


def test_robust_and_classic_agree_on_clean_data():
    xs, _ = _series()
    classic = fit_many(xs, "WN+RW", FREQ)
    robust = fit_many(xs, "WN+RW", FREQ, robust=True)
    a = classic.kf()[0]["sqrt_q"]
    b = robust.kf()[0]["sqrt_q"]
    # Both estimate the same WN; their difference has SD ~ 0.7% (see above); 4%: > 5 SD.
    assert bool(jnp.all(jnp.abs(b / a - 1) < 0.04)), b / a
