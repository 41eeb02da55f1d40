"""Monte Carlo of model selection: does each criterion pick the true model (issue 17, item 6)?

For every case (a true model, its KF table, a length N at 100 Hz and a candidate set), R series are
simulated from the truth, the union of the candidates is fitted once (all its sub-models, the
estimator's compiled core, as ``gmwm select`` does), and for every candidate the study records what
every criterion of :mod:`estimator.criteria` needs: the objective ``Q`` under the common weighting,
the asymptotic optimism (``2 tr(Omega Cov(nu(theta_hat), nu_hat))`` plus the rank charge), the
number of parameters and the white-in-disguise flag. The confusion table of each criterion is then
a function of these records (one Monte Carlo serves every criterion, on the same draws).

Candidate sets: every sub-model of a union (distinct kind multisets). The harness's own study
(:mod:`validation.study_inference`) uses the union WN+GM+GM+RW; the fresh cases use the true
model's neighbours, the union of the truth with the terms a user would wonder about (an extra GM,
RW, DR), four components (15 sub-model fits per replication; the 63-candidate default set, a
7-component union, costs 127 and was not affordable on the shared 2-core machine of this study).

The CRLB (:mod:`estimator.crlb`) says whether every term of the truth is identifiable at that length
(relative SD <= 50% for every KF parameter); the 80% target of the issue applies to those cases.

    python -m validation.study_selection run [--reps 100] [--cases NAME,...] [--cache FILE]
    python -m validation.study_selection report [--cache FILE] [--out results/selection.md]

``run`` appends blocks of ``BLOCK`` replications to the cache (JSON; block i draws from
``fold_in(key(case seed), i)``), so a long study can be run in pieces and resumed; ``report`` writes
the confusion tables.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import time
import zlib
from functools import partial

import jax
import jax.numpy as jnp

from estimator.core import at_boundary, masked_wv, scales
from estimator.criteria import (
    CRITERIA,
    DEFAULT_CRITERION,
    RW_DISGUISE_BIAS,
    choose,
    dominance,
    price,
    ranking,
    rw_in_disguise,
)
from estimator.crlb import crlb
from estimator.gmwm import fit_core
from estimator.inference import model_covariance, simulate_wv
from estimator.layout import layout_of
from estimator.selection import (
    MIN_GM_TAU_SAMPLES,
    count_params,
    equivalent_masks,
    objective_sensitivity,
    parse_candidates,
    pick_fits,
)
from sim.imu_models import PROCESSES, NoiseModel
from validation.timing import machine

FREQ = 100.0
BLOCK = 25
"""Replications per compiled batch (batches of 100 hung XLA:CPU, see the README's known problem)."""
CACHE = "results/selection_mc.json"

_H_WN, _H_RW = {"sqrt_q": 1e-3}, {"sqrt_q": 2e-4}
_H_GM1, _H_GM2 = {"sqrt_q": 5e-3, "tau": 1.0}, {"sqrt_q": 5e-4, "tau": 30.0}
U_HARNESS = ("WN", "GM", "GM", "RW")
U_DR = ("WN", "GM", "RW", "DR")
U_QN = ("QN", "WN", "GM", "RW")

# (name, truth, KF table, N, union). KF units: WN sqrt_q [u/sqrt(Hz)], QN Q [u], GM sqrt_q [u/sqrt(s)]
# and tau [s], RW sqrt_q [u/sqrt(s)], DR omega [u/s]; f = 100 Hz.
CASES = (
    # Grouped by compiled program (union, N), which every case that shares them reuses.
    # fresh cases: the truth's neighbours
    ("WN+GM+RW", "WN+GM+RW", [{"sqrt_q": 2e-3}, {"sqrt_q": 2e-3, "tau": 10.0}, {"sqrt_q": 2e-4}], 2**18, U_HARNESS),
    # the harness's selection study (validation.study_inference selection): same truths and union
    ("harness WN+RW", "WN+RW", [_H_WN, _H_RW], 2**18, U_HARNESS),
    ("harness WN+GM+RW", "WN+GM+RW", [_H_WN, _H_GM1, _H_RW], 2**18, U_HARNESS),
    ("harness WN+GM+GM+RW", "WN+GM+GM+RW", [_H_WN, _H_GM1, _H_GM2, _H_RW], 2**18, U_HARNESS),
    ("WN+RW", "WN+RW", [{"sqrt_q": 3e-3}, {"sqrt_q": 1e-4}], 2**18, U_DR),
    ("WN+DR", "WN+DR", [{"sqrt_q": 1e-3}, {"omega": 1e-6}], 2**18, U_DR),
    ("QN+WN+RW", "QN+WN+RW", [{"Q": 2e-3}, {"sqrt_q": 5e-4}, {"sqrt_q": 1e-4}], 2**18, U_QN),
    ("WN+GM+GM+RW", "WN+GM+GM+RW", [_H_WN, _H_GM1, _H_GM2, _H_RW], 2**20, U_HARNESS),
    # the weak-RW WN+GM+RW at four times the length (its RW's CRLB rel. SD 15%, detectable at the hq price)
    ("WN+GM+RW 2^20", "WN+GM+RW", [{"sqrt_q": 2e-3}, {"sqrt_q": 2e-3, "tau": 10.0}, {"sqrt_q": 2e-4}], 2**20, U_HARNESS),
)


def candidates_of(union: tuple[str, ...]) -> list[tuple[str, ...]]:
    """Every sub-model of ``union`` (distinct kind multisets, canonical order), by size then name."""
    order = list(PROCESSES)
    subs = {tuple(sorted(c, key=order.index)) for r in range(1, len(union) + 1) for c in itertools.combinations(union, r)}
    names = sorted(subs, key=lambda k: (count_params(k), "+".join(k)))
    return parse_candidates(["+".join(k) for k in names])


def union_u(spec: str, kf, union: tuple[str, ...]) -> jax.Array:
    """The true model as parameters of ``union``, absent components at zero amplitude (log
    amplitude -690, exp(-690)), so that one compiled program serves every truth of that union."""
    model = NoiseModel.from_continuous(spec, kf, FREQ)
    lay = layout_of(union)
    out = jnp.zeros(lay.n_params).at[jnp.asarray(lay.amplitude)].set(-690.0)
    used = [False] * len(union)
    for comp in model.components:
        j = next(i for i, k in enumerate(union) if k == comp.kind and not used[i])
        used[j] = True
        a, b = lay.slices[j]
        out = out.at[a:b].set(comp.to_unconstrained())
    return out


@partial(jax.jit, static_argnames=("union", "n", "reps", "eq", "counts"))
def selection_records(key, u_true, union, n, reps, eq, counts):
    """R series of the truth; per replication and candidate: ``(Q, optimism, p, white_in_disguise)``
    (the asymptotic optimism with the rank charge, as in :func:`estimator.selection.select`)."""
    layout = layout_of(union)
    levels = max(int(n).bit_length() - 2, 0)
    nu = simulate_wv(NoiseModel(layout.components(u_true)), jax.random.split(key, reps), n, levels, False, jnp.inf)
    tau = scales(levels)
    gm_mask = jnp.asarray([k == "GM" for k in layout.kinds])
    # the index of each component's log(beta dt) (GM; any index elsewhere, masked out by gm_mask)
    gm_beta = jnp.asarray([a for a, _ in layout.slices])  # GM: (log beta dt, log sigma2)
    slow = math.log(1.0 / MIN_GM_TAU_SAMPLES)  # log(beta dt) above this: tau < 2 dt

    def one(nu_hat):
        core, whiten, _ = fit_core(nu_hat, tau, layout, "diag", 4, 64, 1e-8, n, 1.0)
        eq_a, counts_a = jnp.asarray(eq), jnp.asarray(counts)
        u_c, obj_c, mask_c = pick_fits(layout, core.u, core.objective, nu_hat, tau, whiten, eq_a, counts_a)
        cov = model_covariance(layout, core.u[-1], jnp.ones(layout.n_components), nu_hat, n, 1.0)
        omega = whiten.T @ whiten

        def per_candidate(args):
            u, mask = args
            jac = jax.jacfwd(lambda v: masked_wv(layout, v, tau, mask))(u)
            sens, rank = objective_sensitivity(layout, u, mask, nu_hat, tau, whiten)
            p = jnp.sum(mask[jnp.asarray(layout.owner)])
            trace = 2.0 * jnp.trace(omega @ jac @ sens @ cov)
            edge = at_boundary(layout, u, mask[:, None] * layout.component_wv(u, tau)) & (mask > 0)
            fast = gm_mask & (mask > 0) & ~edge & (u[gm_beta] > slow)
            # the longest correlation time [s] of its GMs off their boundary (0 without one), for the RW rule
            tau_gm = jnp.where(gm_mask & (mask > 0) & ~edge, jnp.exp(-u[gm_beta]) / FREQ, 0.0)
            return trace + 2.0 * (p - rank), jnp.any(fast), jnp.max(tau_gm)

        opt, disguised, tau_max = jax.lax.map(per_candidate, (u_c, mask_c), batch_size=8)
        return obj_c, opt, disguised, tau_max

    return jax.vmap(one)(nu)


def _load(path):
    if os.path.exists(path):
        with open(path) as fh:
            return json.load(fh)
    return {}


def _save(path, data):
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh)
    os.replace(tmp, path)


