"""Benchmark: where the time of a vmapped batch of GMWM fits goes, stage by stage.

A batch of B replications of WN+GM+RW at N samples (the ``quick`` study's truth) is timed warm
through each stage of ``fit_many`` on its own: simulation, the wavelet variance (with its
intervals), the pilot covariance, the grid starts, and the whole estimator core with
Levenberg-Marquardt capped at 0, 8 and 64 steps (so the cost of one step shows). The ratio column
is each stage's share of the full ``fit_many`` time, measured in the same run.

    python -m validation.bench_fit_parts [--batch 1000] [--n 131072] [--out FILE]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

from estimator.gmwm import fit_core, fit_many, pilot_covariance, whitening
from estimator.layout import layout_of
from estimator.starts import grid_starts
from estimator.wavelet_variance import assemble_wv, default_levels
from validation.files import emit
from validation.study import load_study, simulate_batch
from validation.timing import best_warm_time, machine


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=200)
    p.add_argument("--n", type=int, default=1 << 17)
    p.add_argument("--freq", type=float, default=100.0)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    study = load_study("quick")
    model, spec = study.noise_model(args.freq), study.model
    layout = layout_of(spec)
    n, levels = args.n, default_levels(args.n)
    keys = jax.vmap(lambda r: jax.random.fold_in(jax.random.key(0), r))(jnp.arange(args.batch))
    sim = jax.jit(lambda k: simulate_batch(model, k, n, jnp.zeros(1)))
    xs = jax.block_until_ready(sim(keys))
    wv_batch = jax.jit(jax.vmap(lambda x: assemble_wv(x, levels, False, jnp.inf, 1.0, False, jnp.float64)))
    wvs = jax.block_until_ready(wv_batch(xs))
    tau = wvs.scales[0]
    cov_batch = jax.jit(jax.vmap(lambda nu: pilot_covariance(layout, nu, tau, n, 1.0)))
    covs = jax.block_until_ready(cov_batch(wvs.nu2))
    whitens = jax.jit(jax.vmap(lambda c: whitening(c, "diag")))(covs)
    starts = jax.jit(jax.vmap(lambda nu, w: grid_starts(layout, nu, w, tau, 4)))

    def core(steps):
        return jax.jit(jax.vmap(lambda nu: fit_core(nu, tau, layout, "diag", 4, steps, 1e-8, n, 1.0)[0].objective))

    core0, core8, core64 = core(0), core(8), core(64)
    stages = [
        ("simulate the series", lambda: sim(keys)),
        ("wavelet variance + intervals", lambda: wv_batch(xs).nu2),
        ("pilot covariance (model spectrum)", lambda: cov_batch(wvs.nu2)),
        ("grid starts", lambda: starts(wvs.nu2, whitens)[0]),
        ("estimator core, LM max 0 steps", lambda: core0(wvs.nu2)),
        ("estimator core, LM max 8 steps", lambda: core8(wvs.nu2)),
        ("estimator core, LM max 64 steps (default)", lambda: core64(wvs.nu2)),
        ("fit_many (WV + core + KF table)", lambda: fit_many(xs, spec, args.freq).objective),
    ]
    times = [(name, best_warm_time(fn, args.repeat)) for name, fn in stages]
    full = times[-1][1]
    lines = [
        f"# Where a batch of fits spends its time: {spec}, B = {args.batch}, N = {n:,}",
        "",
        f"Machine: {machine()}; warm, best of {args.repeat}.",
        "",
        "| stage | time [s] | fits/s | share of fit_many |",
        "|---|---:|---:|---:|",
    ]
    for name, t in times:
        lines.append(f"| {name} | {t:.4g} | {args.batch / t:.4g} | {t / full:.2f} |")
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
