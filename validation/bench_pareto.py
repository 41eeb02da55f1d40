"""Run time against error: time per fit and relative RMSE of every KF parameter over a grid of
estimator settings, with the Allan-variance slope fit (IEEE Std 952 style, ``baselines.allan_fit``)
as the method users otherwise pick, and the Whittle maximum-likelihood fit (``estimator.mle``,
``gmwm fit --method mle``) as the efficient baseline: it attains the CRLB, so its error is the
floor that any estimator can reach at that length; writes a Pareto table and plot (``gmwm bench``).

Truth: the WN+GM+RW gyro of ``validation/studies/gyro-mems.toml`` (ARW 5.8e-4 rad/s/√Hz, GM
sigma_b 2e-4 rad/s with tau = 30 s, i.e. sqrt_q = 5.16e-5 rad/s/√s, RRW 1e-5 rad/s/√s), logged at
10 Hz, the rate of a typical Allan-variance run: N = 2^14, 2^16, 2^18 samples are 27 min, 1.8 h and
7.3 h, long enough for the rate random walk to show on the Allan curve.

Every setting at one length fits the same R simulated recordings (common random numbers, so the
differences between settings are not Monte Carlo noise of different draws). Per parameter, with
``e_r = theta_r / theta - 1`` (:func:`validation.study.summarize`):

    rel. RMSE = sqrt(mean(e^2)),  SE = sd(e^2) / (2 RMSE sqrt(R))   (delta method)

The error measure of the Pareto front is the worst relative RMSE over the four parameters (WN
sqrt_q, GM sqrt_q, GM tau, RW sqrt_q). A setting is Pareto-optimal when no other setting (the
Allan fit included) is at least as fast and at least as accurate, and strictly better in one.

Timing: a setting's first call (tracing, XLA compilation and one batch) is reported apart. Then
the R replications are fitted warm in ``fit_many`` batches of the same size at every length
(8 by default; then ``kf()``, waited for with ``block_until_ready``); the time per fit is the
median over batches of batch time / batch size, which shrugs off the load spikes of a shared
machine better than the mean. The Allan fit is timed the same way: one call apart, then the loop
over each batch's series (AllanTools' ``oadev`` and the line readings), the median over batches of
the time per series. The ML fit is timed as a GMWM setting (``fit_mle_many`` on the batch), and its
time includes its GMWM start (default settings), as ``gmwm fit --method mle`` does.

float32 means: the series is cast to float32 before the wavelet variance, whose MODWT pyramid then
runs in single precision (``wavelet_variance(..., dtype=jnp.float32)``, sums of squares still in
float64); the fit itself stays in float64. (``fit_many`` always works in float64, so this path is
``vmap`` of ``wavelet_variance`` then ``fit(wv)``, each stage jitted.)

    python -m validation.bench_pareto [--reps 48] [--lengths 14,16,18] [--base 16] [--out-md results/pareto.md]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
from tqdm.auto import tqdm

from baselines.allan_fit import allan_fit_kf
from estimator.gmwm import fit, fit_many
from estimator.mle import fit_mle_many
from estimator.wavelet_variance import default_levels, wavelet_variance
from validation.files import write_atomic
from validation.pareto_flags import VARIANTS
from validation.study import FreqResult, Study, simulate_batch, study_from_dict, summarize

FREQ = 10.0
TERMS = [
    {"kind": "WN", "sqrt_q": 5.8e-4},
    {"kind": "GM", "sqrt_q": 5.16e-5, "tau": 30.0},
    {"kind": "RW", "sqrt_q": 1.0e-5},
]


@dataclass(frozen=True)
class Setting:
    """One point of the grid. ``levels_drop``: J = default J (floor(log2 N) - 1) minus this many."""

    log2n: int
    method: str = "gmwm"  # or "allan", "mle"
    levels_drop: int = 0
    robust: bool = False
    weighting: str = "diag"
    n_starts: int = 4
    dtype: str = "f64"

    @property
    def n(self) -> int:
        return 2**self.log2n

    @property
    def levels(self) -> int:
        return default_levels(self.n) - self.levels_drop

    @property
    def short(self) -> str:
        """The plot's tag: the length and what differs from the default settings."""
        if self.method == "allan":
            return f"Allan 2^{self.log2n}"
        if self.method == "mle":
            return f"ML 2^{self.log2n}"
        tags = [f"2^{self.log2n}"] + ([f"J={self.levels}"] if self.levels_drop else []) + (["robust"] if self.robust else [])
        tags += [self.weighting] if self.weighting != "diag" else []
        tags += [f"{self.n_starts} starts"] if self.n_starts != 4 else []
        return " ".join(tags + (["f32"] if self.dtype == "f32" else []))

    @property
    def label(self) -> str:
        if self.method == "allan":
            return f"Allan slope fit, N=2^{self.log2n}"
        if self.method == "mle":
            return f"Whittle ML (GMWM start), N=2^{self.log2n}"
        wv = "robust" if self.robust else "classic"
        return f"GMWM N=2^{self.log2n} J={self.levels} {wv} {self.weighting} starts={self.n_starts} {self.dtype}"