def run(reps: int, names, cache: str, block: int | None = None) -> None:
    """Blocks of ``block`` replications (default :data:`BLOCK`) until each case has ``reps``; a case's
    blocks must all have one size, as block i draws from ``fold_in(key, i)``."""
    size = block or BLOCK
    data = _load(cache)
    for name, spec, kf, n, union in CASES:
        seed = zlib.crc32(name.encode()) % 100000  # a fixed seed per case, whatever the order of CASES
        if names and name not in names:
            continue
        cands = candidates_of(union)
        eq = equivalent_masks(union, cands)
        counts = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
        entry = data.setdefault(name, {"blocks": []})
        u = union_u(spec, kf, union)
        if any(len(b["objective"]) != size for b in entry["blocks"]):
            raise SystemExit(f"study_selection: {name} has blocks of another size than --block {size}")
        while size * len(entry["blocks"]) < reps:
            i = len(entry["blocks"])
            t = time.perf_counter()
            key = jax.random.fold_in(jax.random.key(9100 + seed), i)
            obj, opt, dis, tmax = jax.block_until_ready(selection_records(key, u, union, n, size, eq, counts))
            dt = time.perf_counter() - t
            entry["blocks"].append(
                {
                    "objective": obj.tolist(),
                    "optimism": opt.tolist(),
                    "disguised": dis.tolist(),
                    "gm_tau_max": tmax.tolist(),
                    "seconds": dt,
                }
            )
            entry["machine"] = machine()
            _save(cache, data)
            print(f"{name}: block {i} ({size} reps) {dt:.1f} s", flush=True)


