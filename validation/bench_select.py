"""Benchmark: ``select`` with the 63 default candidates, where its time goes.

    python -m validation.bench_select [--n 1000000] [--max-gm 3] [--repeat 2] [--out results/bench_select.md]

A seeded WN+GM+RW gyro (100 Hz) of N samples. Timed in this process (cold = first call:
tracing + compile + run; warm = best of ``--repeat`` further calls): the wavelet variance, the
GMWM fit of the union of the candidates (``WN+QN+RW+DR`` and ``--max-gm`` GM terms: the core
that fits every sub-model, in order of size, by Levenberg-Marquardt), and ``select`` itself
(the same core, then every candidate's criterion). Aim (issue 18): ``select`` at most 10 s warm
at N = 1e6 on the CPU. The same ``select`` against a previous tree, in one run:
``python -m validation.bench_against_tree --cases select``.
"""

from __future__ import annotations

import argparse
import os
import platform

import jax
import jax.numpy as jnp

from estimator.gmwm import fit, fit_core
from estimator.layout import layout_of
from estimator.selection import candidates_core, default_candidates, equivalent_masks, select, union_of
from estimator.wavelet_variance import wavelet_variance
from sim.imu_models import PROCESSES, NoiseModel
from validation.files import emit
from validation.timing import cold_and_warm

TRUTH = ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}], 100.0)


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--max-gm", type=int, default=3)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    kinds, kf, freq = TRUTH
    x = NoiseModel.from_continuous(kinds, kf, freq).simulate(jax.random.key(18), args.n)
    cands = default_candidates(args.max_gm)
    union = "+".join(union_of(cands))
    rows = []
    wv_c, wv_w, wv = cold_and_warm(lambda: wavelet_variance(x), args.repeat)
    rows.append(("wavelet variance", wv_c, wv_w, ""))
    f_c, f_w, res = cold_and_warm(lambda: fit(wv, union, freq), args.repeat)
    rows.append(
        (
            f"fit of the union {union} (all {len(res.submodel_objective)} sub-models)",
            f_c,
            f_w,
            f"LM steps of the full model {int(res.num_steps)}, converged {bool(res.converged)}",
        )
    )
    # select's second stage (its progress bar's "criteria of 63 candidates"): every candidate's covariance of
    # nu_hat (Gaussian part, QN's cumulant, the DR's trend term) in one pass, its p-value, optimism and intervals
    layout = layout_of(union_of(cands))
    eq = equivalent_masks(union_of(cands), cands)
    counts = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
    core, whiten, _ = fit_core(wv.nu2, wv.scales, layout, "diag", 4, 64, 1e-8, wv.n, wv.eff)
    args_c = (core.u, core.objective, wv.nu2, wv.scales, whiten, jnp.asarray(freq), layout, eq, counts, wv.n, wv.eff, 0.95)
    c_c, c_w, _ = cold_and_warm(lambda: candidates_core(*args_c), args.repeat)
    rows.append((f"criteria of the {len(cands)} candidates (select's second stage)", c_c, c_w, ""))
    s_c, s_w, sel = cold_and_warm(lambda: select(x, freq), args.repeat)
    rows.append((f"select, {len(cands)} candidates (WV included)", s_c, s_w, f"chosen {sel.best}"))
    dev = jax.devices()[0]
    lines = [
        f"# `select` with the default candidates (N = {args.n:,})",
        "",
        f"Truth {kinds} at {freq:g} Hz; {len(cands)} candidates (max GM {args.max_gm}). Machine: {platform.machine()}, "
        f"{os.cpu_count()} CPU cores, {dev.platform} ({dev.device_kind}), JAX {jax.__version__}; load average "
        f"{os.getloadavg()[0]:.1f} at the end (a shared machine: upper bounds). Cold = first call in the process; "
        f"warm = best of {args.repeat}. Aim: select at most 10 s warm at N = 1e6 on the CPU.",
        "",
        "| stage | cold [s] | warm [s] | note |",
        "|---|---:|---:|---|",
    ]
    lines += [f"| {name} | {c:.2f} | {w:.2f} | {note} |" for name, c, w, note in rows]
    lines.append("")
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