def grid(
    lengths: list[int],
    base: int,
    variants: list[str],
    levels_drop: int = 3,
    allan: bool = True,
    extras: bool = True,
    mle: bool = True,
) -> list[Setting]:
    """The default settings at every length, one-at-a-time variations at ``base``, and (``extras``)
    the cheapest and the most thorough corner: 1 start at the shortest length, full weighting at
    the longest."""
    out = [Setting(L) for L in lengths]
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"unknown variant {v!r}; expected some of {', '.join(VARIANTS)}")
        out.append(
            {
                "levels": Setting(base, levels_drop=levels_drop),
                "robust": Setting(base, robust=True),
                "full": Setting(base, weighting="full"),
                "starts1": Setting(base, n_starts=1),
                "starts8": Setting(base, n_starts=8),
                "f32": Setting(base, dtype="f32"),
            }[v]
        )
    if extras and len(lengths) > 1:
        out += [Setting(min(lengths), n_starts=1), Setting(max(lengths), weighting="full")]
    if allan:
        out += [Setting(L, method="allan") for L in lengths]
    if mle:
        out += [Setting(L, method="mle") for L in lengths]
    seen, uniq = set(), []
    for s in out:
        if s not in seen:
            seen.add(s)
            uniq.append(s)
    return uniq


def study_for(log2n: int, reps: int, seed: int) -> Study:
    """The truth as a :class:`Study` (its parameter order and :func:`summarize` are reused)."""
    return study_from_dict(
        {"name": "pareto", "freqs": [FREQ], "samples": 2**log2n, "replications": reps, "seed": seed, "terms": TERMS},
        origin="bench_pareto",
    )


def _batches(study: Study, batch: int) -> list[tuple[jax.Array, int]]:
    """The R recordings as (batch, valid rows) pairs of ``batch`` rows each: the last one is padded
    with extra draws, so that one compiled shape serves all. The same batch size at every length
    keeps the time per fit comparable: a vmapped Levenberg-Marquardt loop runs until its slowest
    row has converged, so a larger batch pays more for its worst row."""
    n, reps = study.n(FREQ), study.replications
    model = study.noise_model(FREQ)
    root = jax.random.key(study.seed)
    out = []
    for start in range(0, reps, batch):
        keys = jax.vmap(lambda r: jax.random.fold_in(root, r))(jnp.arange(start, start + batch))
        out.append((simulate_batch(model, keys, n, jnp.zeros(1)), min(batch, reps - start)))
    return out


_F32_FITS: dict = {}


