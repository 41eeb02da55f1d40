"""The block draw of the chain (sim/chain_draw.py): its output has exactly the law of the
sample-by-sample path. The Gaussian part is linear in the normals it draws, so its covariance is
computed exactly (Jacobian) and compared with the explicit sum ``T Cov(x) T^T`` of the internal
process's covariance through the filter and decimation matrix ``T``; the polyphase filter and the
drift are compared with :func:`sim.chain.apply_chain` on the same internal samples."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim.chain import Chain, apply_chain, draw_chain, internal_samples
from sim.chain_draw import gaussian_blocks, n_normals, polyphase, polyphase_filter, usable
from sim.imu_models import NoiseModel
from sim.imu_spec import load_spec

FS = 800.0


def _explicit_cov(model, h, d, n):
    """``T Cov(x) T^T``: WN ``sigma2 delta``, GM ``s0 phi^|i-j|``, RW ``gamma2 min(i, j)`` (x_0 = 0)."""
    length = h.size
    i = np.arange((n - 1) * d + length, dtype=float)
    cx = np.zeros((i.size, i.size))
    for c in model.components:
        if c.kind == "WN":
            cx += float(c.sigma2) * np.eye(i.size)
        elif c.kind == "GM":
            cx += float(c.stationary_variance) * np.exp(-float(c.beta_dt) * np.abs(i[:, None] - i[None, :]))
        elif c.kind == "RW":
            cx += float(c.gamma2) * np.minimum(i[:, None], i[None, :])
    t = np.zeros((n, i.size))
    for k in range(n):
        t[k, length - 1 + k * d - np.arange(length)] = h
    return t @ cx @ t.T


@pytest.mark.parametrize(
    ("spec", "kf", "chain", "d"),
    [
        ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 0.02}, {"sqrt_q": 2e-4}], Chain(FS, "bartlett", taps=7), 8),
        ("WN+GM", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-5, "tau": 100.0}], Chain(FS, "bartlett", taps=7), 8),
        ("GM+GM", [{"sqrt_q": 1e-3, "tau": 0.003}, {"sqrt_q": 1e-4, "tau": 5.0}], Chain(FS, "boxcar", taps=20), 4),
        ("RW", [{"sqrt_q": 1e-3}], Chain(FS, "boxcar", taps=3), 5),
        ("WN", [{"sqrt_q": 1e-3}], Chain(FS, "none"), 8),
    ],
)
def test_block_draw_has_the_exact_covariance(spec, kf, chain, d):
    model = NoiseModel.from_continuous(spec, kf, FS)
    h = np.asarray(chain.impulse())
    a = polyphase(jnp.asarray(h), d)
    n = 7
    width, s = n_normals(model, a)
    xi, z0 = jnp.zeros((width, n + a.shape[0] - 1)), jnp.zeros(s)
    jx, jz = jax.jacfwd(lambda x, z: gaussian_blocks(model, a, n, x, z), argnums=(0, 1))(xi, z0)
    jx, jz = np.asarray(jx).reshape(n, -1), np.asarray(jz).reshape(n, -1)
    ref = _explicit_cov(model, h, d, n)
    np.testing.assert_allclose(jx @ jx.T + jz @ jz.T, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert usable(model, chain, d)


def test_polyphase_filter_and_drift_match_apply_chain():
    chain, d, n = Chain(FS, "bartlett", taps=5), 4, 50
    h = chain.impulse()
    a = polyphase(h, d)
    x = jax.random.normal(jax.random.key(3), ((n + a.shape[0] - 1) * d,))
    ref = apply_chain(chain, x[: internal_samples(chain, n, d)], n, d)[0]
    np.testing.assert_allclose(np.asarray(polyphase_filter(x, a, n)), np.asarray(ref), rtol=0, atol=1e-15)
    from sim.chain_draw import block_noise

    dr = NoiseModel.from_continuous("DR", [{"omega": 0.3}], FS)
    xi = dr.simulate(jax.random.key(0), internal_samples(chain, n, d))
    np.testing.assert_allclose(
        np.asarray(block_noise(dr, h, d, n, jax.random.key(0))), np.asarray(apply_chain(chain, xi, n, d)[0]), rtol=1e-13
    )


def test_grade_draw_is_on_the_lsb_grid_with_the_filter_lag_one():
    """The ADIS16405 grade's gyro through the block draw: on the 0.05 deg/s grid, and the lag-one
    correlation of the white noise through a 7-tap Bartlett decimated by 8, 35/231 (before rounding,
    which adds a nearly white LSB^2/12)."""
    spec = load_spec("adis16405")
    n = 40_000
    out, clipped = draw_chain(spec, 100.0, n, jax.random.key(5), signal=jnp.zeros((1, 6)))
    g = np.asarray(out[0])
    lsb = spec.channel("gyro_x").chain.lsb
    np.testing.assert_allclose(g / lsb, np.round(g / lsb), atol=1e-9)
    assert clipped == [0] * 6
    sigma2 = float(spec.channel("gyro_x").noise_model(FS).components[0].sigma2)
    var_v = sigma2 * float(np.sum(np.asarray(spec.channel("gyro_x").chain.impulse()) ** 2))
    x = g - g.mean()
    rho1 = float(x[1:] @ x[:-1] / (x @ x))
    expect = 35 / 231 * var_v / (var_v + lsb**2 / 12)
    assert abs(rho1 - expect) < 4.0 / np.sqrt(n)
