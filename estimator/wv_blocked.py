"""The classic Haar WV of a long series with the pyramid computed in cache-sized blocks.

:func:`estimator.wavelet_variance.wv_core` keeps each level's block sums
``S_j[t] = S_{j-1}[t] + S_{j-1}[t + 2^(j-1)]`` (``S_0`` the centred series, zero beyond N) at full
length: about six passes over N float64 per level through main memory (the next sums written, the
masked squares written, read back by the sum), 132 passes at N = 1e7. Here the same sums are formed
from the same two operands, so every ``S_j`` is bit-identical to the estimator's; only the order in
which the squares ``(S_j - 2 S_{j-1})^2`` are added changes (block partial sums, then their sum):

1. Levels 1..K (``K = log2(halo)``): the series is cut into blocks of ``block`` samples, each read
   with the ``2^K`` samples that follow it (the halo its K lags need), and the K levels run inside
   the block, whose arrays stay in the CPU cache; the block's ``S_K`` is written out once.
2. Levels K+1..J: ``S_K`` is viewed as rows of ``R = 2^K`` samples, ``S_K[q R + r]``. The lag
   ``2^(j-1) = R 2^(j-K-1)`` then moves along the rows only, so each group of ``cols`` columns is an
   independent ``[N / R, cols]`` pyramid with row lags 1, 2, 4, ...; the groups are processed one at a
   time, again in cache, each read in place (a strided slice of rows of ``8 cols`` bytes: copying
   the groups out first, a transpose of all of ``S_K``, cost 0.3 of stage 2 at N = 1e7).

About four passes over main memory in all, instead of six per level. Used by
:func:`estimator.wavelet_variance.wv_core` for the classic estimator at N >= :data:`MIN_N` (below
that the full-length pyramid is kept, bit for bit); the sums are still float64.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

MIN_N = 1 << 21
"""Series of at least this many samples take the blocked path (a shorter one fits in the cache)."""
BLOCK = 1 << 13
"""Samples per stage-1 block. Why 2^13 with a halo of 2^13 (1.8x the stage-1 samples of 2^15 + 2^12):
each of the 13 levels then touches arrays of 128 KiB that stay in the per-core L1/L2 cache, where
XLA:CPU's reduce-window and sum run about twice as fast per sample as on the 288 KiB arrays of
2^15 + 2^12; and stage 2 has 9 levels left instead of 10, at 1.5-2 ns per sample and level its
dearer part. Measured in process CPU time at N = 1e7 (``validation/bench_wv_blocked.py``,
``results/bench_wv_w5.md``): 0.77 of the time of (2^15, 2^12, 16)."""
HALO_LEVELS = 13
COLS = 64
"""Stage-2 column group width: [N / 2^13, 64] float64 groups (about 620 KiB at N = 1e7), rows of
512 bytes; 16 (the rows of 128 bytes of the earlier setting) was 1.2x slower, 256 1.15x."""


def _shift_sum(s, lag: int, axis: int):
    """``s[t] + s[t + lag]`` along ``axis`` (zero beyond the end): a dilated two-tap ``reduce_window``."""
    window = [1] * s.ndim
    window[axis] = 2
    dilation = [1] * s.ndim
    dilation[axis] = lag
    pad = [(0, 0)] * s.ndim
    pad[axis] = (0, lag)
    return jax.lax.reduce_window(s, jnp.zeros((), s.dtype), jax.lax.add, window, [1] * s.ndim, pad, window_dilation=dilation)


def blocked_sums(xc, levels: int, block: int = BLOCK, halo_levels: int = HALO_LEVELS, cols: int = COLS):
    """``sum_t W~_{j,t}^2`` (``W~ = tau_j W``, the non-boundary coefficients) for j = 1..levels, float64,
    of the centred series ``xc`` (see the module docstring)."""
    n = xc.shape[0]
    k = min(halo_levels, levels)
    halo = 1 << k
    if block % halo or (levels > k and halo % cols):  # cols matter only when stage 2 runs
        raise ValueError(f"block = {block} must be a multiple of 2^K = {halo}, and 2^K of cols = {cols}")
    n_blocks = -(-n // block)
    padded = jnp.pad(xc, (0, n_blocks * block + halo - n))
    idx = jax.lax.iota(jnp.int32, block)

    def stage1(b):
        seg = jax.lax.dynamic_slice(padded, (b * block,), (block + halo,))
        s, sums = seg, []
        for j in range(1, k + 1):
            s_next = _shift_sum(s, 1 << (j - 1), 0)
            w = (s_next - 2.0 * s)[:block]
            valid = b * block + idx < n - (1 << j) + 1
            sums.append(jnp.sum(jnp.where(valid, w * w, 0.0), dtype=jnp.float64))
            s = s_next
        return jnp.stack(sums), s[:block]

    sums1, s_k = jax.lax.map(stage1, jnp.arange(n_blocks))
    total = list(jnp.sum(sums1, axis=0))
    if levels == k:
        return jnp.stack(total)
    # stage 2: rows of R = 2^k (the shifts pad with zero rows, as the full-length pyramid pads with zeros)
    r = halo
    rows = n_blocks * block // r
    mat = s_k.reshape(rows, r)  # each group is read in place (rows of cols * 8 bytes), not transposed out first
    q = jax.lax.iota(jnp.int32, rows)[:, None]
    c = jax.lax.iota(jnp.int32, cols)[None, :]

    def stage2(g):
        s = jax.lax.dynamic_slice(mat, (0, g * cols), (rows, cols))
        t = q * r + g * cols + c  # the time index of each entry
        sums = []
        for j in range(k + 1, levels + 1):
            s_next = _shift_sum(s, 1 << (j - k - 1), 0)
            w = s_next - 2.0 * s
            sums.append(jnp.sum(jnp.where(t < n - (1 << j) + 1, w * w, 0.0), dtype=jnp.float64))
            s = s_next
        return jnp.stack(sums)

    sums2 = jax.lax.map(stage2, jnp.arange(r // cols))
    return jnp.concatenate([jnp.stack(total), jnp.sum(sums2, axis=0)])
