"""The Feldman-Cousins intervals are skipped (``lax.cond``) when no component needs one: the values
that the intervals use must not change (``estimator.boundary.amplitude_intervals``)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import pytest

from estimator import asymptotic_intervals, fit
from estimator.boundary import amplitude_intervals
from estimator.gmwm import whitening
from estimator.inference import model_covariance
from estimator.layout import layout_of
from sim.imu_models import NoiseModel

FREQ = 100.0
N = 2**15  # long enough that the RW is > 4 standard errors above zero (at 2^12 it was 3.3)


def _setup():
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3}], FREQ)
    res = fit(model.simulate(jax.random.key(3), N), "WN+RW", FREQ)
    layout = layout_of("WN+RW")
    mask = jnp.ones(2)
    nu, tau = res.wv.nu2, res.wv.scales
    cov = model_covariance(layout, res.u, mask, nu, N, 1.0)
    cov_at = partial(model_covariance, layout, mask=mask, nu_hat=nu, n=N, eff=1.0)
    args = (layout, res.u, mask, nu, tau, whitening(res.cov, res.weighting), cov, cov_at, res.weighting, 0.95, N, 1.0)
    return res, args


@pytest.mark.slow  # 302 s on the loaded 2-core CPU (three compilations of the interval code)
def test_skip_leaves_used_values_unchanged():
    res, args = _setup()
    assert not bool(jnp.any(res.at_boundary))
    run = jax.jit(lambda flags: amplitude_intervals(*args, at_boundary=flags))
    always = jax.jit(lambda: amplitude_intervals(*args))()
    skipped = run(jnp.array([False, False]))
    forced = run(jnp.array([False, True]))  # the RW flagged: the Feldman-Cousins branch runs
    z, se = always[0], always[1]
    assert bool(jnp.all(z / se > 4.0))  # both amplitudes far from zero: no interval needed
    for got in (skipped, forced):
        assert jnp.array_equal(got[0], z) and jnp.array_equal(got[1], se)
    assert jnp.array_equal(skipped[2], jnp.zeros(2)) and bool(jnp.all(jnp.isinf(skipped[3])))
    assert jnp.allclose(forced[2], always[2], rtol=1e-12) and jnp.allclose(forced[3], always[3], rtol=1e-12)
    # end to end: with nothing at or near the boundary every interval is the log-scale l -/+ z se
    ci = asymptotic_intervals(res)
    zq = jax.scipy.special.ndtri(0.975)
    l_kf = jnp.log(ci.kf)
    assert jnp.allclose(jnp.log(ci.kf_low), l_kf - zq * ci.kf_se, rtol=1e-12)
    assert jnp.allclose(jnp.log(ci.kf_high), l_kf + zq * ci.kf_se, rtol=1e-12)
