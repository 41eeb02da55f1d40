"""estimator.wavelet_variance.without_intervals: NaN WV intervals, everything else bit for bit the
same, and no trace made inside it serves a call made after it (JAX's caches)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.wavelet_variance import ci_factors, wavelet_variance, without_intervals


def _series(n, seed=3):
    rng = np.random.default_rng(seed)
    return jnp.asarray(rng.standard_normal(n) + np.cumsum(1e-2 * rng.standard_normal(n)))


def _leaves(wv):
    return {k: np.asarray(getattr(wv, k)) for k in ("scales", "nu2", "ci_low", "ci_high", "n_coef")}


def test_nan_intervals_and_the_same_bits_otherwise():
    x = _series(3000)
    ref = _leaves(wavelet_variance(x))
    with without_intervals():
        low, high = ci_factors(3000, 10, 1.0)
        inside = _leaves(jax.jit(wavelet_variance)(x))
    assert np.isnan(np.asarray(low)).all() and np.isnan(np.asarray(high)).all() and low.shape == (10,)
    assert np.isnan(inside["ci_low"]).all() and np.isnan(inside["ci_high"]).all()
    assert np.isfinite(ref["ci_low"]).all() and (ref["ci_low"] < ref["nu2"]).all() and (ref["nu2"] < ref["ci_high"]).all()
    for k in ("scales", "nu2", "n_coef"):
        assert inside[k].tobytes() == ref[k].tobytes(), k
    # the jitted trace made inside does not serve the same call afterwards: real intervals again
    after = _leaves(jax.jit(wavelet_variance)(x))
    for k in ref:
        assert after[k].tobytes() == ref[k].tobytes(), k
    assert np.isfinite(np.asarray(ci_factors(3000, 10, 1.0)[0])).all()


def test_nested_and_restored_on_error():
    with without_intervals():
        with without_intervals():
            pass
        assert np.isnan(np.asarray(ci_factors(100, 4, 1.0)[0])).all()  # still inside the outer one
    try:
        with without_intervals():
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert np.isfinite(np.asarray(ci_factors(100, 4, 1.0)[0])).all()


def test_no_quantile_is_computed_inside(monkeypatch):
    import sys

    mod = sys.modules["estimator.wavelet_variance"]  # the package's attribute of that name is the function

    def boom(*a, **k):
        raise AssertionError("chi2_ppf called")

    monkeypatch.setattr(mod, "chi2_ppf", boom)
    with without_intervals():
        jax.jit(wavelet_variance).lower(_series(777))  # a length no other test asked for
    with pytest.raises(AssertionError, match="chi2_ppf called"):
        ci_factors(777, 8, 1.0)  # outside: computed (here: the patched quantile)