def case_crlb(spec, kf, n) -> tuple[float, str]:
    """The largest CRLB relative SD over the truth's KF parameters, and which parameter."""
    b = crlb(spec, FREQ, n, kf)
    rel = [float(v) for v in b.kf_rel_sd]
    names = [f"{k}.{p}" for k, t in zip(b.kinds, b.table(), strict=True) for p in t]
    j = max(range(len(rel)), key=rel.__getitem__)
    return rel[j], names[j]


def detectability(spec, kf, n, c) -> list[tuple[str, float, float]]:
    """Per term of the truth ``(kind, z, power)``: the approximate power of the oracle test of the
    term's presence, the likelihood ratio with the CRLB's information, against the price ``c`` per
    parameter of the term (``p_k`` of them; the criterion keeps a term where the drop of its
    objective exceeds ``c p_k``). Its non-centrality is ``lambda = z^2`` with ``z = 1 / SD(log a)`` for
    a variance-like amplitude ``a`` (WN, QN, GM ``sigma2``, RW ``gamma2``) and ``2 / SD(log mu^2)`` for
    a drift (``mu`` enters the mean linearly); ``SD`` is the CRLB's (the full model's information at the
    truth, so the other terms' estimation is accounted for):

        power = Phi(z - sqrt(c p_k)) + Phi(-z - sqrt(c p_k)).

    An approximation, not a strict bound (asymptotic, linear in the amplitude's log, with the
    information at the truth; the harness's WN+GM+RW beat its 90% with 100%); it says which cases no
    criterion at price c can be expected to get right 80% of the time: a term with a CRLB relative SD
    of 29% on its ``sqrt_q`` (58% on its variance, z = 1.7) is estimable, but kept by an oracle at
    c = 5.05 in ~30% of recordings. Power 80% needs ``z >= sqrt(c p_k) + 0.84``."""
    b = crlb(spec, FREQ, n, kf)
    lay = b.layout
    phi = lambda v: 0.5 * (1.0 + math.erf(v / math.sqrt(2.0)))  # noqa: E731
    out = []
    for j, kind in enumerate(lay.kinds):
        a = int(lay.amplitude[j])
        z = (2.0 if kind == "DR" else 1.0) / math.sqrt(max(float(b.cov_u[a, a]), 1e-300))
        t = math.sqrt(c * PROCESSES[kind].n_params)
        out.append((kind, z, phi(z - t) + phi(-z - t)))
    return out


