"""Benchmark: Monte Carlo replications per second, simulate + wavelet variance + GMWM fit of
WN+GM+RW at N = 2^18, the study harness's inner loop, on every device JAX sees (sharded over
them when there are several).

    python -m validation.bench_replications [--n 262144] [--batch 32] [--batches 2] [--out FILE]

Times the first batch (compile + run) apart from the warm batches that follow.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import fit_many
from validation.distributed import replication_mesh, shard_rows
from validation.files import emit
from validation.study import load_study, simulate_batch


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1 << 18)
    p.add_argument("--batch", type=int, default=32, help="replications per vmapped batch")
    p.add_argument("--batches", type=int, default=2, help="warm batches timed after the first")
    p.add_argument("--freq", type=float, default=100.0)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    study = load_study("quick")  # its WN+GM+RW truth
    model = study.noise_model(args.freq)
    mesh = replication_mesh() if jax.device_count() > 1 else None
    batch = args.batch if mesh is None else -(-args.batch // mesh.size) * mesh.size
    root = jax.random.key(0)

    def one(b: int):
        keys = jax.vmap(lambda r: jax.random.fold_in(root, r))(jnp.arange(b * batch, (b + 1) * batch))
        xs = simulate_batch(model, keys, args.n, jnp.zeros(1))
        if mesh is not None:
            xs = shard_rows(xs, mesh)
        res = fit_many(xs, study.model, args.freq)
        return jax.block_until_ready((res.objective, res.kf()))

    load_before = os.getloadavg()[0]
    t = time.perf_counter()
    first = one(0)
    t_first = time.perf_counter() - t
    t = time.perf_counter()
    for b in range(1, args.batches + 1):
        out = one(b)
    t_warm = (time.perf_counter() - t) / args.batches
    conv = float(jnp.mean(jnp.isfinite(out[0]))) if args.batches else float(jnp.mean(jnp.isfinite(first[0])))
    dev = jax.devices()[0]
    lines = [
        f"# Replications per second: simulate + WV + GMWM fit of {study.model}, N = {args.n:,}",
        "",
        f"Machine: {platform.processor() or platform.machine()}; {jax.device_count()} x {dev.device_kind} "
        f"({dev.platform}); {os.cpu_count()} CPU cores, load average {load_before:.1f} before and "
        f"{os.getloadavg()[0]:.1f} after (other jobs share the machine when it exceeds the core count); "
        f"JAX {jax.__version__}; float64; batch {batch} replications"
        + (f" sharded over {mesh.size} devices" if mesh is not None else "")
        + ".",
        "",
        "| what | time [s] | replications/s |",
        "|---|---:|---:|",
        f"| first batch (compile + run) | {t_first:.2f} | {batch / t_first:.2f} |",
        f"| warm batch (mean of {args.batches}) | {t_warm:.3f} | {batch / t_warm:.2f} |",
        "",
        f"Finite objectives in the last batch: {conv:.0%}.",
    ]
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
