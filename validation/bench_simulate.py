"""Benchmark: simulating a 5-component IMU noise model (WN+QN+GM+RW+DR) for N samples.

Compares, in one run on one machine, the jitted JAX simulator against the floor (drawing N
normal variates with jax.random alone, and drawing the 4N variates the model needs) and against
a plain numpy implementation with the usual Python loop for the Gauss-Markov recursion.

    python -m validation.bench_simulate [--n 10000000] [--out results/bench_simulate.md]
"""

from __future__ import annotations

import argparse
import platform
import time

import jax

from sim.imu_models import Drift, GaussMarkov, NoiseModel, QuantizationNoise, RandomWalk, WhiteNoise
from validation.files import emit
from validation.timing import best_warm_time


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000_000)
    p.add_argument("--numpy-loop", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    n = args.n
    params = dict(sigma2=1.0, q2=0.01, phi=0.999, gm_sigma2=1e-3, gamma2=1e-6, mu=1e-7)
    model = NoiseModel(
        (
            WhiteNoise(params["sigma2"]),
            QuantizationNoise(params["q2"]),
            GaussMarkov(params["phi"], params["gm_sigma2"]),
            RandomWalk(params["gamma2"]),
            Drift(params["mu"]),
        )
    )
    key = jax.random.key(0)
    sim = jax.jit(lambda m, k: m.simulate(k, n))
    normal = jax.jit(lambda k: jax.random.normal(k, (n,)))
    draws = jax.jit(lambda k: (jax.random.normal(k, (3, n)), jax.random.uniform(k, (n + 1,))))
    t_sim = best_warm_time(lambda: sim(model, key))
    t_floor = best_warm_time(lambda: normal(key))
    t_draws = best_warm_time(lambda: draws(key))
    rows = [
        ("jax.random.normal, N variates (floor)", t_floor),
        ("jax.random, the 3N normal + N uniform variates the model needs", t_draws),
        ("sim.imu_models NoiseModel.simulate (jit, warm)", t_sim),
    ]
    if args.numpy_loop:
        from baselines.numpy_impl import simulate_model

        t = time.perf_counter()
        simulate_model(0, n, **params)
        rows.append(("plain numpy + Python loop for GM", time.perf_counter() - t))
    lines = [
        f"# Simulation benchmark: WN+QN+GM+RW+DR, N = {n:,}",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {jax.devices()[0].device_kind}, "
        f"JAX {jax.__version__}, float64. Best of 5 warm runs (numpy: one run).",
        "",
        "| implementation | time [s] | ratio to floor | ratio to simulate |",
        "|---|---:|---:|---:|",
    ]
    for name, t in rows:
        lines.append(f"| {name} | {t:.3f} | {t / t_floor:.2f} | {t / t_sim:.2f} |")
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