def _f32_fit(s: Setting):
    """``vmap`` of the float32 wavelet variance and ``fit(wv)``. No outer ``jit``: ``fit`` checks its
    arguments with Python ``bool``s, so it runs under ``vmap`` only; its two stages are jitted inside
    (``wv_core`` and the fit), compiled once per shape."""
    if s not in _F32_FITS:
        if s.robust:
            raise ValueError("the float32 path of the bench is classic WV only")

        def one(x):
            wv = wavelet_variance(x.astype(jnp.float32), levels=s.levels, dtype=jnp.float32)
            return fit(wv, "WN+GM+RW", FREQ, weighting=s.weighting, n_starts=s.n_starts)

        _F32_FITS[s] = jax.vmap(one)
    return _F32_FITS[s]


def _gmwm_batch(s: Setting, xb):
    if s.method == "mle":
        res = fit_mle_many(xb, "WN+GM+RW", FREQ, levels=s.levels, n_starts=s.n_starts)
        kf = res.kf()
        return jax.block_until_ready((kf, res.converged, res.at_boundary, res.objective))
    if s.dtype == "f32":
        res = _f32_fit(s)(xb)
    else:
        res = fit_many(xb, "WN+GM+RW", FREQ, robust=s.robust, weighting=s.weighting, levels=s.levels, n_starts=s.n_starts)
    kf = res.kf()
    return jax.block_until_ready((kf, res.converged, res.at_boundary, res.objective))


@dataclass(frozen=True)
class Row:
    setting: Setting
    per_fit_s: float
    first_call_s: float
    result: FreqResult

    def summaries(self, study: Study):
        return summarize(study, self.result)


def run_setting(s: Setting, study: Study, batches) -> Row:
    """Time and collect one setting over all replications (see the module docstring)."""
    params = study.parameters()
    estimates = [[] for _ in params]
    converged, boundary, objective, per_fit = [], [], [], []
    if s.method == "allan":
        t0 = time.perf_counter()
        allan_fit_kf(batches[0][0][0], FREQ)
        first_call = time.perf_counter() - t0
        for xb, size in batches:
            t0 = time.perf_counter()
            tables = [allan_fit_kf(xb[r], FREQ) for r in range(size)]
            per_fit.append((time.perf_counter() - t0) / size)
            for kf in tables:
                for p, (i, _, name, _) in enumerate(params):
                    estimates[p].append(kf[i][name])
            converged += [True] * size
            boundary += [[False] * 3] * size
            objective += [math.nan] * size
    else:
        t0 = time.perf_counter()
        _gmwm_batch(s, batches[0][0])
        first_call = time.perf_counter() - t0
        for xb, size in batches:
            t0 = time.perf_counter()
            kf, conv, edge, obj = _gmwm_batch(s, xb)
            per_fit.append((time.perf_counter() - t0) / xb.shape[0])  # padded rows are fitted too
            for p, (i, _, name, _) in enumerate(params):
                estimates[p].extend(float(v) for v in kf[i][name][:size])
            converged.extend(bool(v) for v in conv[:size])
            boundary.extend([bool(b) for b in row] for row in edge[:size])
            objective.extend(float(v) for v in obj[:size])
    fr = FreqResult(
        freq=FREQ,
        n=s.n,
        estimates=estimates,
        converged=converged,
        at_boundary=boundary,
        objective=objective,
        fit_seconds=sum(per_fit),
    )
    return Row(s, statistics.median(per_fit), first_call, fr)


def pareto_front(points: list[tuple[float, float]]) -> list[bool]:
    """``points[i] = (time, error)``: True where no other point is <= in both and < in one."""
    out = []
    for i, (t, e) in enumerate(points):
        dominated = any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for j, (t2, e2) in enumerate(points) if j != i)
        out.append(not dominated)
    return out


def _worst(sums) -> tuple[float, float, str]:
    w = max(sums, key=lambda s: s.rmse)
    return w.rmse, w.rmse_se, f"{w.label}.{w.name}"


