"""Recovery from replicates: the joint fit of R runs against each single run and one long recording.

``B`` Monte Carlo sets of ``R`` independent runs of ``N`` samples each are simulated from one model
(default WN+GM+RW at 100 Hz, the model of :mod:`validation.bench_replicates`), together with one
independent long recording of ``R N`` samples (the same total length, one power-cycle-free run).
Each set is fitted four ways: every run alone (:func:`estimator.gmwm.fit_many`), the ``R`` runs
jointly (:func:`estimator.replicates.fit_replicates_nu`), and the long recording alone. For each
KF parameter ``k`` (true ``k_0``) the table gives the relative bias ``mean(k_hat / k_0 - 1)`` with
its Monte Carlo SE ``sd / sqrt(B)``, and the relative RMSE ``sqrt(mean((k_hat / k_0 - 1)^2))``
with its SE by the delta method, ``SE(MSE) / (2 RMSE)``, ``SE(MSE) = sd((k_hat / k_0 - 1)^2) /
sqrt(B)``. "best single" is the single run with the smallest RMSE for that parameter (all runs
have one law, so this is the luckiest of R equivalent columns: a conservative comparison).

Expected: the joint fit is unbiased within MC error and its RMSE about ``1 / sqrt(R)`` of a single
run's for the parameters set by the small scales (WN); for the RW and a long GM the long recording
reaches scales ``R`` times larger than any replicate, so it can beat the joint fit there.

    python -m validation.study_replicates_rmse [--n 65536] [--r 3] [--b 200] [--out results/replicates_study.md]
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import fit_many
from estimator.inference import link_names, links
from estimator.layout import layout_of
from estimator.replicates import fit_replicates_nu
from estimator.wavelet_variance import default_levels, wavelet_variance
from sim.imu_models import NoiseModel
from validation.files import emit

MODEL = ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 100.0)
"""The model of :mod:`validation.bench_replicates`: sqrt_q in ◇/√s (WN), ◇/√s with tau = 2 s (GM),
◇/s/√s (RW), at 100 Hz."""
MODELS = {"WN+GM+RW": MODEL, "WN+RW": ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 100.0)}
"""``--model``: the default, or WN+RW (sqrt_q 1e-3 ◇/√s and 1e-4 ◇/s/√s: WN and RW cross near 17 s,
so the RW is set by the scales a replicate of 2^14 samples reaches; quick to compile)."""


def _kf(layout, u, freq):
    return jnp.exp(links(layout, u, freq)[1])


def simulate_and_fit(key, model: NoiseModel, spec: str, freq: float, n: int, r: int, b: int):
    """``(single (B, R, k), joint (B, k), long (B, k), converged (B, R + 2))``: the KF estimates."""
    layout = layout_of(spec)
    levels = default_levels(n)

    def one(k):
        ks = jax.random.split(k, r + 1)
        xs = jnp.stack([model.simulate(ks[i], n) for i in range(r)])
        nus = tuple(wavelet_variance(xs[i], levels=levels).nu2 for i in range(r))
        joint = fit_replicates_nu(nus, jnp.float64(freq), layout, (n,) * r, False, 1.0, "diag")
        return xs, joint.u, joint.converged, model.simulate(ks[r], r * n)

    xs, u_joint, c_joint, longs = jax.lax.map(one, jax.random.split(key, b), batch_size=2)
    single = fit_many(xs.reshape(b * r, n), spec, freq)
    long = fit_many(longs, spec, freq)
    kf_single = jax.vmap(lambda u: _kf(layout, u, freq))(single.u).reshape(b, r, -1)
    kf_joint = jax.vmap(lambda u: _kf(layout, u, freq))(u_joint)
    kf_long = jax.vmap(lambda u: _kf(layout, u, freq))(long.u)
    conv = jnp.concatenate([single.converged.reshape(b, r), c_joint[:, None], long.converged[:, None]], axis=1)
    return kf_single, kf_joint, kf_long, conv


def bias_rmse(est, truth):
    """``(bias, SE(bias), RMSE, SE(RMSE))`` of ``est / truth - 1`` over the leading axis."""
    e = est / truth - 1.0
    m = e.shape[0]
    bias, se_bias = jnp.mean(e, axis=0), jnp.std(e, axis=0, ddof=1) / math.sqrt(m)
    mse = jnp.mean(e**2, axis=0)
    rmse = jnp.sqrt(mse)
    se_rmse = jnp.std(e**2, axis=0, ddof=1) / math.sqrt(m) / (2.0 * rmse)
    return bias, se_bias, rmse, se_rmse


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2**16, help="samples per replicate")
    ap.add_argument("--r", type=int, default=3, help="replicates per set")
    ap.add_argument("--b", type=int, default=200, help="Monte Carlo sets")
    ap.add_argument("--seed", type=int, default=16)
    ap.add_argument("--model", default="WN+GM+RW", choices=sorted(MODELS))
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    spec, kf, freq = MODELS[args.model]
    model = NoiseModel.from_continuous(spec, kf, freq)
    layout = layout_of(spec)
    truth = jnp.asarray([float(kf[i][name]) for i, name in link_names(layout)[1]])
    t0 = time.perf_counter()
    s, j, lg, conv = simulate_and_fit(jax.random.key(args.seed), model, spec, freq, args.n, args.r, args.b)
    elapsed = time.perf_counter() - t0
    names = [f"{spec.split('+')[i]} {name}" for i, name in link_names(layout)[1]]
    cols = [(f"run {i + 1}", bias_rmse(s[:, i], truth)) for i in range(args.r)]
    cols += [(f"joint ({args.r} runs)", bias_rmse(j, truth)), (f"one long run ({args.r} x N)", bias_rmse(lg, truth))]
    lines = [
        "# Replicates: recovery of the KF parameters, joint fit against single runs and one long recording",
        "",
        f"`python -m validation.study_replicates_rmse --model {args.model} --n {args.n} --r {args.r} --b {args.b} "
        f"--seed {args.seed}` "
        f"({elapsed:.0f} s on a CPU shared with other jobs: an upper bound). Model {spec} at {freq:g} Hz, KF "
        f"{kf}; B = {args.b} sets of {args.r} runs of N = {args.n} samples, and one recording of {args.r} N "
        "samples per set. Entries: relative bias mean(k_hat/k_0 - 1) and relative RMSE, each +- its Monte Carlo SE "
        f"(bias: sd/sqrt(B); RMSE: delta method). Converged: {float(jnp.mean(conv)):.3f} of all fits.",
        "",
        "| parameter | fit | bias | RMSE |",
        "|---|---|---:|---:|",
    ]
    for k, name in enumerate(names):
        best = min(range(args.r), key=lambda i: float(cols[i][1][2][k]))
        for label, (bias, se_b, rmse, se_r) in cols[args.r :] + [(f"best single (run {best + 1})", cols[best][1])]:
            lines.append(
                f"| {name} | {label} | {float(bias[k]):+.4f} +- {float(se_b[k]):.4f} | "
                f"{float(rmse[k]):.4f} +- {float(se_r[k]):.4f} |"
            )
    lines.append("")
    lines.append("Per-run columns (all runs have one law):")
    lines.append("")
    lines.append("| parameter | " + " | ".join(c[0] for c in cols[: args.r]) + " |")
    lines.append("|---|" + "---:|" * args.r)
    for k, name in enumerate(names):
        lines.append(
            f"| {name} | "
            + " | ".join(f"bias {float(c[1][0][k]):+.4f}, RMSE {float(c[1][2][k]):.4f}" for c in cols[: args.r])
            + " |"
        )
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
