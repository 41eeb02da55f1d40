"""Monte Carlo recovery of a filtered, decimated, rounded sensor: naive vs chain-aware GMWM (issue 15,
item 4).

    python -m validation.study_chain [--grade adis16405] [--channel gyro_x] [--n 1000000] [--reps 50]
        [--jmin 4] [--seed 0] [--out results/chain_study.md]

Each replication draws one channel of the library grade through its chain exactly as ``gmwm simulate``
does (:func:`sim.chain.apply_chain`: the KF table discretised at the internal rate, the filter,
decimation, saturation and rounding to the LSB), takes its Haar wavelet variance once, and fits the
grade's own model (the truth, e.g. WN+GM) three ways from that one WV:

- ``naive``: today's model, no chain (the processes sampled at the output rate);
- ``chain``: chain-aware (:mod:`estimator.chain`, the grade's filter and decimation declared);
- ``naive --scales JMIN:J``: no chain, the first JMIN - 1 scales (the ones the filter shapes) dropped.

For every KF parameter: the mean estimate, its bias, the bias over its Monte Carlo standard error
``SE = sd / sqrt(R)``, the RMSE and the RMSE relative to the truth. A bias beyond ``3 SE`` is a
systematic error of the method, not chance. The rounding to the LSB is not in the chain-aware model
(it is a nonlinear, nearly white error of ``LSB^2 / 12`` at the output rate); its share of the
output variance is printed, since it sets a floor under the chain-aware WN's bias.

Numerical core only (JAX + the standard library); the fits of one kind share one compiled program.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from estimator.chain import ChainOperator
from estimator.gmwm import fit
from estimator.wavelet_variance import wavelet_variance
from sim.chain import apply_chain, internal_samples
from sim.imu_spec import load_spec

METHODS = ("naive", "chain", "scales")


def draw(model, chain, d: int, n: int, key) -> jax.Array:
    """One channel through its chain (noise only: the true signal is zero)."""
    x = model.simulate(key, internal_samples(chain, n, d))
    return apply_chain(chain, x, n, d)[0]


def truth_table(channel) -> list[tuple[str, str, float]]:
    """``(term label, KF name, value)`` for every KF parameter of the channel's terms."""
    out, seen = [], {}
    for kind, params in channel.terms:
        seen[kind] = seen.get(kind, 0) + 1
        label = kind if seen[kind] == 1 else f"{kind}{seen[kind]}"
        for name, value in params.items():
            out.append((label, name, float(value)))
    return out


def kf_values(res) -> list[float]:
    return [float(v) for comp in res.kf() for v in comp.values()]


def summarise(est: list[list[float]], truth: list[float]) -> list[dict]:
    rows = []
    r = len(est)
    for k, t in enumerate(truth):
        col = [e[k] for e in est if math.isfinite(e[k])]
        m = sum(col) / len(col)
        sd = math.sqrt(sum((v - m) ** 2 for v in col) / max(len(col) - 1, 1))
        se = sd / math.sqrt(len(col))
        rmse = math.sqrt(sum((v - t) ** 2 for v in col) / len(col))
        rows.append({"mean": m, "bias": m - t, "z": (m - t) / se if se > 0 else float("inf"), "rmse": rmse, "r": r})
    return rows