def markdown(rows: list[Row], studies: dict[int, Study], meta: dict) -> str:
    sums = [r.summaries(studies[r.setting.log2n]) for r in rows]
    worst = [_worst(s) for s in sums]
    front = pareto_front([(r.per_fit_s, w[0]) for r, w in zip(rows, worst, strict=True)])
    params = next(iter(studies.values())).parameters()
    heads = [f"{label} {name}" for _, label, name, _ in params]
    lines = [
        "# Run time against error: GMWM settings, the Allan slope fit and the ML baseline",
        "",
        f"Truth: WN+GM+RW gyro at {FREQ:g} Hz, "
        + ", ".join(f"{label} {name} = {truth:g}" for _, label, name, truth in params)
        + " (continuous KF units: rad/s/√Hz, rad/s/√s, s; the gyro-mems study's part). "
        f"R = {meta['reps']} replications per setting, the same recordings for every setting at one length.",
        "",
        f"Machine: {meta['machine']}; JAX {jax.__version__} on {meta['device']}; load average "
        f"{meta['load_before']} before, {meta['load_after']} after (shared with other jobs: timings carry that noise). "
        f"Command: `{meta['command']}`; wall time {meta['wall_s']:.0f} s.",
        "",
        f"Time per fit: the median over the warm batches ({meta['batch']} replications each: fit_many, or the Allan "
        "loop) of batch time / batch size. First call: tracing + compilation + one batch (the compile cost; "
        + meta["cache"]
        + "). Relative RMSE ± its Monte Carlo SE (delta method). *Worst*: the largest relative "
        "RMSE over the parameters, the error measure of the Pareto front (★: no other row is both at least as fast "
        "and at least as accurate). Whittle ML: the efficient baseline (it attains the CRLB), timed with its GMWM start. "
        "float32: the series is cast to float32 before the wavelet variance, whose "
        "pyramid runs in single precision (sums in float64); the fit stays in float64.",
        "",
        "| setting | time per fit [ms] | first call [s] | "
        + " | ".join(f"{h} rel. RMSE" for h in heads)
        + " | worst | converged | Pareto |",
        "|---|---:|---:|" + "---:|" * len(heads) + "---:|---:|:-:|",
    ]
    for r, s, w, f in zip(rows, sums, worst, front, strict=True):
        cells = [f"{p.rmse:.1%} ± {p.rmse_se:.1%}" for p in s]
        conv = "n/a" if r.setting.method == "allan" else f"{s[0].converged:.0%}"
        lines.append(
            f"| {r.setting.label} | {1e3 * r.per_fit_s:.2f} | {r.first_call_s:.1f} | "
            + " | ".join(cells)
            + f" | {w[0]:.1%} ({w[2]}) | {conv} | {'★' if f else ''} |"
        )
    lines += [
        "",
        "Bias (mean relative error ± SE) per parameter:",
        "",
        "| setting | " + " | ".join(heads) + " |",
        "|---|" + "---:|" * len(heads),
    ]
    for r, s in zip(rows, sums, strict=True):
        lines.append(f"| {r.setting.label} | " + " | ".join(f"{p.bias:+.1%} ± {p.bias_se:.1%}" for p in s) + " |")
    lines += [
        "",
        "Pareto-optimal: " + "; ".join(r.setting.label for r, f in zip(rows, front, strict=True) if f) + ".",
        "Membership of the front is itself subject to the Monte Carlo SEs above: rows whose worst RMSE differ "
        "by less than about two SEs are not distinguished by this run.",
        "",
    ]
    return "\n".join(lines)


