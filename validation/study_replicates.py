"""Size and power of the replicate agreement test (:mod:`estimator.replicates`).

``R`` runs of ``N`` samples each are simulated, run 0 possibly from a different model (its WN
variance or its RW gamma2 multiplied by ``factor``), the others from the base model; the pooled
model is fitted jointly (one vmapped, compiled batch of ``B`` joint fits) and the test rejects at
level ``alpha`` when the joint p-value (Bonferroni over the runs' p_r) is below it. At
``factor = 1`` the rejection rate is the size (its Monte Carlo SE is ``sqrt(alpha (1 - alpha) / B)``);
elsewhere it is the power.

    python -m validation.study_replicates [--n 262144] [--b 200] [--out results/replicates_agreement.md]

writes the size and the power curves (WN and RW factors) as a markdown table.
"""

from __future__ import annotations

import argparse
import functools
import math
import time

import jax
import jax.numpy as jnp

from estimator.layout import layout_of
from estimator.replicates import fit_replicates_nu
from estimator.wavelet_variance import default_levels, wavelet_variance
from sim.imu_models import NoiseModel, RandomWalk, WhiteNoise

BASE = {"sigma2": 1.0, "gamma2": 1e-6}
"""The base model WN+RW: sigma2 = 1, gamma2 = 1e-6 (◇^2), at 100 Hz."""
FREQ = 100.0


def _model(sigma2: float, gamma2: float) -> NoiseModel:
    return NoiseModel((WhiteNoise(sigma2), RandomWalk(gamma2)))


@functools.lru_cache(maxsize=8)
def _batch(n: int, r: int, levels: int, chunk: int):
    """One compiled batch of joint fits for (N, R, J): the odd run's factors are traced arguments,
    so every point of a power curve reuses the compilation."""
    layout = layout_of("WN+RW")
    ns = (n,) * r

    def one(k, f_wn, f_rw):
        ks = jax.random.split(k, r)
        base = _model(BASE["sigma2"], BASE["gamma2"])
        odd = _model(BASE["sigma2"] * f_wn, BASE["gamma2"] * f_rw)
        nus = tuple(wavelet_variance((odd if i == 0 else base).simulate(ks[i], n), levels=levels).nu2 for i in range(r))
        res = fit_replicates_nu(nus, jnp.float64(FREQ), layout, ns, False, 1.0, "diag")
        return res.agreement_p_value, res.run_p_value, res.u, res.p_value, res.agreement_sum_p_value

    return jax.jit(lambda ks, f_wn, f_rw: jax.lax.map(lambda k: one(k, f_wn, f_rw), ks, batch_size=chunk))


def simulate_pvalues(
    key, n: int, r: int, b: int, which: str = "WN", factor: float = 1.0, chunk: int = 8, levels: int | None = None
):
    """``(joint p, per-run p (B x R), u (B x p))`` of ``b`` joint fits of WN+RW to ``r`` runs of ``n``
    samples (J = ``levels``, default floor(log2 N) - 1), run 0 with its ``which`` ("WN" or "RW")
    amplitude times ``factor``."""
    levels = default_levels(n) if levels is None else levels
    f_wn = jnp.float64(factor if which == "WN" else 1.0)
    f_rw = jnp.float64(factor if which == "RW" else 1.0)
    return _batch(n, r, levels, chunk)(jax.random.split(key, b), f_wn, f_rw)


def ks_distance(p) -> float:
    """Kolmogorov-Smirnov distance of the p-values from U(0, 1)."""
    p = jnp.sort(jnp.asarray(p))
    m = p.shape[0]
    i = jnp.arange(1, m + 1)
    return float(jnp.maximum(jnp.max(i / m - p), jnp.max(p - (i - 1) / m)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2**18)
    ap.add_argument("--r", type=int, default=3)
    ap.add_argument("--b", type=int, default=200)
    ap.add_argument("--b-power", type=int, default=100, help="replications at each factor != 1")
    ap.add_argument("--levels", type=int, default=None, help="J of every run (default floor(log2 N) - 1)")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--wn", default="1,1.02,1.05,1.1,2", help="WN factors of run 0")
    ap.add_argument("--rw", default="1.5,2,4,8", help="RW factors of run 0")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    rows, key = [], jax.random.key(16)
    se = math.sqrt(args.alpha * (1 - args.alpha) / args.b)
    t0 = time.perf_counter()
    for which, factors in (("WN", args.wn), ("RW", args.rw)):
        for i, f in enumerate(float(v) for v in factors.split(",")):
            b = args.b if f == 1.0 else args.b_power
            p, p_r, _, p_gof, p_sum = simulate_pvalues(
                jax.random.fold_in(key, 100 * (which == "RW") + i), args.n, args.r, b, which, f, levels=args.levels
            )
            rej = float(jnp.mean(p < args.alpha))
            rej_gof = float(jnp.mean(p_gof < args.alpha))
            rej_sum = float(jnp.mean(p_sum < args.alpha))
            run0 = float(jnp.mean(p_r[:, 0] < args.alpha))
            flag = float(jnp.mean(jnp.argmin(p_r, axis=1) == 0))
            # run 0's p_r, uniform under the null; the Bonferroni joint p is not (it has mass at 1)
            ks = ks_distance(p_r[:, 0]) if f == 1.0 else float("nan")
            rows.append((which, f, b, rej, run0, flag, ks, rej_gof, rej_sum))
            print(
                f"{which} x{f:g}: reject {rej:.3f} (B = {b}, MC SE {math.sqrt(max(rej * (1 - rej), 1e-12) / b):.3f}),"
                f" run-0 p < alpha {run0:.3f}, run 0 has the smallest p {flag:.3f}" + (f", KS {ks:.3f}" if f == 1.0 else ""),
                flush=True,
            )
    elapsed = time.perf_counter() - t0
    lines = [
        "# Replicate agreement test: size and power",
        "",
        f"`python -m validation.study_replicates --n {args.n} --r {args.r} --b {args.b} --b-power {args.b_power}` "
        f"({elapsed:.0f} s on a shared CPU, an upper bound). WN+RW (sigma2 = 1, gamma2 = 1e-6 ◇^2, 100 Hz); "
        "R runs of N samples each, run 0 with its WN variance or RW gamma2 times the factor; joint fit, diag weighting; "
        "test = the joint p-value min(1, R min_r p_r) "
        f"(p_r: Satterthwaite, scales with eta >= 8) < alpha = {args.alpha}. Size MC SE = {se:.4f}; KS 1% critical value "
        f"{1.63 / math.sqrt(args.b):.3f}.",
        "",
        "| run 0 differs in | factor | B | rejection rate (Bonferroni joint p < alpha) | run 0's p < alpha "
        "| run 0 has the smallest p "
        "| KS of run 0's p_r vs U(0,1) | GOF p (all scales) < alpha | Satterthwaite p of sum Q_r < alpha |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for which, f, b, rej, run0, flag, ks, rej_gof, rej_sum in rows:
        lines.append(
            f"| {which} | {f:g} | {b} | {rej:.3f} | {run0:.3f} | {flag:.3f} | {'' if ks != ks else f'{ks:.3f}'} "
            f"| {rej_gof:.3f} | {rej_sum:.3f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        from validation.files import write_atomic

        write_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
