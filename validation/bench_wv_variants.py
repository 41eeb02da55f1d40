"""Benchmark: other ways to build the Haar WV pyramid, each checked bit for bit against the estimator's.

    python -m validation.bench_wv_variants [--n 10000000] [--repeat 5] [--out FILE]

Issue 18 (aim 3) asks the wavelet variance at N = 1e7 to be within 2x of one streaming pass over the
data, and its outputs to stay identical. The estimator (``estimator.wavelet_variance.wv_core``)
makes, per level j (half-width ``m = 2^(j-1)``), the next block sums ``S_j[t] = S_{j-1}[t] +
S_{j-1}[t + m]`` (zero beyond N) by a dilated ``reduce_window``, then ``sum((S_j - 2 S_{j-1})^2)``
over the valid ``t``. Any formulation that adds the same two operands gives the same ``S_j`` bit
for bit; the final masked sum is written the same way, but XLA may fuse it differently once its
producer changes (then its summation order, and the last bits, change: the report checks). The
variants timed here:

- ``pad+slice``: ``S + pad(S[m:], (0, m))``, one fused elementwise pass;
- ``conv``: a two-tap dilated convolution with weights 1 (``1 * a + 1 * b`` is ``a + b`` exactly);
- ``2-D shift``: the series zero-padded to a multiple of ``2^(J-1)`` and viewed as rows of ``m``
  (``m >= 64``), so ``S[t + m]`` is the next row; the small levels keep ``reduce_window``.

Each is timed in alternating rounds with the estimator's own pyramid, with the pyramid alone (the
``reduce_window`` passes, no squares or sums: the share of the time the shift formulation can
change) and with the streaming floor (a jitted ``jnp.sum`` of x, one read). The report says which
variants are bit-identical and how each compares. The one known change that alters the last bits,
XLA's own reduction instead of YNNPACK's (``XLA_FLAGS=--xla_cpu_experimental_ynn_fusion_type=``),
moved 14 of 22 levels by up to 3.3e-16 relative at 1e7 and was not faster on the loaded 2-core machine
(issue 18's session of 2026-12-15), so it is not taken.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from functools import partial

import jax
import jax.numpy as jnp

from estimator.core import scales
from estimator.wavelet_variance import default_levels, wv_core
from validation.files import emit
from validation.timing import machine


def _masked_mean_square(s_next, s, t, valid_len):
    w = s_next - 2.0 * s
    return jnp.sum(jnp.where(t < valid_len, w * w, 0.0), dtype=jnp.float64) / valid_len


def _centred(x):
    x = x.astype(jnp.float64)
    return x - jnp.mean(x, dtype=jnp.float64)


@partial(jax.jit, static_argnames=("levels", "how"))
def wv_variant(x, levels: int, how: str):
    """The classic float64 WV with the pyramid's shift built ``how`` (see the module docstring)."""
    s = _centred(x)
    n = s.shape[0]
    pad_to = n
    if how == "2-D shift":
        big = 2 ** (levels - 1)
        pad_to = -(-n // big) * big  # every m = 2^(j-1) divides it
        s = jnp.pad(s, (0, pad_to - n))
    t = jax.lax.iota(jnp.int32, n)
    valid_len, out = n, []
    for j in range(1, levels + 1):
        m = 2 ** (j - 1)
        if how == "pad+slice":
            s_next = s + jnp.pad(s[m:], (0, m))
        elif how == "conv":
            kern = jnp.ones((1, 1, 2), s.dtype)
            s_next = jax.lax.conv_general_dilated(s[None, None, :], kern, (1,), [(0, m)], rhs_dilation=(m,))[0, 0]
        elif how == "2-D shift" and m >= 64:
            rows = s.reshape(pad_to // m, m)
            s_next = (rows + jnp.concatenate([rows[1:], jnp.zeros((1, m), s.dtype)])).reshape(pad_to)
        else:
            s_next = jax.lax.reduce_window(
                s, jnp.zeros((), s.dtype), jax.lax.add, (2,), (1,), [(0, m)], window_dilation=(m,)
            )
        valid_len -= m
        out.append(_masked_mean_square(s_next[:n], s[:n], t, valid_len))
        s = s_next
    return jnp.stack(out) / scales(levels) ** 2


@partial(jax.jit, static_argnames=("levels",))
def pyramid_only(x, levels: int):
    """The ``reduce_window`` passes of the estimator's pyramid alone (one element of each level kept)."""
    s = _centred(x)
    firsts = []
    for j in range(1, levels + 1):
        m = 2 ** (j - 1)
        s = jax.lax.reduce_window(s, jnp.zeros((), s.dtype), jax.lax.add, (2,), (1,), [(0, m)], window_dilation=(m,))
        firsts.append(s[0])
    return jnp.stack(firsts)


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000_000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    n, levels = args.n, default_levels(args.n)
    load0 = os.getloadavg()[0]
    x = 9.81 + 1e-4 * jax.random.normal(jax.random.key(0), (n,))  # bench_wv's stress series
    ref = wv_core(x, levels, False, jnp.float64(jnp.inf), jnp.float64)
    jsum = jax.jit(jnp.sum)
    fns = {"estimator (reduce_window)": lambda: wv_core(x, levels, False, jnp.float64(jnp.inf), jnp.float64)}
    for how in ("pad+slice", "conv", "2-D shift"):
        fns[how] = lambda how=how: wv_variant(x, levels, how)
    fns["pyramid alone (reduce_window passes)"] = lambda: pyramid_only(x, levels)
    fns["floor: jitted jnp.sum of x (one read)"] = lambda: jsum(x)
    same = {}
    for name, fn in fns.items():
        out = jax.block_until_ready(fn())
        if out.shape == ref.shape and name != "pyramid alone (reduce_window passes)":
            diff = jnp.abs(out / ref - 1.0)
            same[name] = (bool(jnp.all(out == ref)), float(jnp.max(diff)))
    times = {k: [] for k in fns}
    for _ in range(args.repeat):
        for k, fn in fns.items():
            t = time.perf_counter()
            jax.block_until_ready(fn())
            times[k].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["estimator (reduce_window)"]
    floor = med["floor: jitted jnp.sum of x (one read)"]
    lines = [
        f"# Haar WV pyramid variants (N = {n:,}, J = {levels})",
        "",
        f"Machine: {machine()}, {os.cpu_count()} CPU cores; load average {load0:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end (a shared machine: upper bounds). Medians of {args.repeat} "
        "alternating rounds after a warm-up.",
        "",
        "| variant | time [s] | / estimator | / floor | bit-identical to the estimator | max rel. difference |",
        "|---|---:|---:|---:|---|---:|",
    ]
    for k, t in med.items():
        ident, rel = same.get(k, (None, None))
        lines.append(
            f"| {k} | {t:.4g} | {t / base:.2f} | {t / floor:.1f} | "
            f"{'-' if ident is None else ('yes' if ident else 'no')} | {'-' if rel is None else f'{rel:.2e}'} |"
        )
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
