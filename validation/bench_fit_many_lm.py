"""Benchmark: ``fit_many`` throughput with optimistix's Levenberg-Marquardt (the default) against the
fused one of :mod:`estimator.lm` (``lm="fused"``, ``"fused_scan"``), in one run on the same series.

    python -m validation.bench_fit_many_lm [--batch 1000] [--n 131072] [--rep-n 262144] [--rep-batch 256]
        [--lm optimistix fused fused_scan] [--repeat 2] [--out FILE]

Two cases (issue 18, aim 4): ``fit_many`` WN+GM+RW on B series of N = 2^17 (fits/s), and Monte Carlo
replications (simulate + WV + fit) at N = 2^18 (replications/s, the series simulated inside the timed
call). Each solver's answers are compared with the first one's: the largest relative difference of
the objective (full model and every sub-model) and of the fitted parameters.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import LM_SOLVERS, fit_many
from sim.imu_models import NoiseModel
from validation.files import emit
from validation.timing import cold_and_warm, machine

SPEC = "WN+GM+RW"
KF = [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4, "tau": 10.0}, {"sqrt_q": 1e-5}]
FREQ = 100.0


def _simulate(model, n, b, seed):
    keys = jax.random.split(jax.random.key(seed), b)
    return jax.vmap(lambda k: model.simulate(k, n))(keys)


def _agreement(res, ref) -> str:
    rel = lambda a, b: float(jnp.max(jnp.abs(a - b) / jnp.maximum(jnp.abs(b), 1e-300)))  # noqa: E731
    return (
        f"{rel(res.objective, ref.objective):.1e} | {rel(res.submodel_objective, ref.submodel_objective):.1e} | "
        f"{float(jnp.max(jnp.abs(res.u - ref.u))):.1e}"
    )


def _row(case, lm, cold, warm, rate, base, res, ref) -> str:
    """One table row: the case, the solver, cold and warm seconds, fits per second and its ratio to the
    first solver's, the share converged, the most steps, and the agreement with the first solver."""
    return (
        f"| {case} | {lm} | {cold:.2f} | {warm:.4f} | {rate:,.1f} | {rate / base:.2f} | "
        f"{float(jnp.mean(res.converged)):.1%} | {int(jnp.max(res.num_steps))} | {_agreement(res, ref)} |"
    )


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=1000)
    p.add_argument("--n", type=int, default=1 << 17)
    p.add_argument("--rep-n", type=int, default=1 << 18)
    p.add_argument("--rep-batch", type=int, default=256)
    p.add_argument("--lm", nargs="+", default=list(LM_SOLVERS), choices=LM_SOLVERS)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--max-steps", type=int, default=64)
    p.add_argument("--skip-replications", action="store_true")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    model = NoiseModel.from_continuous(SPEC, KF, FREQ)
    xs = jax.block_until_ready(_simulate(model, args.n, args.batch, 1))
    load0 = os.getloadavg()[0]
    rows, ref, base = [], None, None
    for lm in args.lm:
        cold, warm, res = cold_and_warm(lambda lm=lm: fit_many(xs, SPEC, FREQ, lm=lm, max_steps=args.max_steps), args.repeat)
        rate = args.batch / warm
        base = base or rate
        ref = ref or res
        rows.append(_row(f"fit_many, B = {args.batch}, N = {args.n:,}", lm, cold, warm, rate, base, res, ref))
        print(rows[-1], flush=True)
    if not args.skip_replications:
        ref, base = None, None
        root = jax.random.key(2)
        for lm in args.lm:

            def one(lm=lm):
                keys = jax.random.split(jax.random.fold_in(root, 0), args.rep_batch)
                xr = jax.vmap(lambda k: model.simulate(k, args.rep_n))(keys)
                res = fit_many(xr, SPEC, FREQ, lm=lm, max_steps=args.max_steps)
                return jax.block_until_ready((res, res.kf()))[0]

            cold, warm, res = cold_and_warm(one, args.repeat)
            rate = args.rep_batch / warm
            base = base or rate
            ref = ref or res
            case = f"replications (simulate + WV + fit), batch {args.rep_batch}, N = {args.rep_n:,}"
            rows.append(_row(case, lm, cold, warm, rate, base, res, ref))
            print(rows[-1], flush=True)
    text = "\n".join(
        [
            f"# fit_many: optimistix's Levenberg-Marquardt against the fused one ({SPEC})",
            "",
            f"Machine: {machine()}; {os.cpu_count()} CPU cores, load average {load0:.1f} before and "
            f"{os.getloadavg()[0]:.1f} after; warm = best of {args.repeat} after the first (compile) call; "
            f"max_steps {args.max_steps}. Date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
            "",
            "| case | lm | cold [s] | warm [s] | per second | ratio to the first lm | converged | max steps | "
            "max rel. diff objective | same, sub-models | max abs. diff u |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            *rows,
            "",
        ]
    )
    return emit(text, args.out)


if __name__ == "__main__":
    main()
