"""Benchmark: parametric-bootstrap intervals of a GMWM fit, B replications at N samples.

The B series are simulated from the fitted model, turned into wavelet variances and refitted
(pilot weighting, grid + NNLS starts, every sub-model, Levenberg-Marquardt) as one compiled,
vmapped computation. "cold" is the first call in the process (tracing + compilation + run),
"warm" the best of the following calls. The R package ``gmwm`` needs about 130 s for its
bootstrap summary at N = 1e6 on a 2-core machine of this kind.

    python -m validation.bench_bootstrap [--n 1000000] [--b 100] [--models WN+GM+RW,WN+QN+GM+RW] [--out FILE]

On a GPU machine the same command runs on the GPU (JAX picks the accelerator).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import fit
from estimator.inference import asymptotic_intervals, bootstrap
from sim.imu_models import NoiseModel
from validation.files import emit
from validation.timing import best_warm_time

CASES = {
    # a MEMS gyro at 100 Hz: white noise, bias instability as a GM, rate random walk
    "WN+GM+RW": ([{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}], 100.0),
    # the same with quantization noise (the real ADIS16405 recording's structure)
    "WN+QN+GM+RW": ([{"sqrt_q": 1e-3}, {"Q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}], 100.0),
}


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--b", type=int, default=100)
    p.add_argument("--models", default="WN+GM+RW,WN+QN+GM+RW", help=f"comma-separated, from {list(CASES)}")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    dev = jax.devices()[0]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        f"# Parametric-bootstrap benchmark (B = {args.b}, N = {args.n})",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, {dev.platform} ({dev.device_kind}), "
        f"JAX {jax.__version__}; load average at start {load:.1f}. Cold = first call in the process (compile + run); "
        f"warm = best of {args.repeat}. The R package gmwm: about 130 s at N = 1e6.",
        "",
        "| model | N | B | fit warm [s] | asymptotic CI warm [s] | bootstrap cold [s] | bootstrap warm [s] | "
        "per replication [ms] | vs R 130 s | converged | bootstrap GOF p |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for spec in args.models.split(","):
        kf, freq = CASES[spec]
        x = NoiseModel.from_continuous(spec, kf, freq).simulate(jax.random.key(0), args.n)
        res = fit(x, spec, freq)
        t_fit = best_warm_time(lambda x=x, spec=spec, freq=freq: fit(x, spec, freq).objective, args.repeat)
        t_ci = best_warm_time(lambda res=res: asymptotic_intervals(res).kf_low, args.repeat)
        t = time.perf_counter()
        boot = bootstrap(res, 1, args.b)
        jax.block_until_ready(boot.kf_links)
        cold = time.perf_counter() - t
        warm = best_warm_time(lambda res=res: bootstrap(res, 1, args.b).kf_links, args.repeat)
        lines.append(
            f"| {spec} | {args.n} | {args.b} | {t_fit:.3f} | {t_ci:.3f} | {cold:.1f} | {warm:.1f} | "
            f"{1e3 * warm / args.b:.0f} | {130.0 / warm:.1f}x faster | {float(jnp.mean(boot.converged)):.0%} | "
            f"{float(boot.p_value):.3f} |"
        )
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
