"""Benchmark for issue 18, aim 3: the wavelet variance at N = 1e7 on the CPU against AllanTools'
overlapping ADEV at the same octave scales and against the floor of one streaming read of x, all in
one run with interleaved rounds. This is THE source of truth for aim 3 (``validation.bench_wv``
also times the robust, float32 and covariance paths, whose rounds make its shared-machine ratios
move; it stays for those rows).

    python -m validation.bench_wv_blocked [--n 10000000] [--repeat 5] [--out results/bench_wv_w5.md]

Rows (wall times, medians of interleaved rounds after a warm-up; also the process CPU time, user +
system of all threads, which a loaded machine inflates far less than the wall time):

- ours: ``wavelet_variance(x).nu2`` (the blocked pyramid of ``estimator.wv_blocked`` from N = 2^21);
- ours before: the blocked pyramid as merged before this change (blocks of 2^15 with a 2^12 halo,
  stage-2 groups of 16 columns transposed out first), kept here verbatim as :func:`blocked_sums_g4`;
- the full-length pyramid (the estimator below N = 2^21);
- AllanTools ``oadev`` at taus 2^1..2^J (``baselines.numpy_impl.oadev_octaves``), the package itself;
- floors: a jitted ``jnp.sum`` and numpy's ``sum`` of x (one read of 8 N bytes; x was just written,
  and at 80 MB it fits this machine's 480 MiB L3, so this is a cache-warm read), and the DRAM floor:
  a jitted ``jnp.sum`` of a 1 GiB array (twice the L3), scaled to 8 N bytes.

The aim: ours at least 5x faster than AllanTools, and within 2x of the floor.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import jax
import jax.numpy as jnp

from estimator import default_levels, wavelet_variance
from estimator.core import n_coef, scales
from estimator.wavelet_variance import wv_core
from estimator.wv_blocked import BLOCK, COLS, HALO_LEVELS
from validation.files import emit
from validation.timing import machine

OURS = "ours: wavelet_variance (blocked pyramid)"
BEFORE = "ours before (blocks 2^15 + 2^12 halo, 16 columns)"
FULL = "ours, full-length pyramid (the path below N = 2^21)"
ALLAN = "AllanTools oadev at the same octave scales"
FLOOR_JAX = "floor: jitted jnp.sum of x (one read, cache-warm)"
FLOOR_NP = "floor: numpy sum of x (one read, cache-warm)"
FLOOR_DRAM = "floor: jitted jnp.sum of a 1 GiB array, scaled to 8 N bytes (DRAM)"


def _shift_sum(s, lag: int, axis: int):
    window = [1] * s.ndim
    window[axis] = 2
    dilation = [1] * s.ndim
    dilation[axis] = lag
    pad = [(0, 0)] * s.ndim
    pad[axis] = (0, lag)
    return jax.lax.reduce_window(s, jnp.zeros((), s.dtype), jax.lax.add, window, [1] * s.ndim, pad, window_dilation=dilation)


def blocked_sums_g4(xc, levels: int, block: int = 1 << 15, halo_levels: int = 12, cols: int = 16):
    """``estimator.wv_blocked.blocked_sums`` as merged at 9dda9cb (the "before" row), unchanged."""
    n = xc.shape[0]
    k = min(halo_levels, levels)
    halo = 1 << k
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
    r = halo
    rows = n_blocks * block // r
    groups = s_k.reshape(rows, r // cols, cols).transpose(1, 0, 2)
    q = jax.lax.iota(jnp.int32, rows)[:, None]
    c = jax.lax.iota(jnp.int32, cols)[None, :]

    def stage2(args):
        g, s = args
        t = q * r + g * cols + c
        sums = []
        for j in range(k + 1, levels + 1):
            s_next = _shift_sum(s, 1 << (j - k - 1), 0)
            w = s_next - 2.0 * s
            sums.append(jnp.sum(jnp.where(t < n - (1 << j) + 1, w * w, 0.0), dtype=jnp.float64))
            s = s_next
        return jnp.stack(sums)

    sums2 = jax.lax.map(stage2, (jnp.arange(r // cols), groups))
    return jnp.concatenate([jnp.stack(total), jnp.sum(sums2, axis=0)])


def _before_wv(x, levels: int):
    """The classic estimator of ``wv_core`` with the "before" pyramid (same centring and scaling)."""
    xc = x - jnp.mean(x, dtype=jnp.float64)
    return blocked_sums_g4(xc, levels) / n_coef(x.shape[0], levels) / scales(levels) ** 2


def interleaved(fns: dict, repeat: int) -> tuple[dict, dict]:
    """Median wall and process CPU time (s) of each of ``fns`` over ``repeat`` rounds, the functions
    alternating within each round after one warm-up call each."""
    for fn in fns.values():
        jax.block_until_ready(fn())
    wall = {k: [] for k in fns}
    cpu = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            c, t = time.process_time(), time.perf_counter()
            jax.block_until_ready(fn())
            wall[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    return ({k: statistics.median(v) for k, v in wall.items()}, {k: statistics.median(v) for k, v in cpu.items()})


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000_000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--dram-bytes", type=int, default=1 << 30, help="size of the array of the DRAM floor")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from baselines.numpy_impl import oadev_octaves, stream_sum

    n, load0 = args.n, os.getloadavg()[0]
    x = jax.block_until_ready(9.81 + 1e-4 * jax.random.normal(jax.random.key(0), (n,)))
    xh = jax.device_get(x)
    big = jax.block_until_ready(jnp.ones(args.dram_bytes // 8))
    scale_dram = 8 * n / args.dram_bytes
    levels = default_levels(n)
    jsum = jax.jit(lambda v: jnp.sum(v))
    before = jax.jit(_before_wv, static_argnums=1)
    fns = {
        OURS: lambda: wavelet_variance(x).nu2,
        BEFORE: lambda: before(x, levels),
        FULL: lambda: wv_core(x, levels, False, jnp.inf, jnp.float64, blocked=False),
        ALLAN: lambda: oadev_octaves(xh, levels),
        FLOOR_JAX: lambda: jsum(x),
        FLOOR_NP: lambda: stream_sum(xh),
        FLOOR_DRAM: lambda: jsum(big),
    }
    wall, cpu = interleaved(fns, args.repeat)
    wall[FLOOR_DRAM] *= scale_dram
    cpu[FLOOR_DRAM] *= scale_dram
    ours, ours_cpu = wall[OURS], cpu[OURS]
    floor_warm = min(wall[FLOOR_JAX], wall[FLOOR_NP])
    floor_dram = wall[FLOOR_DRAM]

    walk = jnp.cumsum(jax.random.normal(jax.random.key(1), (n,)))
    acc = []
    for v in (x, walk):
        new = wavelet_variance(v).nu2
        full = wv_core(v, levels, False, jnp.inf, jnp.float64, blocked=False)
        old = before(v, levels)
        acc.append((float(jnp.max(jnp.abs(new / full - 1))), float(jnp.max(jnp.abs(new / old - 1)))))
    lines = [
        f"# Wavelet variance at N = {n:,} (issue 18, aim 3)",
        "",
        f"Machine: {machine()}, {os.cpu_count()} CPU cores, load average {load0:.1f} at the start and "
        f"{os.getloadavg()[0]:.1f} at the end. Medians of {args.repeat} interleaved rounds after a warm-up; "
        f"J = {levels} levels. Blocked pyramid: blocks of 2^{BLOCK.bit_length() - 1} with a halo of "
        f"2^{HALO_LEVELS}, stage-2 groups of {COLS} columns.",
        "",
        "| implementation | wall [s] | wall / ours | CPU [s] | CPU / ours |",
        "|---|---:|---:|---:|---:|",
        *[f"| {k} | {wall[k]:.4g} | {wall[k] / ours:.2f} | {cpu[k]:.4g} | {cpu[k] / ours_cpu:.2f} |" for k in fns],
        "",
        f"- AllanTools / ours: **{wall[ALLAN] / ours:.2f}x** in wall time, {cpu[ALLAN] / ours_cpu:.2f}x in CPU "
        f"time (aim 5x). Before / ours: {wall[BEFORE] / ours:.2f}x wall, {cpu[BEFORE] / ours_cpu:.2f}x CPU; "
        f"full-length pyramid / ours: {wall[FULL] / ours:.2f}x wall.",
        f"- Ours / floor: **{ours / floor_warm:.1f}x** the cache-warm read ({floor_warm * 1e3:.1f} ms, "
        f"{8 * n / floor_warm / 1e9:.1f} GB/s), {ours / floor_dram:.1f}x the DRAM read ({floor_dram * 1e3:.1f} ms, "
        f"{8 * n / floor_dram / 1e9:.1f} GB/s) (aim: within 2x).",
        f"- Largest relative difference over all {levels} levels, ours against the full-length pyramid / "
        f"against before: {acc[0][0]:.1e} / {acc[0][1]:.1e} on 9.81 + 1e-4 N(0,1), {acc[1][0]:.1e} / "
        f"{acc[1][1]:.1e} on a unit-step random walk (the block sums are the same bit for bit; only the "
        "order of the final sums differs).",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
