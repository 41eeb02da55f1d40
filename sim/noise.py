"""Noise injection: draw each channel's noise from its model and add it to the true signal.

Keys: channel ``c`` of IMU ``i`` draws from ``fold_in(fold_in(key, i), c)``, so a channel's noise
does not depend on which other channels are noisy, and one physics run serves any number of
noise replications (a replication is just another key). Only the active terms are drawn (a term
with zero amplitude costs nothing), and a noise-free channel draws nothing at all.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, PRNGKeyArray

from .imu_models import NoiseModel
from .imu_spec import CHANNELS, IMUSpec


@eqx.filter_jit
def _draw(models: tuple[NoiseModel | None, ...], key: PRNGKeyArray, n: int, signal=None) -> Float[Array, "6 n"]:
    rows = []
    for c, model in enumerate(models):
        rows.append(jnp.zeros(n) if model is None else model.simulate(jax.random.fold_in(key, c), n))
    noise = jnp.stack(rows)
    # The true signal is added inside the compiled draw: no second pass over 6 x n values.
    return noise if signal is None else noise + jnp.asarray(signal, noise.dtype).T


def channel_models(spec: IMUSpec, freq: float) -> tuple[NoiseModel | None, ...]:
    """The discrete noise model of each channel at ``freq`` (``None``: noise-free)."""
    return tuple(spec.channel(name).noise_model(freq) for name in CHANNELS)


def draw_noise(spec: IMUSpec, freq: float, n: int, key: PRNGKeyArray, *, imu: int = 0, signal=None) -> Float[Array, "6 n"]:
    """The six channels' noise, ``(6, n)`` in :data:`CHANNELS` order, for IMU number ``imu``;
    with ``signal`` (the IMU's true ``(n, 6)`` or constant ``(1, 6)`` readings) the measured
    signal, true plus noise."""
    return _draw(channel_models(spec, freq), jax.random.fold_in(key, imu), int(n), signal)


def draw_noise_many(spec: IMUSpec, freq: float, n: int, keys: PRNGKeyArray, *, imu: int = 0) -> Float[Array, "R 6 n"]:
    """``R`` noise replications at once (vmapped over ``keys``), ``(R, 6, n)``."""
    models = channel_models(spec, freq)
    return jax.vmap(lambda k: _draw(models, jax.random.fold_in(k, imu), int(n)))(keys)
