"""The blocked Haar pyramid (estimator.wv_blocked) at its default block shape (blocks of 2^13 with a
halo of 2^13, stage-2 groups of 64 columns): exact against rational arithmetic on float data and on
integers, equal to the full-length pyramid to ~1e-16, and every level count accepted."""

from fractions import Fraction

import jax
import jax.numpy as jnp
import pytest

from estimator.core import n_coef, scales
from estimator.wavelet_variance import wv_core
from estimator.wv_blocked import BLOCK, COLS, HALO_LEVELS, blocked_sums

N = 2 * BLOCK + 1234  # three stage-1 blocks (the last one partial), and stage 2 at levels 14
LEVELS = 14
_blocked = jax.jit(blocked_sums, static_argnums=1)  # one compilation for every series of N samples


def exact_sums(x: list, levels: int) -> list[Fraction]:
    """``sum_t (tau_j W_{j,t})^2`` over the non-boundary t, exactly (Fractions of the float64 values):
    the later block sum of m = 2^(j-1) samples less the earlier one, from exact prefix sums."""
    prefix = [Fraction(0)]
    for v in x:
        prefix.append(prefix[-1] + Fraction(v))
    out = []
    for j in range(1, levels + 1):
        m = 1 << (j - 1)
        out.append(sum((prefix[t + 2 * m] - 2 * prefix[t + m] + prefix[t]) ** 2 for t in range(len(x) - 2 * m + 1)))
    return out


def series(kind: str):
    e = jax.random.normal(jax.random.key(11), (N,))
    if kind == "offset":  # an accelerometer at rest: 9.81 m/s^2 and 1e-4 m/s^2 of noise
        x = 9.81 + 1e-4 * e
    elif kind == "random_walk":  # unit steps: block sums far larger than their differences
        x = jnp.cumsum(e)
    else:  # integers: every block sum exact in float64
        x = jnp.round(1000 * e)
    return x - jnp.mean(x)


def test_default_shape_runs_both_stages():
    assert HALO_LEVELS < LEVELS and N > 2 * BLOCK and (1 << HALO_LEVELS) % COLS == 0


@pytest.mark.parametrize("kind", ["offset", "random_walk", "integer"])
def test_default_blocks_exact(kind):
    """Against exact rational sums of the same float64 input: the block sums carry O(j) roundings,
    so the sums of squares must be exact to ~1e-15 relative (integers: to their accumulation only)."""
    xc = series(kind)
    got = _blocked(xc, LEVELS)
    exact = exact_sums([float(v) for v in xc.tolist()], LEVELS)
    errs = [abs(Fraction(float(g)) / e - 1) for g, e in zip(got.tolist(), exact, strict=True)]
    assert float(max(errs)) < 2e-15


@pytest.mark.parametrize("kind", ["offset", "random_walk"])
def test_default_blocks_match_full_length_pyramid(kind):
    """Bit-identical block sums, the squares added in another order: within 1e-15 relative of the
    full-length pyramid (the estimator below MIN_N) at every level."""
    xc = series(kind)
    ref = wv_core(xc, LEVELS, False, jnp.inf, jnp.float64, blocked=False)
    got = _blocked(xc - jnp.mean(xc), LEVELS) / n_coef(N, LEVELS) / scales(LEVELS) ** 2
    assert float(jnp.max(jnp.abs(got / ref - 1))) < 1e-15


@pytest.mark.parametrize("levels", [1, 3, 5])
def test_few_levels_accepted(levels):
    """Fewer levels than the halo (K = levels, no stage 2): the column width does not apply (before,
    ``levels < log2(cols)`` raised a ValueError, so ``wavelet_variance(x, levels=3)`` failed at N >= 2^21)."""
    xc = series("offset")
    ref = wv_core(xc, levels, False, jnp.inf, jnp.float64, blocked=False)
    got = wv_core(xc, levels, False, jnp.inf, jnp.float64, blocked=True)
    assert float(jnp.max(jnp.abs(got / ref - 1))) < 1e-15
