"""The speed paths of issue 18 give the answers of the plain computation: the distinct
Levenberg-Marquardt runs of a level (estimator.gmwm._lane_tables), fit_many in chunks on the CPU,
and select's stage reports."""

import itertools

import jax
import jax.numpy as jnp
import pytest

from estimator.core import map_in_chunks
from estimator.gmwm import _lane_tables, _level_tables, fit, fit_many
from estimator.selection import select
from sim.imu_models import NoiseModel


@pytest.mark.parametrize(("k", "n_grid"), [(1, 4), (2, 1), (3, 4), (4, 2), (7, 4)])
def test_lane_tables_cover_every_distinct_start(k, n_grid):
    """Brute force: every slot of the [W, n_grid + k] start table is solved by a lane with the same
    (sub-model, slot), or is a copy of the first grid start (a missing sub-model start) and reads the
    lane of that sub-model's first grid start; each real (sub-model, slot) is solved exactly once."""
    lane_w, lane_slot, slot_lane = _lane_tables(k, n_grid)
    masks, lv_idx, lv_sub = _level_tables(k)
    for lv in range(lv_idx.shape[0]):
        idx, subs = lv_idx[lv].tolist(), lv_sub[lv].tolist()
        lanes = list(zip(lane_w[lv].tolist(), lane_slot[lv].tolist(), strict=True))
        real = len(set(idx))
        need = {(w, s) for w in range(real) for s in range(n_grid + k) if s < n_grid or subs[w][s - n_grid] >= 0}
        assert need == set(lanes)  # padding only repeats a needed lane
        for w, s in itertools.product(range(len(idx)), range(n_grid + k)):
            src_w = min(w, real - 1)  # padded sub-models repeat the level's last one
            want = (src_w, s) if (src_w, s) in need else (src_w, 0)
            assert lanes[slot_lane[lv, w, s]] == want


def test_fit_many_in_cpu_chunks_equals_single_fits():
    """B = 5 series (one chunk of 4 and a remainder of 1 on the CPU): the same objectives and
    parameters as one fit at a time (to 1e-10; bit-identical in practice)."""
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 100.0)
    xs = jax.vmap(lambda k: model.simulate(k, 2**11))(jax.random.split(jax.random.key(5), 5))
    many = fit_many(xs, "WN+RW", 100.0)
    for i in range(xs.shape[0]):
        one = fit(xs[i], "WN+RW", 100.0)
        assert jnp.allclose(many.u[i], one.u, rtol=1e-10, atol=1e-12)
        assert jnp.allclose(many.objective[i], one.objective, rtol=1e-10)
        assert bool(many.converged[i]) == bool(one.converged)


def test_map_in_chunks_is_vmap():
    xs = jnp.arange(10.0).reshape(5, 2)
    fn = lambda x: jnp.sum(x**2)  # noqa: E731
    for size in (1, 2, 4, 5, 8):
        assert jnp.array_equal(map_in_chunks(fn, xs, size), jax.vmap(fn)(xs))


def test_select_reports_its_stages():
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 100.0)
    x = model.simulate(jax.random.key(1), 2**11)
    heard = []
    sel = select(x, 100.0, ["WN", "WN+RW"], progress=heard.append)
    assert sel.best in ("WN", "WN+RW")
    assert len(heard) == 2 and heard[0].startswith("fitting the union WN+RW (3 sub-models)")
    assert heard[1] == "criteria of 2 candidates"


@pytest.mark.parametrize("n", [2**12, 12345])
def test_covariances_of_many_models_equal_one_at_a_time(n):
    """estimator.inference.model_covariances (one pass over the frequencies for all sub-models)
    against model_covariance called per sub-model, QN's cumulant term included: equal to 1e-10
    (the sums round differently; see estimator.covariance.model_wv_covariances)."""
    from estimator.inference import model_covariance, model_covariances
    from estimator.layout import layout_of

    layout = layout_of("WN+QN+GM+GM+RW+DR")
    levels = 9
    nu_hat = jnp.full(levels, 1e-6)
    key = jax.random.key(2)
    us = -6.0 + 2.0 * jax.random.normal(key, (5, layout.n_params))
    us = us.at[:, jnp.asarray(layout.gm_log_beta_dt)].set(jnp.asarray([-3.0, -0.5]))
    masks = jnp.asarray(
        [[1, 1, 1, 1, 1, 1], [1, 0, 1, 0, 1, 0], [0, 1, 0, 0, 0, 0], [1, 0, 0, 1, 1, 1], [0, 0, 0, 0, 1, 0]], float
    )
    many = jax.jit(lambda a, m: model_covariances(layout, a, m, nu_hat, n, 1.0))(us, masks)
    one_at_a_time = jax.jit(lambda a, m: model_covariance(layout, a, m, nu_hat, n, 1.0))
    # the trend term computed only where the DR may be (rows 0 and 3; rows 1, 2 and 4 have no DR)
    rows = jax.jit(lambda a, m: model_covariances(layout, a, m, nu_hat, n, 1.0, trend_rows=(0, 3)))(us, masks)
    for i in range(us.shape[0]):
        one = one_at_a_time(us[i], masks[i])
        assert jnp.allclose(many[i], one, rtol=1e-10, atol=0.0), i
        assert jnp.allclose(rows[i], one, rtol=1e-10, atol=0.0), i


def test_bootstrap_refits_with_shared_integrals_equal_the_core():
    """refit_wv (the B pilot integrals in one pass, then the sub-model fits in chunks) against the
    estimator's fit_core on each wavelet variance: the same weighting and fits (to 1e-9)."""
    from estimator.core import scales
    from estimator.gmwm import fit_core
    from estimator.inference import refit_wv
    from estimator.layout import layout_of

    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 100.0)
    xs = jax.vmap(lambda k: model.simulate(k, 2**11))(jax.random.split(jax.random.key(9), 5))
    nus = jnp.stack([fit(x, "WN+RW", 100.0).wv.nu2 for x in xs])
    layout, tau, n = layout_of("WN+RW"), scales(nus.shape[1]), 2**11
    core, whiten, cov = refit_wv(nus, tau, layout, "diag", n, 1.0)
    for i in range(nus.shape[0]):
        one, w1, c1 = fit_core(nus[i], tau, layout, "diag", 4, 64, 1e-8, n, 1.0)
        assert jnp.allclose(cov[i], c1, rtol=1e-10, atol=0.0)
        assert jnp.allclose(core.objective[i], one.objective, rtol=1e-9)
        assert jnp.allclose(core.u[i], one.u, rtol=1e-8, atol=1e-10)