def detection_power(spec, kf, n, c) -> tuple[float, str]:
    """The smallest power of :func:`detectability` over the truth's terms, and which term."""
    power, kind = 2.0, ""
    for k, _, pw in detectability(spec, kf, n, c):
        if pw < power:
            power, kind = pw, k
    return power, kind


def _records(entry, n, bias=RW_DISGUISE_BIAS):
    """Per replication ``(objective, optimism, white_disguised, rw_disguised)``; the RW flag from the
    longest GM correlation time of each candidate (:func:`estimator.criteria.rw_in_disguise`, with the
    threshold ``N (1 - phi) < bias``; ``bias = 0`` switches the rule off)."""
    for blk in entry["blocks"]:
        taus = blk.get("gm_tau_max") or [[0.0] * len(o) for o in blk["objective"]]
        for obj, opt, dis, tmax in zip(blk["objective"], blk["optimism"], blk["disguised"], taus, strict=True):
            rw = [t > 0 and n * -math.expm1(-1.0 / (FREQ * t)) < bias for t in tmax]
            if bias == RW_DISGUISE_BIAS:
                assert rw == [t > 0 and rw_in_disguise(t, n, FREQ) for t in tmax]
            yield obj, opt, dis, rw


def tallies(entry, cands, n, levels, bias=RW_DISGUISE_BIAS):
    """Per criterion, per candidate: how many replications chose it (the RW rule at ``bias``)."""
    p = [count_params(c) for c in cands]
    out = {c: [0] * len(cands) for c in CRITERIA_STUDIED}
    for obj, opt, dis, rw in _records(entry, n, bias):
        for crit in CRITERIA_STUDIED:
            out[crit][choose(crit, p, obj, opt, dis, n=n, levels=levels, rw_disguised=rw)] += 1
    return out


CRITERIA_STUDIED = tuple(c for c in CRITERIA if c != "bootstrap")
PRICES = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 12.5)
"""Prices c of one effective parameter for the sensitivity table (2: the WIC; 5.0: hq and 12.5: bic at 2^18)."""
BIASES = (0.0, 8.1, 14.1, 20.7, RW_DISGUISE_BIAS, 40.0)
"""Thresholds of the RW rule ``N (1 - phi) < bias`` for its sensitivity table (0: no rule; 8.1 / 14.1 / 20.7:
the Dickey-Fuller 5% without a mean, 5% and 1% with a mean)."""


def price_shares(entry, cands, truth, n) -> list[float]:
    """Per price c of :data:`PRICES`: the share of replications whose choice by ``Q + c o / 2``
    (dominance, white- and RW-in-disguise rules applied) is the truth."""
    p = [count_params(c) for c in cands]
    names = [f"{i:04d}" for i in range(len(cands))]
    hits, reps = [0] * len(PRICES), 0
    for obj, opt, dis, rw in _records(entry, n):
        reps += 1
        for k, c in enumerate(PRICES):
            vals = dominance(p, obj, [q + 0.5 * c * o for q, o in zip(obj, opt, strict=True)])
            hits[k] += ranking(vals, p, names, dis, rw)[0] == truth
    return [h / reps for h in hits]


