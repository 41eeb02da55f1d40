"""Benchmark: Haar wavelet variance, classic and robust, against plain numpy prefix sums and
AllanTools' overlapping Allan deviation at octave scales, in one run on one machine.

Also reports accuracy on the stress series of the issue (an accelerometer at 9.81 m/s^2 with
1e-4 m/s^2 noise, N = 1e7): the raw float64 prefix sum against the float64 pyramid, and the
float32 pyramid against the float64 one.

    python -m validation.bench_wv [--sizes 1000000 10000000] [--out results/bench_wv.md]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from estimator import default_levels, wavelet_variance
from validation.files import emit
from validation.timing import best_warm_time, machine


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[1_000_000, 10_000_000])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--baselines", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    lines = [
        "# Wavelet variance benchmark",
        "",
        f"Machine: {machine()}. Warm times, best of {args.repeat}; J = floor(log2 N) - 1 levels everywhere.",
        "",
        "| N | implementation | time [s] | ratio to classic (ours) |",
        "|---:|---|---:|---:|",
    ]
    acc_lines = []
    for n in args.sizes:
        x = 9.81 + 1e-4 * jax.random.normal(jax.random.key(0), (n,))
        x.block_until_ready()
        levels = default_levels(n)
        rows = []
        t_cls = best_warm_time(lambda x=x: wavelet_variance(x).nu2, args.repeat)
        rows.append(("ours, classic float64", t_cls))
        rows.append(
            (
                "ours, classic float32 path",
                best_warm_time(lambda x=x: wavelet_variance(x, dtype=jnp.float32).nu2, args.repeat),
            )
        )
        rows.append(
            ("ours, robust (biweight, eff 0.6)", best_warm_time(lambda x=x: wavelet_variance(x, robust=True).nu2, 1))
        )
        rows.append(("ours, classic + full covariance", best_warm_time(lambda x=x: wavelet_variance(x, cov=True).cov, 1)))
        if args.baselines:
            from baselines.numpy_impl import haar_wv_prefix_list, oadev_octaves

            xh = jax.device_get(x)
            t = time.perf_counter()
            haar_wv_prefix_list(xh, levels)
            rows.append(("plain numpy prefix sum (centred)", time.perf_counter() - t))
            t = time.perf_counter()
            oadev_octaves(xh, levels)
            rows.append(("AllanTools oadev at the same octave scales", time.perf_counter() - t))
            if n == max(args.sizes):
                ref = [float(v) for v in wavelet_variance(x).nu2]
                raw = haar_wv_prefix_list(xh, levels, centre=False)
                f32 = [float(v) for v in wavelet_variance(x, dtype=jnp.float32).nu2]
                err_raw = [abs(r / e - 1) for r, e in zip(raw, ref, strict=True)]
                err_f32 = [abs(r / e - 1) for r, e in zip(f32, ref, strict=True)]
                acc_lines += [
                    f"## Accuracy on the stress series (N = {n:,}: 9.81 + 1e-4 N(0,1))",
                    "",
                    "| level | raw float64 prefix sum, rel. error | float32 pyramid, rel. error |",
                    "|---:|---:|---:|",
                ]
                for j in range(min(levels, 8)):
                    acc_lines.append(f"| {j + 1} | {err_raw[j]:.2e} | {err_f32[j]:.2e} |")
                acc_lines.append(f"| max over all {levels} | {max(err_raw):.2e} | {max(err_f32):.2e} |")
                acc_lines.append("")
                acc_lines.append(
                    "(reference: the float64 pyramid, exact to 1e-12 on the dyadic version of this "
                    "series in tests/estimator/test_wavelet_variance.py)"
                )
        for name, t in rows:
            lines.append(f"| {n:,} | {name} | {t:.4g} | {t / t_cls:.2f} |")
            print(lines[-1], flush=True)  # a run cut short by a time limit keeps its rows
    return emit("\n".join(lines + [""] + acc_lines) + "\n", args.out)


if __name__ == "__main__":
    main()