def run_study(grade: str, channel: str, freq: float, n: int, reps: int, jmin: int, seed: int) -> dict:
    """The Monte Carlo (see the module docstring): truth, per-method summaries and bookkeeping."""
    spec = load_spec(grade)
    ch = spec.channel(channel)
    chain = ch.chain
    if chain is None:
        raise ValueError(f"study_chain: channel {channel} of {grade} has no chain")
    d = chain.decimation(freq)
    model = ch.noise_model(chain.internal_freq)
    op = ChainOperator.from_chain(chain, freq)
    truth = truth_table(ch)
    draw_jit = jax.jit(draw, static_argnums=(1, 2, 3))
    est = {m: [] for m in METHODS}
    edge = {m: 0 for m in METHODS}
    times = {m: 0.0 for m in METHODS}
    key = jax.random.key(seed)
    t_all = time.perf_counter()
    var_out = 0.0
    levels = None
    for r in range(reps):
        y = draw_jit(model, chain, d, n, jax.random.fold_in(key, r))
        var_out += float(jnp.var(y)) / reps
        wv = wavelet_variance(y)
        levels = wv.levels
        for m in METHODS:
            t0 = time.perf_counter()
            if m == "naive":
                res = fit(wv, ch.model, freq)
            elif m == "chain":
                res = fit(wv, ch.model, freq, chain=op)
            else:
                res = fit(wv, ch.model, freq, scales=(jmin, wv.levels))
            est[m].append(kf_values(res))
            edge[m] += int(bool(jnp.any(res.at_boundary)))
            times[m] += time.perf_counter() - t0
        print(f"rep {r + 1}/{reps} ({time.perf_counter() - t_all:.0f} s)", flush=True)
    values = [t[2] for t in truth]
    return {
        "truth": truth,
        "stats": {m: summarise(est[m], values) for m in METHODS},
        "edge": edge,
        "times": times,
        "levels": levels,
        "chain": chain,
        "d": d,
        "model": ch.model,
        "lsb_share": (chain.lsb**2 / 12.0) / var_out if chain.lsb else 0.0,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grade", default="adis16405")
    ap.add_argument("--channel", default="gyro_x")
    ap.add_argument("--freq", type=float, default=100.0)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=50)
    ap.add_argument("--jmin", type=int, default=4, help="first level of the naive --scales fit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    res = run_study(args.grade, args.channel, args.freq, args.n, args.reps, args.jmin, args.seed)
    chain, d, levels, edge, times = res["chain"], res["d"], res["levels"], res["edge"], res["times"]
    truth, stats, lsb_share = res["truth"], res["stats"], res["lsb_share"]
    lines = [
        f"# Naive vs chain-aware GMWM on a filtered, decimated, rounded sensor ({args.grade} {args.channel})",
        "",
        f"`python -m validation.study_chain --grade {args.grade} --channel {args.channel} --n {args.n} "
        f"--reps {args.reps} --jmin {args.jmin} --seed {args.seed}`",
        "",
        f"R = {args.reps} replications of N = {args.n} output samples at {args.freq:g} Hz, drawn at "
        f"{chain.internal_freq:g} Hz through the grade's chain ({chain.filter} {chain.taps} taps, decimation {d}, "
        f"LSB {chain.lsb:.4g}, range {chain.range:.4g}); {levels} WV levels; model {res['model']} (the truth). "
        f"Rounding to the LSB is {lsb_share:.2%} of the output variance (not in the chain-aware model). "
        "SE = sd / sqrt(R) of the estimates; `bias/SE` beyond 3 is a systematic error. "
        f"Fits with a term at its boundary: naive {edge['naive']}, chain {edge['chain']}, scales {edge['scales']} "
        f"of {args.reps}. Fit time per replication (upper bounds, shared machine, first call compiles): "
        + ", ".join(f"{m} {times[m] / args.reps:.2f} s" for m in METHODS)
        + ".",
        "",
        "| term | KF parameter | truth | method | mean | bias | bias/SE | RMSE | RMSE/truth |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    label = {"naive": "naive", "chain": "chain-aware", "scales": f"naive --scales {args.jmin}:{levels}"}
    for k, (term, name, t) in enumerate(truth):
        for m in METHODS:
            s = stats[m][k]
            lines.append(
                f"| {term} | {name} | {t:.4g} | {label[m]} | {s['mean']:.4g} | {s['bias']:+.3g} | {s['z']:+.1f} "
                f"| {s['rmse']:.3g} | {s['rmse'] / abs(t):.2%} |"
            )
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