def report(cache: str) -> list[str]:
    """The tables; ``cache`` may name several files (comma-separated, e.g. of runs in parallel)."""
    data = {}
    for path in cache.split(","):
        data.update(_load(path))
    d = DEFAULT_CRITERION
    lines = [
        "# Model selection: which criterion finds the true model (Monte Carlo)",
        "",
        f"Machine: {next((e.get('machine') for e in data.values()), machine())}. f = {FREQ:g} Hz, diagonal "
        "weighting. Every replication fits the union of the candidates once (all its sub-models) and ranks the "
        "candidates by each criterion of `estimator.criteria` on the same fits (one Monte Carlo, every criterion). "
        "The dominance rule, the white-in-disguise rule (a GM with tau < 2 dt ranks last) and the RW-in-disguise "
        f"rule (a GM with N (1 - phi) < {RW_DISGUISE_BIAS:g}, i.e. tau > T / {RW_DISGUISE_BIAS:g}, ranks after every "
        "candidate without; `estimator.criteria.rw_in_disguise`) apply to every criterion. The binomial SE of a "
        "share p is sqrt(p (1 - p) / R): for p = 80%, 5.7% at R = 50 and 4% at R = 100.",
        "",
        f"The default criterion is `{d}`. A case counts towards the issue's 80% target only where the CRLB says "
        "every term of the truth is identifiable (every KF parameter's CRLB relative SD <= 50%).",
        "",
        "## Share of replications that chose the true model",
        "",
        "| case | N | candidates | CRLB: largest rel. SD | R | "
        + " | ".join(f"`{c}`" for c in CRITERIA_STUDIED)
        + f" | `{d}` without the RW rule | `{d}` +- SE | CRLB oracle at the `{d}` price | detectability per term at "
        f"the `{d}` price (z) | 80% |",
        "|---|---:|---|---:|---:|" + "---:|" * len(CRITERIA_STUDIED) + "---:|---:|---:|---|---|",
    ]
    detect = [
        "",
        "## Detectability: the CRLB's oracle test of each term's presence",
        "",
        "Per term of the truth, z = 1 / SD(log a), the CRLB's z of its variance-like amplitude a (WN, QN sigma2 or q2, "
        "GM sigma2, RW gamma2; 2 / SD(log mu^2) for DR), with the full model's information at the truth; and the power "
        "Phi(z - sqrt(c p_k)) + Phi(-z - sqrt(c p_k)) of the likelihood-ratio test that keeps the term where its "
        "drop of the objective exceeds the criterion's price c per parameter times the term's p_k parameters "
        "(`validation.study_selection.detectability`). A case whose weakest term has power below 80% cannot be "
        "expected to reach the issue's 80% with that criterion, whatever the estimator (an approximation: "
        "asymptotic, linear in log a; 80% needs z >= sqrt(c p_k) + 0.84, i.e. 3.1 for a one-parameter term at `hq`). "
        'In the main table, "all kept" is the product of the terms\' powers, the chance that every true term is kept '
        "if the tests were independent (two weak terms of 88% and 83% leave 73%); it ignores the spurious terms a "
        "criterion may add; like the powers it is an approximation, not a bound.",
        "",
        "| case | N | term | z | CRLB rel. SD of the KF amplitude | power at c = 2 (WIC) | power at `hq` | power at `bic` |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    detail = []
    sens = [
        "",
        "## Sensitivity: share of the truth chosen against the price c of one effective parameter",
        "",
        "The criterion `Q + c o / 2` (RW rule on); c = 2 is the WIC, 2 log log N = 5.05 the `hq` and log N = 12.5 "
        "the `bic` price at N = 2^18 (5.25 and 13.9 at 2^20).",
        "",
        "| case | " + " | ".join(f"c = {c:g}" for c in PRICES) + " |",
        "|---|" + "---:|" * len(PRICES),
    ]
    bias = [
        "",
        f"## Sensitivity: share of the truth chosen by `{d}` against the RW rule's threshold",
        "",
        "A GM is an RW in disguise where N (1 - phi) < b (tau > T / b for tau >> dt). b = 0: no rule; 8.1, 14.1 and "
        "20.7: the Dickey-Fuller normalised-bias critical values (5% without a mean, 5% and 1% with one); the "
        f"shipped rule is b = {RW_DISGUISE_BIAS:g}, the 95% quantile of N (1 - phi) of the GM that GMWM fits in place "
        "of the true RW (the WN+GM candidate of WN+RW, the WN+QN+GM of QN+WN+RW; see the null table below).",
        "",
        "| case | " + " | ".join(f"b = {b:g}" for b in BIASES) + " |",
        "|---|" + "---:|" * len(BIASES),
    ]
    for name, spec, kf, n, union in CASES:
        if name not in data:
            continue
        entry = data[name]
        reps = sum(len(b["objective"]) for b in entry["blocks"])
        cands = candidates_of(union)
        levels = max(int(n).bit_length() - 2, 0)
        tally = tallies(entry, cands, n, levels)
        names = ["+".join(c) for c in cands]
        truth = names.index("+".join(parse_candidates([spec])[0]))
        rel, which = case_crlb(spec, kf, n)
        secs = sum(b["seconds"] for b in entry["blocks"])
        share = tally[d][truth] / reps
        se = math.sqrt(share * (1 - share) / reps)
        off = tallies(entry, cands, n, levels, bias=0.0)[d][truth] / reps
        power, weakest = detection_power(spec, kf, n, price(d, n))
        terms = detectability(spec, kf, n, price(d, n))
        per_term = ", ".join(f"{k} {pw:.0%} (z {z:.1f})" for k, z, pw in terms)
        per_term += f"; all kept: {math.prod(pw for _, _, pw in terms):.0%}"  # as if the tests were independent
        detect += _detect_rows(name, spec, kf, n)
        verdict = "not identifiable (not counted)" if rel > 0.5 else ("met" if share >= 0.8 else "not met")
        if verdict == "not met" and power < 0.8:
            verdict = "not met: below the CRLB's detection limit"
        lines.append(
            f"| {name} | 2^{int(math.log2(n))} | sub-models of {'+'.join(union)} ({len(cands)}) | {rel:.1%} ({which}) | "
            f"{reps} | "
            + " | ".join(f"{tally[c][truth] / reps:.0%}" for c in CRITERIA_STUDIED)
            + f" | {off:.0%} | {share:.0%} +- {se:.1%} | {power:.0%} ({weakest}) | {per_term} | {verdict} |"
        )
        shown = [i for i, _ in enumerate(names) if any(tally[c][i] for c in CRITERIA_STUDIED)]
        detail += [
            "",
            f"### {name}: truth {spec} at N = 2^{int(math.log2(n))} ({n / FREQ / 60:.0f} min), R = {reps}, {secs:.0f} s",
            "",
            "| criterion | " + " | ".join(("**" + names[i] + "**") if i == truth else names[i] for i in shown) + " |",
            "|---|" + "---:|" * len(shown),
        ]
        for c in CRITERIA_STUDIED:
            detail.append(f"| `{c}` | " + " | ".join(str(tally[c][i]) for i in shown) + " |")
        sens.append(f"| {name} | " + " | ".join(f"{v:.0%}" for v in price_shares(entry, cands, truth, n)) + " |")
        bias.append(
            f"| {name} | "
            + " | ".join(f"{tallies(entry, cands, n, levels, bias=b)[d][truth] / reps:.0%}" for b in BIASES)
            + " |"
        )
    head = ["", "## Confusion tables (how many replications chose each candidate; the truth in bold)"]
    return lines + detect + sens + bias + null_table(data) + head + detail


def _detect_rows(name, spec, kf, n) -> list[str]:
    """The rows of the detectability table for one case: per term, z, the CRLB relative SD of its
    amplitude KF parameter (``sqrt_q``, QN's ``Q``, DR's ``omega``) and the power at three prices."""
    b = crlb(spec, FREQ, n, kf)
    rel = [float(v) for v in b.kf_rel_sd]
    keys = [(j, p) for j, t in enumerate(b.table()) for p in t]
    pw = {c: detectability(spec, kf, n, price(c, n)) for c in ("asymptotic", "hq", "bic")}
    rows = []
    for j, (kind, z, _) in enumerate(pw["hq"]):
        amp = next(r for (i, p), r in zip(keys, rel, strict=True) if i == j and p != "tau")
        rows.append(
            f"| {name} | 2^{int(math.log2(n))} | {kind} | {z:.1f} | {amp:.1%} | "
            + " | ".join(f"{pw[c][j][2]:.0%}" for c in ("asymptotic", "hq", "bic"))
            + " |"
        )
    return rows


def null_table(data) -> list[str]:
    """The spread of ``N (1 - phi_hat)`` of the GM that GMWM fits in place of a true RW: per case whose
    truth has an RW and no GM, the candidate with the RW replaced by a GM (its longest GM tau is
    recorded in every replication, chosen or not); the calibration of :data:`RW_DISGUISE_BIAS`."""
    out = [
        "",
        "## The GM in place of the true RW: the spread of N (1 - phi) (the RW rule's calibration)",
        "",
        "Per replication, the fit of the candidate with the truth's RW replaced by a GM (chosen or not); "
        "N (1 - phi) near 0 is a unit root. The Dickey-Fuller 5% point for the noise-free series' own AR(1) "
        f"estimate is 14.1; the rule uses b = {RW_DISGUISE_BIAS:g}, the 95% quantile of the first 100 draws (WN+RW and "
        "QN+WN+RW, 50 each; the harness's WN+RW and the further QN+WN+RW draws came after it was set).",
        "",
        "| case | stand-in | R (GM off its boundary) | median | 90% | 95% | share < 14.1 | share < b |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    pooled = []
    for name, spec, _, n, union in CASES:
        kinds = parse_candidates([spec])[0]
        if name not in data or "RW" not in kinds or "GM" in kinds:
            continue
        stand = "+".join(parse_candidates(["+".join("GM" if k == "RW" else k for k in kinds)])[0])
        names = ["+".join(c) for c in candidates_of(union)]
        if stand not in names:
            continue
        i = names.index(stand)
        taus = [t[i] for b in data[name]["blocks"] for t in b.get("gm_tau_max", [])]
        vals = sorted(n * -math.expm1(-1.0 / (FREQ * t)) for t in taus if t > 0)  # 0: the GM at its boundary
        if not vals:
            continue
        pooled += vals
        q = lambda v, a: v[min(len(v) - 1, int(a * len(v)))]  # noqa: E731
        out.append(
            f"| {name} | {stand} | {len(taus)} ({len(vals)}) | {q(vals, 0.5):.1f} | {q(vals, 0.9):.1f} | "
            f"{q(vals, 0.95):.1f} | "
            f"{sum(v < 14.1 for v in vals) / len(vals):.0%} | {sum(v < RW_DISGUISE_BIAS for v in vals) / len(vals):.0%} |"
        )
    if pooled:
        pooled.sort()
        k = 0.95 * len(pooled)
        out.append(
            f"| pooled | | {len(pooled)} | {pooled[len(pooled) // 2]:.1f} | {pooled[int(0.9 * len(pooled))]:.1f} | "
            f"{pooled[min(len(pooled) - 1, int(k))]:.1f} | {sum(v < 14.1 for v in pooled) / len(pooled):.0%} | "
            f"{sum(v < RW_DISGUISE_BIAS for v in pooled) / len(pooled):.0%} |"
        )
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["run", "report"])
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--cases", default=None, help="comma-separated case names (default all)")
    ap.add_argument("--cache", default=CACHE)
    ap.add_argument("--block", type=int, default=None, help=f"replications per compiled batch (default {BLOCK})")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if os.environ.get("GMWM_CACHE_DIR"):  # JAX's persistent compilation cache: a resumed run does not compile again
        jax.config.update("jax_compilation_cache_dir", os.environ["GMWM_CACHE_DIR"])
    if args.mode == "run":
        run(args.reps, args.cases.split(",") if args.cases else None, args.cache, args.block)
    else:
        text = "\n".join(report(args.cache)) + "\n"
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text)
        print(text)


if __name__ == "__main__":
    main()
