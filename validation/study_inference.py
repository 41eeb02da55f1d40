"""Monte Carlo studies of the inference and model selection (issue 7).

Coverage: for each model, length and frequency, R series are simulated from the true model,
turned into wavelet variances, fitted (one vmapped batch), and the 95% intervals of every KF
parameter are checked against the truth. The coverage rate has the binomial standard error
sqrt(0.95 * 0.05 / R) (0.97% at R = 500). The bootstrap intervals are checked the same way on
fewer replications (each needs B refits).

Selection: for each true model, R series are simulated and the candidates (all sub-models of a
union model) are ranked by the WIC; the confusion table counts how often each candidate is chosen.

    python -m validation.study_inference coverage [--reps 500] [--out results/inference_coverage.md]
    python -m validation.study_inference bootstrap-coverage [--reps 200 --b 50] [--out FILE]
    python -m validation.study_inference selection [--reps 200] [--out results/selection.md]
"""

from __future__ import annotations

import argparse
import math
import time
from functools import partial

import jax
import jax.numpy as jnp

from estimator.core import scales
from estimator.inference import (
    asymptotic_intervals,
    bootstrap_core,
    bootstrap_intervals,
    fits_of_wv,
    link_names,
    links,
    simulate_wv,
)
from estimator.layout import Layout, layout_of
from sim.imu_models import PROCESSES, NoiseModel
from validation.files import emit, write_atomic
from validation.timing import machine

