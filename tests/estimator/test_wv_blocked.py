"""The blocked Haar pyramid (estimator.wv_blocked): exact sums of squares on integer data, and the
estimator's own values (full-length pyramid) to the last bits on a 9.81 offset and a strong random walk."""

import jax
import jax.numpy as jnp
import pytest

from estimator.core import n_coef, scales
from estimator.wavelet_variance import wv_core
from estimator.wv_blocked import MIN_N, blocked_sums

SMALL = dict(block=64, halo_levels=3, cols=2)  # several blocks, halo and column groups on a short series


def exact_sums(x: list[int], levels: int) -> list[int]:
    """``sum_t (tau_j W_{j,t})^2`` over the non-boundary t, in Python integers (exact), from the
    direct definition: the later block sum of m = 2^(j-1) samples less the earlier one."""
    prefix = [0]
    for v in x:
        prefix.append(prefix[-1] + v)
    out = []
    for j in range(1, levels + 1):
        m = 1 << (j - 1)
        out.append(sum((prefix[t + 2 * m] - 2 * prefix[t + m] + prefix[t]) ** 2 for t in range(len(x) - 2 * m + 1)))
    return out


@pytest.mark.parametrize("n, levels", [(1000, 8), (1500, 3), (777, 9)])
def test_blocked_sums_exact_on_integers(n, levels):
    """Integer data: every block sum is exact in float64, so the sums of squares must equal the
    exact integers to the rounding of their own accumulation (1e-14 relative)."""
    x = jax.random.randint(jax.random.key(n), (n,), -1000, 1001)
    got = jax.jit(lambda v: blocked_sums(v, levels, **SMALL))(x.astype(jnp.float64))
    exact = exact_sums([int(v) for v in x.tolist()], levels)
    for g, e in zip(got.tolist(), exact, strict=True):
        assert abs(g / e - 1) < 1e-14


@pytest.mark.parametrize("series", ["offset", "random_walk"])
def test_blocked_matches_full_length_pyramid(series):
    """Same block sums as the full-length pyramid (bit for bit); only the order of the final sums
    differs: within 1e-14 relative at every scale, on the accelerometer stress series (9.81 + 1e-4
    noise) and on a strong random walk (unit steps)."""
    n = 3000
    key = jax.random.key(7)
    e = jax.random.normal(key, (n,))
    x = 9.81 + 1e-4 * e if series == "offset" else jnp.cumsum(e)
    levels = 10
    ref = wv_core(x, levels, False, jnp.inf, jnp.float64)  # N < MIN_N: the full-length pyramid
    got = jax.jit(lambda v: blocked_sums(v - jnp.mean(v), levels, **SMALL))(x) / n_coef(n, levels) / scales(levels) ** 2
    assert float(jnp.max(jnp.abs(got / ref - 1))) < 1e-14


def test_bad_block_shape():
    with pytest.raises(ValueError, match="multiple of"):
        blocked_sums(jnp.zeros(100), 4, block=12, halo_levels=3, cols=2)


def test_threshold_is_long():
    assert MIN_N >= 1 << 20  # the pinned outputs (N <= 2^20) keep the full-length pyramid bit for bit
