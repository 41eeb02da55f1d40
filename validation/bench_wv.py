"""Benchmark: Haar wavelet variance, classic and robust, against plain numpy prefix sums and
AllanTools' overlapping Allan deviation at octave scales, in one run on one machine.

Also reports accuracy on the stress series of the issue (an accelerometer at 9.81 m/s^2 with
1e-4 m/s^2 noise, N = 1e7): the raw float64 prefix sum against the float64 pyramid, and the
float32 pyramid against the float64 one.

    python -m validation.bench_wv [--sizes 1000000 10000000] [--out results/bench_wv.md]

The source of truth for issue 18's aim 3 (5x AllanTools, 2x of one read, at 1e7) is
``validation.bench_wv_blocked`` (results/bench_wv_w5.md): it times only those rows, in wall and CPU time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp

from estimator import default_levels, wavelet_variance
from estimator.wavelet_variance import BLOCKED_MIN_N, wv_core
from validation.files import emit
from validation.timing import best_warm_time, machine

FULL = "ours, full-length pyramid (the estimator before estimator.wv_blocked)"


def _timed(fn) -> float:
    t = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t


def interleaved(fns: dict, repeat: int) -> dict:
    """Median wall time of each of ``fns`` over ``repeat`` rounds, the functions alternating within
    each round (after one warm-up call each), so that a shared machine's load falls on all alike."""
    for fn in fns.values():
        jax.block_until_ready(fn())
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            times[k].append(_timed(fn))
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[1_000_000, 10_000_000])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--baselines", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    import os

    load0 = os.getloadavg()[0]
    lines = [
        "# Wavelet variance benchmark",
        "",
        f"Machine: {machine()}, {os.cpu_count()} CPU cores. Wall times: medians of {args.repeat} rounds after a "
        "warm-up, the implementations alternating within each round; J = floor(log2 N) - 1 levels everywhere.",
        "",
        "| N | implementation | time [s] | ratio to classic (ours) |",
        "|---:|---|---:|---:|",
    ]
    acc_lines, summary = [], []
    jsum = jax.jit(lambda v: jnp.sum(v))
    jcumsum = jax.jit(lambda v: jnp.cumsum(v))
    for n in args.sizes:
        x = 9.81 + 1e-4 * jax.random.normal(jax.random.key(0), (n,))
        x.block_until_ready()
        xh = jax.device_get(x)  # a numpy array (numpy stays in baselines/)
        levels = default_levels(n)
        fns = {
            "ours, classic float64": lambda x=x: wavelet_variance(x).nu2,
            "ours, classic float32 path": lambda x=x: wavelet_variance(x, dtype=jnp.float32).nu2,
            "ours, full-length pyramid (the estimator before estimator.wv_blocked)": lambda x=x, j=levels: wv_core(
                x, j, False, jnp.inf, jnp.float64, blocked=False
            ),
        }
        if args.baselines:
            from baselines.numpy_impl import haar_wv_prefix_list, oadev_octaves, stream_sum

            fns["AllanTools oadev at the same octave scales"] = lambda xh=xh, j=levels: oadev_octaves(xh, j)
            fns["floor: numpy sum of x (one streaming read)"] = lambda xh=xh: stream_sum(xh)
        fns["floor: jitted jnp.sum of x (one read)"] = lambda x=x: jsum(x)
        fns["floor: jitted jnp.cumsum of x (one read, one write)"] = lambda x=x: jcumsum(x)
        med = interleaved(fns, args.repeat)
        rows = list(med.items())
        rows.insert(
            3, ("ours, robust (biweight, eff 0.6)", best_warm_time(lambda x=x: wavelet_variance(x, robust=True).nu2, 1))
        )
        rows.insert(4, ("ours, classic + full covariance", best_warm_time(lambda x=x: wavelet_variance(x, cov=True).cov, 1)))
        if args.baselines:
            t = time.perf_counter()
            haar_wv_prefix_list(xh, levels)
            rows.append(("plain numpy prefix sum (centred), one run", time.perf_counter() - t))
        t_cls = med["ours, classic float64"]
        floor = min(v for k, v in med.items() if k.startswith("floor:") and "cumsum" not in k)
        line = f"- N = {n:,}: ours (classic float64) {t_cls:.4g} s; "
        if args.baselines:
            t_at = med["AllanTools oadev at the same octave scales"]
            line += f"AllanTools {t_at:.4g} s, i.e. ours is {t_at / t_cls:.2f}x faster (aim 5x); "
        line += (
            f"the streaming floor (the faster single read of x, {floor * 1e3:.1f} ms = {8 * n / floor / 1e9:.1f} GB/s) "
            f"is {t_cls / floor:.1f}x below ours (aim: within 2x). "
            + (
                f"Ours (N >= {BLOCKED_MIN_N:,}: estimator.wv_blocked) makes about 6 passes over main memory, the "
                f"{levels} levels running in cache-sized blocks; the full-length pyramid (row above, "
                f"{med[FULL] / t_cls:.2f}x ours) about {6 * levels}."
                if n >= BLOCKED_MIN_N
                else f"Ours makes about {6 * levels} passes over arrays of N float64 ({levels} levels)."
            )
        )
        summary.append(line)
        if args.baselines and n == max(args.sizes):
            ref = [float(v) for v in wavelet_variance(x).nu2]
            raw = haar_wv_prefix_list(xh, levels, centre=False)
            f32 = [float(v) for v in wavelet_variance(x, dtype=jnp.float32).nu2]
            err_raw = [abs(r / e - 1) for r, e in zip(raw, ref, strict=True)]
            err_f32 = [abs(r / e - 1) for r, e in zip(f32, ref, strict=True)]
            full = wv_core(x, levels, False, jnp.inf, jnp.float64, blocked=False)
            err_blk = [abs(float(r) / float(e) - 1) for r, e in zip(wavelet_variance(x).nu2, full, strict=True)]
            walk = jnp.cumsum(jax.random.normal(jax.random.key(1), (n,)))
            walk_full = wv_core(walk, levels, False, jnp.inf, jnp.float64, blocked=False)
            err_walk = jnp.abs(wavelet_variance(walk).nu2 / walk_full - 1)
            acc_lines += [
                f"## Accuracy on the stress series (N = {n:,}: 9.81 + 1e-4 N(0,1))",
                "",
                "| level | raw float64 prefix sum, rel. error | float32 pyramid, rel. error | "
                "ours against the full-length pyramid | same, unit-step random walk |",
                "|---:|---:|---:|---:|---:|",
            ]
            for j in range(min(levels, 8)):
                acc_lines.append(
                    f"| {j + 1} | {err_raw[j]:.2e} | {err_f32[j]:.2e} | {err_blk[j]:.2e} | {float(err_walk[j]):.2e} |"
                )
            acc_lines.append(
                f"| max over all {levels} | {max(err_raw):.2e} | {max(err_f32):.2e} | {max(err_blk):.2e} | "
                f"{float(jnp.max(err_walk)):.2e} |"
            )
            acc_lines.append("")
            acc_lines.append(
                "(reference: the float64 pyramid, exact to 1e-12 on the dyadic version of this "
                "series in tests/estimator/test_wavelet_variance.py)"
            )
        for name, t in rows:
            lines.append(f"| {n:,} | {name} | {t:.4g} | {t / t_cls:.2f} |")
            print(lines[-1], flush=True)  # a run cut short by a time limit keeps its rows
    load = os.getloadavg()[0]
    lines += ["", f"Load average {load0:.1f} at the start, {load:.1f} at the end (shared machine: upper bounds).", ""]
    return emit("\n".join(lines + summary + [""] + acc_lines) + "\n", args.out)


if __name__ == "__main__":
    main()