# (name, model, KF table): each model is identifiable at the shortest length and the highest
# frequency of the study (2^15 samples at 1 kHz = 33 s), every component dominating some scales.
COVERAGE_CASES = (
    ("WN+RW", "WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3}]),
    ("WN+GM+RW", "WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 0.15, "tau": 0.05}, {"sqrt_q": 0.025}]),
    ("QN+WN", "QN+WN", [{"Q": 3e-2}, {"sqrt_q": 1e-3}]),
)
LENGTHS = (2**15, 2**18)
FREQS = (100.0, 1000.0)
EXTRA_CASES = (
    # (name, model, KF table, N, f): issue 17's boundary, drift and three-term cases at one length and rate
    # each. A KF entry ``None`` is a component whose truth is zero (its log-amplitude at the clamp).
    ("WN+RW (RW tiny)", "WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-5}], 2**15, 100.0),
    ("WN+RW (RW zero)", "WN+RW", [{"sqrt_q": 1e-3}, None], 2**15, 100.0),
    ("WN+DR", "WN+DR", [{"sqrt_q": 1e-3}, {"omega": 1e-5}], 2**19, 50.0),
    ("QN+WN+RW", "QN+WN+RW", [{"Q": 3e-3}, {"sqrt_q": 1e-3}, {"sqrt_q": 3e-4}], 2**15, 100.0),
    ("QN+WN+RW", "QN+WN+RW", [{"Q": 3e-3}, {"sqrt_q": 1e-3}, {"sqrt_q": 3e-4}], 2**18, 100.0),
    ("WN+RW (RW 3e-5)", "WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-5}], 2**15, 100.0),
    ("WN+RW (RW 1e-4)", "WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 2**15, 100.0),
)


def true_u(spec: str, kf, freq: float) -> tuple[Layout, jax.Array]:
    """The layout and unconstrained parameters of the truth; a KF entry ``None`` is a component of
    amplitude zero (its log-amplitude at the clamp, -690: exp(-690) is 1e-300)."""
    layout = layout_of(spec)
    filled = [
        row if row is not None else dict.fromkeys(cls.kf_units, 1.0) for row, cls in zip(kf, layout.classes, strict=True)
    ]
    model = NoiseModel.from_continuous(spec, filled, freq)
    u = jnp.concatenate([c.to_unconstrained() for c in model.components])
    for row, k in zip(kf, layout.amplitude, strict=True):
        if row is None:
            u = u.at[k].set(-690.0)
    return layout, u


@partial(jax.jit, static_argnames=("layout", "n", "reps", "weighting"))
def _replicate_fits(key, u, freq, layout, n, reps, weighting):
    levels = max(int(n).bit_length() - 2, 0)
    model = NoiseModel(layout.components(u))
    nu = simulate_wv(model, jax.random.split(key, reps), n, levels, False, jnp.float64(jnp.inf))
    return fits_of_wv(nu, layout, freq, weighting, n, False, 1.0)


def coverage_rows(
    reps: int, weighting: str, seed: int = 0, only: str | None = None, block: int | None = None, partial_out=None
):
    """One row per (model, N, f, KF parameter): coverage of the asymptotic 95% interval. With
    ``block``, the extra cases run in blocks of that many replications (:func:`_blocked`)."""
    rows = []
    case = 0
    for name, spec, kf in COVERAGE_CASES:
        if only and name not in only.split(","):
            continue
        for n in LENGTHS:
            for freq in FREQS:
                case += 1  # independent draws per row: one seed per case
                layout, u = true_u(spec, kf, freq)
                t = time.perf_counter()
                fits = _replicate_fits(jax.random.key(1000 * seed + case), u, freq, layout, n, reps, weighting)
                ci = asymptotic_intervals(fits)
                jax.block_until_ready(ci.kf_low)
                dt = time.perf_counter() - t
                truth = jnp.exp(links(layout, u, freq)[1])
                rows += _rows(name, n, freq, layout, truth, ci, fits, dt)
    for extra, (name, spec, kf, n, freq) in enumerate(EXTRA_CASES):
        if only and name not in only.split(","):
            continue
        layout, u = true_u(spec, kf, freq)
        truth = jnp.exp(links(layout, u, freq)[1])
        key = jax.random.key(1000 * seed + 100 + extra)
        t = time.perf_counter()
        if block is None:
            fits = _replicate_fits(key, u, freq, layout, n, reps, weighting)
            ci = asymptotic_intervals(fits)
            jax.block_until_ready(ci.kf_low)
        else:
            fits, ci = _blocked(key, u, freq, layout, n, reps, weighting, block, name, truth, t, partial_out)
        dt = time.perf_counter() - t
        rows += _rows(name, n, freq, layout, truth, ci, fits, dt)
    return rows


def _blocked(key, u, freq, layout, n, reps, weighting, block, name, truth, t0, partial_out):
    """The fits and intervals of ``reps`` replications in blocks of ``block`` (block i draws from
    ``fold_in(key, i)``: other draws than one batch of ``reps``), so that memory stays bounded and,
    with ``partial_out``, the rows of the blocks done so far are written after each block."""
    parts = []
    for i, start in enumerate(range(0, reps, block)):
        size = min(block, reps - start)
        fits = _replicate_fits(jax.random.fold_in(key, i), u, freq, layout, n, size, weighting)
        ci = asymptotic_intervals(fits)
        jax.block_until_ready(ci.kf_low)
        parts.append((fits, ci))
        fits, ci = jax.tree.map(lambda *x: jnp.concatenate(x), *parts) if len(parts) > 1 else parts[0]
        if partial_out:
            rows = _rows(name, n, freq, layout, truth, ci, fits, time.perf_counter() - t0)
            write_atomic(f"{partial_out}.{_slug(name)}.md", "\n".join(_table(rows, "time")) + "\n")
    return fits, ci


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def _rows(name, n, freq, layout, truth, ci, fits, seconds):
    _, kf_names = link_names(layout)
    inside = (ci.kf_low <= truth) & (truth <= ci.kf_high)  # NaN (boundary) counts as a miss
    reps = inside.shape[0]
    out = []
    for j, (i, pname) in enumerate(kf_names):
        rate = float(jnp.mean(inside[:, j]))
        log_est = jnp.log(ci.kf[:, j])
        out.append(
            {
                "model": name,
                "n": n,
                "freq": freq,
                "param": f"{layout.kinds[i]}.{pname}",
                "coverage": rate,
                "se": math.sqrt(0.95 * 0.05 / reps),
                "reps": reps,
                "below": float(jnp.mean(ci.kf_high[:, j] < truth[j])),
                "above": float(jnp.mean(ci.kf_low[:, j] > truth[j])),
                "sd_log": float(jnp.std(log_est)),
                "mean_se": float(jnp.nanmean(ci.kf_se[:, j])),
                "bias_log": float(jnp.mean(log_est) - jnp.log(truth[j])),
                "converged": float(jnp.mean(fits.converged)),
                "boundary": float(jnp.mean(jnp.any(fits.at_boundary, -1))),
                "seconds": seconds,
            }
        )
    return out


def _table(rows, title):
    lines = [
        f"| model | N | f [Hz] | KF parameter | coverage | below / above | sd(log est) | mean se(log) | bias(log) | "
        f"converged | boundary | {title} [s] |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        flag = "" if abs(round(r["coverage"], 4) - 0.95) <= 0.02 + 1e-9 else " **"
        lines.append(
            f"| {r['model']} | 2^{int(math.log2(r['n']))} | {r['freq']:g} | {r['param']} | {r['coverage']:.1%}{flag} | "
            f"{r['below']:.1%} / {r['above']:.1%} | {r['sd_log']:.4f} | {r['mean_se']:.4f} | {r['bias_log']:+.4f} | "
            f"{r['converged']:.0%} | {r['boundary']:.1%} | {r['seconds']:.1f} |"
        )
    return lines


def _header(title, reps, extra=""):
    return [
        f"# {title}",
        "",
        f"Machine: {machine()}. R = {reps} replications "
        f"per row: the binomial SE of a 95% coverage is {math.sqrt(0.95 * 0.05 / reps):.2%}. {extra}",
        "",
    ]


def bootstrap_coverage_rows(reps: int, b: int, method_list, weighting: str, cases, seed: int = 1):
    """Coverage of the bootstrap intervals: R outer replications, each with B bootstrap refits
    (one vmapped batch of R x B refits)."""
    rows = []
    for name, spec, kf, n, freq in cases:
        layout, u = true_u(spec, kf, freq)
        t = time.perf_counter()
        fits = _replicate_fits(jax.random.key(seed), u, freq, layout, n, reps, weighting)
        levels = fits.wv.levels
        keys = jax.random.split(jax.random.key(seed + 1000), reps)
        l_est, l_kf = _outer_bootstrap(keys, fits.u, freq, layout, weighting, n, levels, b)
        hat = jax.vmap(partial(links, layout, freq=freq))(fits.u)
        jax.block_until_ready(l_kf)
        dt = time.perf_counter() - t
        truth = jnp.exp(links(layout, u, freq)[1])
        for method in method_list:
            one = partial(bootstrap_intervals, layout, level=0.95, method=method)
            ci = jax.vmap(one)(hat[0], hat[1], l_est, l_kf, ~fits.at_boundary)
            for r in _rows(f"{name} ({method})", n, freq, layout, truth, ci, fits, dt):
                rows.append(r)
    return rows


@partial(jax.jit, static_argnames=("layout", "weighting", "n", "levels", "b"))
def _outer_bootstrap(keys, us, freq, layout, weighting, n, levels, b):
    """B bootstrap refits for each of the R outer fits: a lax.map over R of the (vmapped) bootstrap."""

    def one(args):
        k, u = args
        out = bootstrap_core(k, u, freq, jnp.float64(jnp.inf), layout, weighting, n, levels, False, 1.0, b, 4, 64, 1e-8)
        return out[0], out[1]

    return jax.lax.map(one, (keys, us))


BOOT_CASES = (
    ("WN+RW", "WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3}], 2**15, 100.0),
    ("QN+WN", "QN+WN", [{"Q": 3e-2}, {"sqrt_q": 1e-3}], 2**15, 1000.0),
    ("WN+GM+RW", "WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 0.15, "tau": 0.05}, {"sqrt_q": 0.025}], 2**15, 100.0),
)


# ---------------------------------------------------------------------------------------------
# selection

SEL_WN = {"sqrt_q": 1e-3}
SEL_GM1 = {"sqrt_q": 5e-3, "tau": 1.0}
SEL_GM2 = {"sqrt_q": 5e-4, "tau": 30.0}
SEL_RW = {"sqrt_q": 2e-4}
SEL_FREQ = 100.0
SELECTION_TRUTHS = (
    ("WN+RW", [SEL_WN, SEL_RW]),
    ("WN+GM+RW", [SEL_WN, SEL_GM1, SEL_RW]),
    ("WN+GM+GM+RW", [SEL_WN, SEL_GM1, SEL_GM2, SEL_RW]),
)
SEL_UNION = ("WN", "GM", "GM", "RW")
NESTED = ("WN+RW", "WN+GM+RW", "WN+GM+GM+RW")


def _candidate_sets():
    from estimator.selection import parse_candidates

    every = sorted(
        {tuple(sorted(c, key=list(PROCESSES).index)) for c in _sub_multisets(SEL_UNION)},
        key=lambda k: (sum(PROCESSES[t].n_params for t in k), "+".join(k)),
    )
    return {"nested": parse_candidates(list(NESTED)), "all sub-models of WN+2GM+RW": every}


def _sub_multisets(kinds):
    import itertools

    out = set()
    for r in range(1, len(kinds) + 1):
        for combo in itertools.combinations(kinds, r):
            out.add(combo)
    return out


def _union_u(spec: str, kf) -> jax.Array:
    """The true model as parameters of the union WN+GM+GM+RW, absent components at zero amplitude
    (log amplitude at its clamp, exp(-690)), so that one compiled study serves every true model."""
    layout, u = true_u(spec, kf, SEL_FREQ)
    union = layout_of(SEL_UNION)
    out = jnp.zeros(union.n_params).at[jnp.asarray(union.amplitude)].set(-690.0)
    kinds = list(layout.kinds)
    used = [False] * len(SEL_UNION)
    for (a, b), kind in zip(layout.slices, kinds, strict=True):
        j = next(i for i, k in enumerate(SEL_UNION) if k == kind and not used[i])
        used[j] = True
        ua, ub = union.slices[j]
        out = out.at[ua:ub].set(u[a:b])
    return out


@partial(jax.jit, static_argnames=("union", "n", "reps", "weighting", "sets"))
def _selection_batch(key, u_true, union, n, reps, weighting, sets):
    """For R series of the true model: the union's fit (all sub-models) and, for every candidate
    set, the WIC (asymptotic) and the chosen candidate; one vmapped batch."""
    from estimator.gmwm import fit_core
    from estimator.selection import candidates_core

    levels = max(int(n).bit_length() - 2, 0)
    model = NoiseModel(union.components(u_true))
    nu = simulate_wv(model, jax.random.split(key, reps), n, levels, False, jnp.float64(jnp.inf))
    tau = scales(levels)
    freq = jnp.float64(SEL_FREQ)

    def one(nu_hat):
        core, whiten, _ = fit_core(nu_hat, tau, union, weighting, 4, 64, 1e-8, n, 1.0)
        out = []
        for eq, counts, p in sets:
            c = candidates_core(core.u, core.objective, nu_hat, tau, whiten, freq, union, eq, counts, n, 1.0, 0.95)
            obj = c["objective"]
            wic = obj + c["trace"] + c["charge"]
            # estimator.selection.dominance_wic, traced: the candidates are sorted by (p, name)
            for i in range(len(p)):
                dom = jnp.asarray([p[j] < p[i] for j in range(len(p))]) & (obj < obj[i])
                wic = wic.at[i].set(jnp.maximum(wic[i], jnp.max(jnp.where(dom, wic, -jnp.inf))))
            out.append((jnp.argmin(wic), obj, wic))  # argmin takes the first: ties go to fewer parameters
        return out

    return jax.vmap(one)(nu)


def selection_report(reps: int, weighting: str, lengths) -> list[str]:
    from estimator.selection import count_params, equivalent_masks

    union = layout_of(SEL_UNION)
    sets = _candidate_sets()
    static_sets = []
    for cands in sets.values():
        eq = equivalent_masks(SEL_UNION, cands)
        counts = tuple(tuple(float(cand.count(k)) for k in PROCESSES) for cand in cands)
        static_sets.append((eq, counts, tuple(count_params(c) for c in cands)))
    lines = _header(
        "Model selection by the WIC (asymptotic optimism): Monte Carlo",
        reps,
        f"Weighting: {weighting}; f = {SEL_FREQ:g} Hz. True components: WN {SEL_WN}, GM_1 {SEL_GM1}, "
        f"GM_2 {SEL_GM2}, RW {SEL_RW} (KF parameters). Every replication fits the union WN+GM+GM+RW once "
        "(all its sub-models) and ranks each candidate set.",
    )
    case = 0
    for n in lengths:
        for name, kf in SELECTION_TRUTHS:
            case += 1
            u = _union_u(name, kf)
            t = time.perf_counter()
            # Blocks of at most SEL_BLOCK replications: batches of 100 hung XLA:CPU here (see the README)
            blocks = []
            for i, start in enumerate(range(0, reps, SEL_BLOCK)):
                key = jax.random.fold_in(jax.random.key(7000 + case), i)
                size = min(SEL_BLOCK, reps - start)
                blocks.append(jax.block_until_ready(_selection_batch(key, u, union, n, size, weighting, tuple(static_sets))))
            out = [
                tuple(jnp.concatenate(parts) for parts in zip(*per_set, strict=True))
                for per_set in zip(*blocks, strict=True)
            ]
            dt = time.perf_counter() - t
            for (set_name, cands), (chosen, obj, _wic) in zip(sets.items(), out, strict=True):
                names = ["+".join(c) for c in cands]
                counts = {nm: int(jnp.sum(chosen == i)) for i, nm in enumerate(names)}
                # the rule: no chosen model has more parameters and a strictly larger objective than another
                p = jnp.asarray([count_params(c) for c in cands])
                pc, qc = p[chosen], jnp.take_along_axis(obj, chosen[:, None], axis=1)[:, 0]
                bad = jnp.any((p[None, :] < pc[:, None]) & (obj < qc[:, None]), axis=1)
                _SEL_ROWS.append((n, name, set_name, names, counts, int(jnp.sum(bad)), dt))
    for set_name in sets:
        rows = [r for r in _SEL_ROWS if r[2] == set_name]
        names = rows[0][3]
        shown = [nm for nm in names if any(r[4][nm] for r in rows)] or names
        lines += [
            "",
            f"## Candidates: {set_name} ({len(names)} models)",
            "",
            "| N | true model | " + " | ".join(shown) + " | other | true chosen | rule violations | time [s] |",
            "|---:|---|" + "---:|" * (len(shown) + 4),
        ]
        for n, name, _, _, counts, bad, dt in rows:
            other = reps - sum(counts[nm] for nm in shown)
            right = counts.get(name, 0) / reps
            lines.append(
                f"| 2^{int(math.log2(n))} | {name} | "
                + " | ".join(str(counts[nm]) for nm in shown)
                + f" | {other} | {right:.0%} | {bad} | {dt:.0f} |"
            )
    return lines


_SEL_ROWS: list = []
SEL_BLOCK = 25
"""Replications per compiled batch of the selection study (block i draws from fold_in(key, i))."""


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("study", choices=["coverage", "bootstrap-coverage", "selection"])
    p.add_argument("--reps", type=int, default=None)
    p.add_argument("--b", type=int, default=50, help="bootstrap replications per outer replication")
    p.add_argument("--weighting", default="diag", choices=["diag", "full"])
    p.add_argument("--lengths", default=None, help="comma-separated series lengths (coverage)")
    p.add_argument("--freqs", default=None, help="comma-separated sampling frequencies in Hz (coverage)")
    p.add_argument("--only", default=None, help="coverage cases by name (comma-separated)")
    p.add_argument("--out", default=None)
    p.add_argument("--block", type=int, default=None, help="extra coverage cases in blocks of this many replications")
    p.add_argument("--partial", default=None, help="after each block, write the rows so far to PARTIAL.<case>.md")
    p.add_argument("--seed", type=int, default=0, help="coverage: the draws (row keys 1000 seed + case)")
    args = p.parse_args(argv)
    global LENGTHS, FREQS
    if args.lengths:
        LENGTHS = tuple(int(v) for v in args.lengths.split(","))
    if args.freqs:
        FREQS = tuple(float(v) for v in args.freqs.split(","))
    t0 = time.perf_counter()
    if args.study == "coverage":
        reps = args.reps or 500
        rows = coverage_rows(reps, args.weighting, args.seed, only=args.only, block=args.block, partial_out=args.partial)
        lines = _header(
            "Coverage of the asymptotic 95% intervals (delta method, GMWM sandwich)",
            reps,
            f"Weighting: {args.weighting}. Rows marked ** are outside 93-97%.",
        )
        lines += _table(rows, "time")
    elif args.study == "bootstrap-coverage":
        reps = args.reps or 200
        cases = [c for c in BOOT_CASES if not args.only or c[0] in args.only.split(",")]
        rows = bootstrap_coverage_rows(reps, args.b, ("normal", "percentile", "basic"), args.weighting, cases)
        lines = _header(
            f"Coverage of the parametric-bootstrap 95% intervals (B = {args.b})",
            reps,
            f"Weighting: {args.weighting}. Rows marked ** are outside 93-97%.",
        )
        lines += _table(rows, "time")
    else:
        reps = args.reps or 200
        lines = selection_report(reps, args.weighting, LENGTHS if args.lengths else (2**18,))
    lines += ["", f"Total wall time {time.perf_counter() - t0:.0f} s.", ""]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
