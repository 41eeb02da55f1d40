"""Benchmark: the blocked Haar pyramid (estimator.wv_blocked) against the full-length one and
AllanTools' overlapping ADEV at octave scales, at N = 1e7, interleaved rounds in one run (the short
form of ``validation.bench_wv``: no robust, covariance or prefix-sum rows).

    python -m validation.bench_wv_blocked [--n 10000000] [--repeat 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import os

import jax
import jax.numpy as jnp

from estimator import default_levels, wavelet_variance
from estimator.wavelet_variance import wv_core
from validation.bench_wv import interleaved
from validation.files import emit
from validation.timing import machine


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000_000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from baselines.numpy_impl import oadev_octaves

    n, load0 = args.n, os.getloadavg()[0]
    x = jax.block_until_ready(9.81 + 1e-4 * jax.random.normal(jax.random.key(0), (n,)))
    xh = jax.device_get(x)
    levels = default_levels(n)
    jsum = jax.jit(lambda v: jnp.sum(v))
    fns = {
        "ours, blocked pyramid (wavelet_variance)": lambda: wavelet_variance(x).nu2,
        "ours, full-length pyramid (before)": lambda: wv_core(x, levels, False, jnp.inf, jnp.float64, blocked=False),
        "AllanTools oadev at the same octave scales": lambda: oadev_octaves(xh, levels),
        "floor: jitted jnp.sum of x (one read)": lambda: jsum(x),
    }
    med = interleaved(fns, args.repeat)
    ours = med["ours, blocked pyramid (wavelet_variance)"]
    walk = jnp.cumsum(jax.random.normal(jax.random.key(1), (n,)))
    diffs = [
        float(jnp.max(jnp.abs(wavelet_variance(v).nu2 / wv_core(v, levels, False, jnp.inf, jnp.float64, blocked=False) - 1)))
        for v in (x, walk)
    ]
    lines = [
        f"# Blocked Haar pyramid at N = {n:,}",
        "",
        f"Machine: {machine()}, {os.cpu_count()} CPU cores, load average {load0:.1f} at the start and "
        f"{os.getloadavg()[0]:.1f} at the end. Medians of {args.repeat} interleaved rounds after a warm-up.",
        "",
        "| implementation | time [s] | ratio to ours |",
        "|---|---:|---:|",
        *[f"| {k} | {v:.4g} | {v / ours:.2f} |" for k, v in med.items()],
        "",
        f"- AllanTools / ours: **{med['AllanTools oadev at the same octave scales'] / ours:.2f}x** (aim 5x); full-length "
        f"pyramid / ours: {med['ours, full-length pyramid (before)'] / ours:.2f}x; ours / one-read floor: "
        f"{ours / med['floor: jitted jnp.sum of x (one read)']:.1f}x (aim 2x).",
        f"- Largest relative difference from the full-length pyramid over all {levels} levels: {diffs[0]:.1e} on "
        f"9.81 + 1e-4 N(0,1), {diffs[1]:.1e} on a unit-step random walk (the block sums are bit-identical; only "
        "the order of the final sums differs).",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
