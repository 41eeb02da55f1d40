"""Injected noise: each channel has the wavelet variance of its model; keys are independent."""

import jax
import jax.numpy as jnp
import pytest

from estimator import wavelet_variance
from sim.imu_spec import spec_from_dict
from sim.noise import channel_models, draw_noise, draw_noise_many

SPEC = {
    "gyro": {
        "terms": [{"kind": "WN", "sqrt_q": 4e-5}, {"kind": "GM", "sqrt_q": 2e-5, "tau": 2.0}, {"kind": "RW", "sqrt_q": 2e-7}]
    },
    "accel": {"terms": [{"kind": "WN", "sqrt_q": 6e-4}, {"kind": "QN", "Q": 3e-4}, {"kind": "DR", "omega": 1e-6}]},
}


def test_noise_has_the_wavelet_variance_of_its_model():
    """Mean WV over R = 16 replications against the closed form, per channel and level: within
    4 Monte Carlo standard errors (spread of the replications / sqrt(R)) at every level 1-10."""
    spec = spec_from_dict(SPEC)
    freq, n, reps = 200.0, 2**14, 16
    noise = draw_noise_many(spec, freq, n, jax.random.split(jax.random.key(7), reps))
    assert noise.shape == (reps, 6, n)
    models = channel_models(spec, freq)
    for c in (0, 4):  # gyro_x (WN+GM+RW) and accel_y (WN+QN+DR)
        nu = jnp.stack([wavelet_variance(noise[r, c], levels=10).nu2 for r in range(reps)])
        tau = 2.0 ** jnp.arange(1, 11)
        theory = models[c].theoretical_wv(tau)
        se = jnp.std(nu, axis=0, ddof=1) / jnp.sqrt(reps)
        z = (jnp.mean(nu, axis=0) - theory) / se
        assert float(jnp.max(jnp.abs(z))) < 4.0, z


def test_channels_and_imus_draw_from_independent_keys():
    spec = spec_from_dict(SPEC)
    key = jax.random.key(1)
    a = draw_noise(spec, 100.0, 1000, key)
    # Changing the accelerometer's model leaves the gyro noise untouched.
    other = spec_from_dict({**SPEC, "accel": {"terms": [{"kind": "WN", "sqrt_q": 1.0}]}})
    b = draw_noise(other, 100.0, 1000, key)
    assert jnp.array_equal(a[:3], b[:3]) and not jnp.array_equal(a[3:], b[3:])
    # Another IMU of the scene gets other draws; the same key gives the same draws.
    assert not jnp.array_equal(a, draw_noise(spec, 100.0, 1000, key, imu=1))
    assert jnp.array_equal(a, draw_noise(spec, 100.0, 1000, key))


def test_zero_terms_are_not_drawn():
    """A term of zero amplitude adds nothing and costs nothing: the noise equals that of the
    spec without it, bit for bit; a channel with no terms is exactly zero."""
    with_zero = spec_from_dict(
        {
            "gyro": {
                "terms": [
                    {"kind": "WN", "sqrt_q": 4e-5},
                    {"kind": "RW", "sqrt_q": 0.0},
                    {"kind": "GM", "sqrt_q": 0.0, "tau": 5.0},
                ]
            }
        }
    )
    without = spec_from_dict({"gyro": {"terms": [{"kind": "WN", "sqrt_q": 4e-5}]}})
    assert channel_models(with_zero, 100.0)[0].spec == "WN"
    assert channel_models(with_zero, 100.0)[3] is None
    key = jax.random.key(2)
    x, y = draw_noise(with_zero, 100.0, 500, key), draw_noise(without, 100.0, 500, key)
    assert jnp.array_equal(x, y) and not jnp.any(x[3:])


@pytest.mark.parametrize("freq", [100.0, 1000.0])
def test_white_noise_variance_follows_the_frequency(freq):
    """WN sigma2 = q f: the sample variance of 2^15 draws is within 4 SE (sqrt(2/N)) of q f."""
    spec = spec_from_dict({"accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}]}})
    x = draw_noise(spec, freq, 2**15, jax.random.key(3))[3]
    assert abs(float(jnp.var(x)) / (1e-6 * freq) - 1) < 4 * (2 / 2**15) ** 0.5
