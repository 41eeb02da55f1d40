"""Benchmark: a joint fit of R replicates against a single fit of one of them, in one run.

R recordings of N samples (default 3 x 1e6, 100 Hz) are simulated from one model (default
WN+GM+RW). The single fit (``estimator.gmwm.fit`` of run 1) and the joint fit
(``estimator.replicates.fit_replicates`` of all R) are each timed cold (first call: tracing,
compilation and run) and warm (best of ``--repeat`` further calls), wavelet variances included;
the target is warm joint <= R x warm single (a joint fit costs at most the R single fits a user
would otherwise run).

    python -m validation.bench_replicates [--n 1000000] [--r 3] [--repeat 3] [--out results/bench_replicates.md]
"""

from __future__ import annotations

import argparse
import platform

import jax

from estimator.gmwm import fit
from estimator.replicates import fit_replicates
from sim.imu_models import NoiseModel
from validation.files import emit
from validation.timing import cold_and_warm

MODEL = ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 100.0)


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--r", type=int, default=3)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    spec, kf, freq = MODEL
    model = NoiseModel.from_continuous(spec, kf, freq)
    keys = jax.random.split(jax.random.key(0), args.r)
    xs = [jax.block_until_ready(model.simulate(k, args.n)) for k in keys]
    cold_1, warm_1, single = cold_and_warm(lambda: fit(xs[0], spec, freq), args.repeat)
    cold_r, warm_r, joint = cold_and_warm(lambda: fit_replicates(xs, spec, freq), args.repeat)
    dev = jax.devices()[0]
    ratio = warm_r / warm_1
    lines = [
        "# Joint fit of replicates: cost against a single fit",
        "",
        f"`python -m validation.bench_replicates --n {args.n} --r {args.r} --repeat {args.repeat}`. Machine: "
        f"{platform.machine()}, {dev.platform} ({dev.device_kind}), JAX {jax.__version__}; shared by other jobs when "
        "measured, so the times are upper bounds. Cold = first call in the process (compile + run); warm = best of "
        f"{args.repeat}. Model {spec} at {freq:g} Hz, simulated; wavelet variances included.",
        "",
        "| fit | N | cold [s] | warm [s] | objective | converged |",
        "|---|---:|---:|---:|---:|---:|",
        f"| single (run 1) | {args.n} | {cold_1:.2f} | {warm_1:.3f} | {float(single.objective):.2f} | "
        f"{bool(single.converged)} |",
        f"| joint ({args.r} runs) | {args.r} x {args.n} | {cold_r:.2f} | {warm_r:.3f} | {float(joint.objective):.2f} | "
        f"{bool(joint.converged)} |",
        "",
        f"Warm joint / warm single = **{ratio:.2f}** (target <= {args.r}); cold ratio {cold_r / cold_1:.2f}.",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
