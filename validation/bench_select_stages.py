"""Benchmark: where a warm ``select`` (63 default candidates) spends its time, stage by stage, this tree
against a previous one in one run.

    python -m validation.bench_select_stages [--base 4e93791] [--n 1000000] [--repeat 1]
        [--out results/bench_select_speed.md]

Stages (each its own compiled call, timed warm: the best of ``--repeat`` calls after a first, compiling
one): the wavelet variance; the pilot covariance of the union (the weighting); the union's fit (every
one of its 127 sub-models, ``estimator.gmwm.solve_submodels``, with select's Levenberg-Marquardt,
``estimator.selection.select_lm``); the pick of each candidate's fit; the
64 covariances (63 candidates and the union, ``estimator.inference.model_covariances``); the
candidates' criteria; and the whole ``select`` call (its own compiled programs, so its total is the
user's figure). Each tree runs in a fresh subprocess (``git archive BASE`` unpacked to a temporary
folder), the base first; the report gives each stage's seconds in both and the ratio base / this.
The series is ``validation.bench_select``'s WN+GM+RW truth at 100 Hz (seed 18), as in
``validation.bench_against_tree``. Aim (issue 18): the whole warm select at most 10 s at N = 1e6 on
the 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from validation.files import emit

STAGES = ["wv", "pilot_cov", "solve_submodels", "pick", "cand_covs", "criteria", "select_total"]

CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp
import sim.imu_models  # noqa: float64 on
from sim.imu_models import PROCESSES, NoiseModel
from estimator import selection as S
from estimator.gmwm import pilot_covariance, solve_submodels, whitening
from estimator.inference import model_covariances
from estimator.layout import layout_of
from estimator.wavelet_variance import wavelet_variance
n, repeat = int(sys.argv[1]), int(sys.argv[2])
kf = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]
x = jax.block_until_ready(NoiseModel.from_continuous("WN+GM+RW", kf, 100.0).simulate(jax.random.key(18), n))
cands = S.default_candidates()
union = S.union_of(cands)
layout = layout_of(union)
eq = jnp.asarray(S.equivalent_masks(union, cands))
counts_t = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
counts = jnp.asarray(counts_t)
trend = tuple(i for i, cnt in enumerate(counts_t) if any(c and PROCESSES[k].linear_trend for k, c in zip(PROCESSES, cnt)))
full = jnp.ones(layout.n_components)
wv_j = jax.jit(lambda x: wavelet_variance(x))
pilot_j = jax.jit(lambda nu, tau: whitening(pilot_covariance(layout, nu, tau, n, 1.0), "diag"))
lm = getattr(S, "select_lm", lambda layout: "optimistix")(layout)  # select's own LM (a tree before issue 18's: optimistix)
solve_j = jax.jit(lambda nu, tau, w: solve_submodels(nu, tau, w, layout, 4, 64, 1e-8, lm=lm))
pick_j = jax.jit(lambda u, o, nu, tau, w: S.pick_fits(layout, u, o, nu, tau, w, eq, counts))
cov_j = jax.jit(lambda u_c, m_c, u_full, nu: model_covariances(
    layout, jnp.vstack([u_c, u_full[None]]), jnp.vstack([m_c, full[None]]), nu, n, 1.0, trend_rows=trend + (len(cands),)))
crit_j = jax.jit(lambda u_c, o_c, m_c, covs, nu, tau, w: S.candidate_criteria(
    u_c, o_c, m_c, covs[:-1], covs[-1], nu, tau, w, jnp.float64(100.0), layout, 0.95))
def timed(name, fn, t):
    best = float("inf")
    for i in range(repeat + 1):
        t0 = time.perf_counter(); out = jax.block_until_ready(fn()); dt = time.perf_counter() - t0
        if i:
            best = min(best, dt)
    t[name] = best
    return out
t = {}
wv = timed("wv", lambda: wv_j(x), t)
w = timed("pilot_cov", lambda: pilot_j(wv.nu2, wv.scales), t)
core = timed("solve_submodels", lambda: solve_j(wv.nu2, wv.scales, w), t)
u_c, o_c, m_c = timed("pick", lambda: pick_j(core.u, core.objective, wv.nu2, wv.scales, w), t)
covs = timed("cand_covs", lambda: cov_j(u_c, m_c, core.u[-1], wv.nu2), t)
timed("criteria", lambda: crit_j(u_c, o_c, m_c, covs, wv.nu2, wv.scales, w), t)
sel = timed("select_total", lambda: S.select(x, 100.0), t)
print("RESULT " + json.dumps(dict(t=t, best=sel.best, objective=sel.objective,
                                  steps=[int(v) for v in core.num_steps.tolist()])))
"""


def run_tree(tree: Path, n: int, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), str(repeat)], cwd=tree, env=env, capture_output=True, text=True, check=False
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"the stages in {tree} failed:\n{proc.stderr[-3000:]}")


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", default="4e93791", help="the previous tree (a git revision)")
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain"], cwd=here, capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "archive", args.base], cwd=here, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        old = run_tree(base, args.n, args.repeat)
        load_mid = os.getloadavg()[0]
        new = run_tree(here, args.n, args.repeat)
    rel = max(
        (abs(a - b) / max(abs(a), abs(b), 1e-300) for a, b in zip(old["objective"], new["objective"], strict=True)),
        default=0.0,
    )
    rows = [f"| {s} | {old['t'][s]:.2f} | {new['t'][s]:.2f} | {old['t'][s] / max(new['t'][s], 1e-9):.2f}x |" for s in STAGES]
    lines = [
        f"# select stages at N = {args.n:,}: this tree ({rev}{', with uncommitted changes' if dirty else ''}) "
        f"against {args.base}",
        "",
        f"{os.cpu_count()} CPU cores; load average {load_mid:.1f} between the runs and {os.getloadavg()[0]:.1f} at the "
        f"end (a shared machine: upper bounds). Warm = best of {args.repeat} after a compiling call, in-process.",
        "",
        f"| stage | {args.base} [s] | this [s] | speed-up |",
        "|---|---:|---:|---:|",
        *rows,
        "",
        f"Chosen: {old['best']} / {new['best']}; candidates' objectives max rel diff {rel:.1e}. Union's LM steps "
        f"(best start of each of the {len(new['steps'])} sub-models): max {max(old['steps'])} / {max(new['steps'])}.",
        "",
        f"Command: `python -m validation.bench_select_stages {' '.join(argv if argv is not None else sys.argv[1:])}`",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
