"""``sim.backends.scan_chunks`` (the chunk loop of the MJX rollouts) against a plain Python loop
over the same chunks: same readings, same carried state, for totals with and without a remainder
and shorter than one chunk."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim.backends import scan_chunks


def _run(d, x, start, m):
    """A toy chunk: readings ``(m, 2)`` that depend on the physics carry ``d``, the inputs' state
    ``x`` and the chunk's first sample ``start``; both carries change from chunk to chunk."""
    i = start + jnp.arange(m)
    y = jnp.stack([d + 0.5 * i, x * jnp.cos(i)], axis=1)
    return d + m * 1.25, x * 0.9 + start, y


@pytest.mark.parametrize("total, chunk", [(12, 4), (14, 4), (3, 4), (1, 1)])
def test_scan_chunks_is_the_loop_over_chunks(total, chunk):
    got = jax.jit(lambda d, x: scan_chunks(_run, d, x, total, chunk))(jnp.float64(0.3), jnp.float64(2.0))
    d, x, want = 0.3, 2.0, []
    for start in range(0, total, chunk):
        d, x, y = _run(jnp.float64(d), jnp.float64(x), start, min(chunk, total - start))
        want.append(np.asarray(y))
    assert got.shape == (total, 2)
    np.testing.assert_allclose(np.asarray(got), np.concatenate(want), rtol=1e-15, atol=0)
