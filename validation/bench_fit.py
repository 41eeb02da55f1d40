"""Benchmark: GMWM fits, cold (with compilation) and warm, single and vmapped, in one run.

- WN+GM+RW on N = 2^20 (the wavelet variance and its covariance included);
- WN+QN+GM+GM+RW+DR on N = 1e7;
- a vmapped batch of B fits of WN+GM+RW on N = 2^17 (``fit_many``) against the same fits one
  by one in a Python loop (what a user would otherwise write), as fits per second.

Compile time is reported apart from run time: "cold" is the first call in a fresh process
(tracing + XLA compilation + run), "warm" the best of the following calls.

    python -m validation.bench_fit [--batch 1000] [--loop 20] [--out results/bench_fit.md]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import fit, fit_many
from sim.imu_models import NoiseModel
from validation.files import emit
from validation.timing import cold_and_warm, machine

WN_GM_RW = ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)
SIX = (
    "WN+QN+GM+GM+RW+DR",
    [
        {"sqrt_q": 1e-4},
        {"Q": 1e-3},
        {"sqrt_q": 1.4e-2, "tau": 0.05},
        {"sqrt_q": 7.7e-4, "tau": 5.0},
        {"sqrt_q": 3.5e-4},
        {"omega": 1e-6},
    ],
    1000.0,
)


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=1000)
    p.add_argument("--loop", type=int, default=20, help="fits in the one-by-one Python loop baseline")
    p.add_argument("--n-six", type=int, default=10_000_000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    lines = [
        "# GMWM fit benchmark",
        "",
        f"Machine: {machine()}. Cold = first call in the process (compile + run); warm = best of {args.repeat}.",
        "",
        "| case | N | cold [s] | warm [s] | fits/s | objective | converged |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    key = jax.random.key(0)
    for (spec, kf, freq), n in ((WN_GM_RW, 2**20), (SIX, args.n_six)):
        x = NoiseModel.from_continuous(spec, kf, freq).simulate(key, n)
        cold, warm, res = cold_and_warm(lambda x=x, spec=spec, freq=freq: fit(x, spec, freq), args.repeat)
        lines.append(
            f"| fit {spec} | {n} | {cold:.2f} | {warm:.3f} | {1 / warm:.1f} | {float(res.objective):.3f} | "
            f"{bool(res.converged)} |"
        )
    spec, kf, freq = WN_GM_RW
    model = NoiseModel.from_continuous(spec, kf, freq)
    n = 2**17
    keys = jax.random.split(key, args.batch)
    xs = jax.jit(jax.vmap(lambda k: model.simulate(k, n)))(keys)
    cold, warm, res = cold_and_warm(lambda: fit_many(xs, spec, freq), args.repeat)
    rate = args.batch / warm
    lines.append(
        f"| fit_many {spec}, B = {args.batch} | {n} | {cold:.2f} | {warm:.3f} | {rate:.1f} | "
        f"mean {float(jnp.mean(res.objective)):.3f} | {float(jnp.mean(res.converged)):.1%} |"
    )
    loop = min(args.loop, args.batch)
    fit(xs[0], spec, freq)
    t = time.perf_counter()
    for i in range(loop):
        jax.block_until_ready(fit(xs[i], spec, freq).objective)
    per = (time.perf_counter() - t) / loop
    lines.append(f"| Python loop of fit {spec} ({loop} fits, warm) | {n} | | {per:.3f} per fit | {1 / per:.1f} | | |")
    lines += ["", f"Batch against loop: {rate * per:.1f}x the fits per second."]
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
