"""estimator.gmwm.solve_submodels: the lanes run in chunks (SUBMODEL_LANE_CHUNK, on the CPU) give the fits
of the one padded batch per level, for every sub-model (to rounding)."""

import jax
import jax.numpy as jnp
import pytest

from estimator import gmwm
from estimator.layout import layout_of
from estimator.wavelet_variance import wavelet_variance
from sim.imu_models import NoiseModel


@pytest.mark.slow
def test_chunked_lanes_give_the_padded_batch_fits(monkeypatch):
    layout = layout_of(("WN", "QN", "GM", "RW", "DR"))  # k = 5: 350 padded lane slots, 288 in chunks of 32
    truth = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 0.5}, {"sqrt_q": 1e-4}], 100.0)
    wv = wavelet_variance(truth.simulate(jax.random.key(3), 2**12))
    w = gmwm.whitening(gmwm.pilot_covariance(layout, wv.nu2, wv.scales, wv.n, 1.0), "diag")

    def run(chunk):
        monkeypatch.setattr(gmwm, "SUBMODEL_LANE_CHUNK", chunk)
        fn = jax.jit(lambda nu, tau, w: gmwm.solve_submodels(nu, tau, w, layout, 4, 64, 1e-8))
        return fn(wv.nu2, wv.scales, w)

    assert gmwm.submodel_lane_chunk() == gmwm.SUBMODEL_LANE_CHUNK or jax.default_backend() != "cpu"
    whole, chunked = run(1000), run(32)  # 1000: no chunking holds fewer slots, so one batch per level
    assert bool(jnp.all(jnp.isfinite(whole.objective)))
    # the same runs, batched differently: equal up to the rounding of the batched kernels (select at 2^18,
    # 63 candidates: 1.1e-11 relative at most, both signs; validation.check_select_same)
    assert jnp.allclose(chunked.objective, whole.objective, rtol=1e-9, atol=0.0)
