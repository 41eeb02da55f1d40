"""Benchmark: the CPU time of each step of one bootstrap replication (issue 18, aim 5: B = 100,
N = 1e6, WN+GM+RW), the components' own draws against the innovations form, in one run.

    python -m validation.bench_bootstrap_sim_parts [--n 1000000] [--reps 8] [--out results/...md]

One process, the WN+GM+RW gyro of :mod:`validation.bench_bootstrap_speed` (100 Hz, GM tau = 30 s).
Each step runs over ``--reps`` series in a ``lax.map`` (one series at a time), compiled first, then
the best of three calls; per series, CPU (user+sys, ``time.process_time``: less sensitive to a
loaded machine than the wall time) and wall milliseconds:

- the threefry normals: one per sample (the innovations form) and three (the components' draws);
- the two AR(1) recurrences by blocks (:func:`estimator.bootstrap_fast.ar1_recurrence`);
- a whole series, both ways (:func:`estimator.bootstrap_fast.simulate_blocked`, the components'
  draws; :func:`estimator.bootstrap_fast.simulate_innovations`);
- the wavelet variance of a series (:func:`estimator.wavelet_variance.wv_core`, full-length and
  blocked pyramid);
- series + wavelet variance, both ways, and the Riccati recursion (once per bootstrap).
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp

from estimator.bootstrap_fast import (
    ar1_recurrence,
    innovation_gains,
    simulate_blocked,
    simulate_innovations,
    state_space,
)
from estimator.wavelet_variance import wv_core
from sim.imu_models import NoiseModel
from validation.files import emit

KF = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]


def timed(fn, *args) -> tuple[float, float]:
    """(CPU, wall) seconds of the best of three calls of ``jax.jit(fn)(*args)`` after a compile call."""
    jf = jax.jit(fn)
    jax.block_until_ready(jf(*args))
    best = (float("inf"), float("inf"))
    for _ in range(3):
        t, c = time.perf_counter(), time.process_time()
        jax.block_until_ready(jf(*args))
        best = min(best, (time.process_time() - c, time.perf_counter() - t))
    return best


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--reps", type=int, default=8)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    n, reps = args.n, args.reps
    model = NoiseModel.from_continuous("WN+GM+RW", KF, 100.0)
    levels = max(1, n.bit_length() - 2)
    space = state_space(model)
    f, beta, q, p0, r2, _ = space
    gains = jax.jit(innovation_gains, static_argnums=(4,))(f, q, p0, r2, n)
    keys = jax.random.split(jax.random.key(0), reps)
    e2 = jax.random.normal(jax.random.key(1), (reps, n))
    xs = jax.jit(lambda k: jax.lax.map(lambda kk: simulate_innovations(space, gains, kk, n), k))(keys)

    def per(fn):
        return lambda k: jax.lax.map(fn, k)

    def wv(x, blocked=None):
        return wv_core(x, levels, False, jnp.inf, jnp.float64, blocked)

    rows = [
        ("normals, 1 per sample", timed(per(lambda k: jax.random.normal(k, (n,))), keys)),
        ("normals, 3 per sample", timed(per(lambda k: jax.random.normal(k, (3, n))), keys)),
        ("two AR(1) recurrences by blocks", timed(per(lambda e: jax.vmap(ar1_recurrence)(gains[1] * e, f, beta)), e2)),
        ("series, components' draws (simulate_blocked)", timed(per(lambda k: simulate_blocked(model, k, n)), keys)),
        (
            "series, innovations form (simulate_innovations)",
            timed(per(lambda k: simulate_innovations(space, gains, k, n)), keys),
        ),
        ("wavelet variance (full-length pyramid)", timed(per(lambda x: wv(x, False)), xs)),
        ("wavelet variance (blocked pyramid)", timed(per(lambda x: wv(x, True)), xs)),
        ("series + WV, components' draws", timed(per(lambda k: wv(simulate_blocked(model, k, n))), keys)),
        ("series + WV, innovations form", timed(per(lambda k: wv(simulate_innovations(space, gains, k, n))), keys)),
    ]
    ric = timed(lambda: innovation_gains(f, q, p0, r2, n))
    lines = [
        f"# One bootstrap replication, step by step (WN+GM+RW, N = {n:,}, {reps} series per step)",
        "",
        f"{os.cpu_count()} CPU cores; load average {os.getloadavg()[0]:.1f} at the end (a shared machine: upper "
        "bounds). Per series, best of three calls after compiling.",
        "",
        "| step | CPU per series [ms] | wall per series [ms] |",
        "|---|---:|---:|",
        *(f"| {name} | {1e3 * c / reps:.1f} | {1e3 * w / reps:.1f} |" for name, (c, w) in rows),
        f"| Riccati recursion (once per bootstrap, not per series) | {1e3 * ric[0]:.1f} | {1e3 * ric[1]:.1f} |",
        "",
        f"Command: `python -m validation.bench_bootstrap_sim_parts --n {n} --reps {reps}`",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