def plot(rows: list[Row], studies: dict[int, Study], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from validation.report import save_and_close

    worst = [_worst(r.summaries(studies[r.setting.log2n])) for r in rows]
    pts = [(1e3 * r.per_fit_s, w[0]) for r, w in zip(rows, worst, strict=True)]
    front = pareto_front(pts)
    fig, ax = plt.subplots(figsize=(8.5, 5.5))
    palette = ["tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:olive"]
    colours = {L: palette[k % len(palette)] for k, L in enumerate(sorted(studies))}
    for r, (t, e), w in zip(rows, pts, worst, strict=True):
        allan, mle = r.setting.method == "allan", r.setting.method == "mle"
        ax.errorbar(
            [t],
            [e],
            yerr=[[min(w[1], 0.99 * e)], [w[1]]],
            fmt="X" if allan else ("D" if mle else "o"),
            ms=10 if allan else (8 if mle else 6),
            color="tab:red" if allan else ("black" if mle else colours[r.setting.log2n]),
            capsize=2,
            mec="black" if allan else None,
        )
        ax.annotate(r.setting.short, (t, e), fontsize=6, xytext=(4, 3), textcoords="offset points")
    fp = sorted(p for p, f in zip(pts, front, strict=True) if f)
    ax.step([p[0] for p in fp], [p[1] for p in fp], where="post", color="black", lw=1.2, alpha=0.6)
    ax.plot([p[0] for p in fp], [p[1] for p in fp], "o", mfc="none", mec="black", ms=13, label="Pareto front")
    for L in sorted(studies):
        ax.plot([], [], "o", color=colours[L], label=f"GMWM, N = 2^{L}")
    ax.plot([], [], "X", color="tab:red", mec="black", ms=10, label="Allan slope fit (AllanTools)")
    if any(r.setting.method == "mle" for r in rows):
        ax.plot([], [], "D", color="black", ms=8, label="Whittle ML (efficient baseline)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per fit [ms] (warm)")
    ax.set_ylabel("worst relative RMSE over WN, GM, RW parameters")
    ax.set_title(f"WN+GM+RW gyro at {FREQ:g} Hz: run time against error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    save_and_close(fig, path)


def run(args: argparse.Namespace, command: str = "python -m validation.bench_pareto", cache: str = "") -> list[Row]:
    lengths = [int(v) for v in args.lengths.split(",") if v.strip()]
    if not lengths or any(not 6 <= L <= 26 for L in lengths):
        raise ValueError(f"--lengths: log2 N values between 6 and 26, got {args.lengths!r}")
    if args.batch < 1:
        raise ValueError(f"--batch must be >= 1, got {args.batch}")
    if args.reps < 2:
        raise ValueError(f"--reps must be >= 2, got {args.reps}")
    base = args.base if args.base is not None else sorted(lengths)[len(lengths) // 2]
    variants = [] if args.variants.strip() in ("", "none") else [v.strip() for v in args.variants.split(",")]
    settings = grid(lengths, base, variants, args.levels_drop, not args.no_allan, args.extras, not args.no_mle)
    lengths = sorted({s.log2n for s in settings})
    studies = {L: study_for(L, args.reps, args.seed) for L in lengths}
    load_before = " ".join(f"{v:.1f}" for v in os.getloadavg())
    t_start = time.perf_counter()
    rows: list[Row] = []
    with tqdm(total=len(settings), desc="bench", unit="setting") as bar:
        for L in lengths:
            batches = _batches(studies[L], args.batch)
            for s in (s for s in settings if s.log2n == L):
                bar.set_postfix_str(s.label[:60])
                rows.append(run_setting(s, studies[L], batches))
                bar.update()
            del batches
    order = {s: i for i, s in enumerate(settings)}
    rows.sort(key=lambda r: order[r.setting])
    dev = jax.devices()[0]
    meta = {
        "reps": args.reps,
        "batch": args.batch,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores",
        "device": f"{dev.platform} ({dev.device_kind})",
        "load_before": load_before,
        "load_after": " ".join(f"{v:.1f}" for v in os.getloadavg()),
        "command": command,
        "wall_s": time.perf_counter() - t_start,
        "cache": cache or "no persistent compilation cache",
    }
    text = markdown(rows, studies, meta)
    write_atomic(args.out_md, text)
    if args.out_png and args.out_png != "none":
        plot(rows, studies, Path(args.out_png))
    print(text)
    return rows


def main(argv=None) -> list[Row]:
    from validation.pareto_flags import add_arguments  # one set of flags for gmwm bench and this module

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


if __name__ == "__main__":
    main()
