"""Benchmark: where a parametric bootstrap's time goes (issue 18, aim 5: B = 100, N = 1e6, WN+GM+RW, 10 s warm).

    python -m validation.bench_bootstrap_parts [--n 1000000] [--b 100] [--out results/bench_bootstrap_parts.md]

One process: a seeded WN+GM+RW series (400 Hz) is fitted, then timed (cold = first call, tracing + compile;
warm = the second call): the B simulated series and their wavelet variances
(:func:`estimator.inference.simulate_wv`), the B refits of those wavelet variances (:func:`estimator.inference.refit_wv`:
the B pilot integrals in one pass over the frequencies, then Levenberg-Marquardt on every sub-model), and the
whole :func:`estimator.bootstrap` (both, in one compiled program, plus the intervals). The parts are separate
programs, so their sum may differ a little from the whole.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp

from estimator.core import scales
from estimator.gmwm import fit
from estimator.inference import bootstrap, refit_wv, simulate_wv
from estimator.layout import layout_of
from sim.imu_models import NoiseModel
from validation.files import emit

TRUTH = ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)


def timed(fn) -> tuple[float, float]:
    t = time.perf_counter()
    jax.block_until_ready(fn())
    cold = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(fn())
    return cold, time.perf_counter() - t


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--b", type=int, default=100)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    kinds, kf, freq = TRUTH
    x = NoiseModel.from_continuous(kinds, kf, freq).simulate(jax.random.key(0), args.n)
    res = fit(x, kinds, freq)
    levels, layout = res.wv.levels, layout_of(res.kinds)
    keys = jax.random.split(jax.random.key(1), args.b)
    sim = jax.jit(lambda k: simulate_wv(res.model, k, args.n, levels, False, jnp.inf))
    nu_star = sim(keys)
    refit = jax.jit(lambda nu: refit_wv(nu, scales(levels), layout, "diag", args.n, 1.0))
    rows = [
        ("simulate + wavelet variance", *timed(lambda: sim(keys))),
        ("refit (pilot integrals + LM on every sub-model)", *timed(lambda: refit(nu_star))),
        ("bootstrap (all)", *timed(lambda: bootstrap(res, 1, args.b).kf_links)),
    ]
    lines = [
        f"# Where a bootstrap's time goes ({kinds}, B = {args.b}, N = {args.n:,})",
        "",
        f"{os.cpu_count()} CPU cores, {jax.devices()[0].platform}; load average {os.getloadavg()[0]:.1f} at the end "
        "(a shared machine: upper bounds). Cold = first call (compile included), warm = second call.",
        "",
        "| part | cold [s] | warm [s] | warm per replication [ms] |",
        "|---|---:|---:|---:|",
        *(f"| {name} | {c:.2f} | {w:.2f} | {1e3 * w / args.b:.1f} |" for name, c, w in rows),
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
