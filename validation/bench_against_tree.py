"""Benchmark: the waits of issue 18 (``select`` with the default candidates, a parametric
bootstrap, a ``fit_many`` batch against a Python loop), this tree against a previous one, in one run.

    python -m validation.bench_against_tree [--base e66c87a] [--cases select,bootstrap,many]
        [--n-select 1000000] [--n-boot 1000000] [--b-boot 100] [--n-many 131072] [--b-many 200]
        [--repeat 1] [--out results/bench_g18.md]

Each case runs in a fresh subprocess per tree (``git archive BASE`` unpacked to a temporary folder
for the previous tree; this tree from its own root), the two trees alternating, so both see the
same machine. In each subprocess: cold = the first call (tracing + XLA compilation + run, no
persistent compile cache), warm = the best of ``--repeat`` further calls. The subprocess prints one
JSON line with the timings and the answers (chosen model and every candidate's objective; the
bootstrap's standard errors; the batch's objectives), and the report gives the ratio
previous / this and the largest relative difference of the answers between the trees.
Aims (issue 18, 2-core CPU): select at most 10 s warm at N = 1e6; bootstrap (B = 100, N = 1e6,
WN+GM+RW) at most 10 s warm; fit_many not slower than the loop of single fits.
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

CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp
import sim.imu_models  # noqa: float64 on
from sim.imu_models import NoiseModel
case, n, b, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
def timed(fn):
    t = time.perf_counter(); out = jax.block_until_ready(fn()); cold = time.perf_counter() - t
    warm = float("inf")
    for _ in range(repeat):
        t = time.perf_counter(); out = jax.block_until_ready(fn()); warm = min(warm, time.perf_counter() - t)
    return cold, warm, out
res = {"case": case}
if case == "select":
    from estimator.selection import select
    kf = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]  # validation.bench_select's truth
    truth = NoiseModel.from_continuous("WN+GM+RW", kf, 100.0)
    x = truth.simulate(jax.random.key(18), n)
    cold, warm, sel = timed(lambda: select(x, 100.0))
    res.update(cold=cold, warm=warm, best=sel.best, answers=[float(v) for v in sel.objective], candidates=sel.candidates)
elif case == "bootstrap":
    from estimator.gmwm import fit
    from estimator.inference import bootstrap
    truth = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)
    x = truth.simulate(jax.random.key(0), n)
    r = fit(x, "WN+GM+RW", 400.0)
    cold, warm, bs = timed(lambda: bootstrap(r, 0, b))
    res.update(cold=cold, warm=warm, answers=[float(v) for v in bs.intervals.kf_se] + [float(v) for v in bs.objective],
               converged=float(jnp.mean(bs.converged)))
else:
    from estimator.gmwm import fit, fit_many
    truth = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 1e-3}], 400.0)
    xs = jax.jit(jax.vmap(lambda k: truth.simulate(k, n)))(jax.random.split(jax.random.key(0), b))
    cold, warm, r = timed(lambda: fit_many(xs, "WN+GM+RW", 400.0))
    loop = min(20, b)
    fit(xs[0], "WN+GM+RW", 400.0)
    t = time.perf_counter()
    for i in range(loop):
        jax.block_until_ready(fit(xs[i], "WN+GM+RW", 400.0).objective)
    per = (time.perf_counter() - t) / loop
    res.update(cold=cold, warm=warm, loop_per_fit=per, batch_per_fit=warm / b, answers=[float(v) for v in r.objective],
               converged=float(jnp.mean(r.converged)))
print("RESULT " + json.dumps(res))
"""


def run_case(tree: Path, case: str, n: int, b: int, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, case, str(n), str(b), str(repeat)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{case} in {tree} failed:\n{proc.stderr[-3000:]}")


def max_rel(a: list[float], b: list[float]) -> float:
    out = 0.0
    for x, y in zip(a, b, strict=True):
        if x == y:
            continue
        out = max(out, abs(x - y) / max(abs(x), abs(y), 1e-300))
    return out


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--base", default="e66c87a", help="the previous tree (a git revision)")
    p.add_argument("--cases", default="select,bootstrap,many")
    p.add_argument("--n-select", type=int, default=1_000_000)
    p.add_argument("--n-boot", type=int, default=1_000_000)
    p.add_argument("--b-boot", type=int, default=100)
    p.add_argument("--n-many", type=int, default=2**17)
    p.add_argument("--b-many", type=int, default=200)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain"], cwd=here, capture_output=True, text=True).stdout.strip())
    sizes = {"select": (args.n_select, 0), "bootstrap": (args.n_boot, args.b_boot), "many": (args.n_many, args.b_many)}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "archive", args.base], cwd=here, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        for case in args.cases.split(","):
            n, b = sizes[case]
            old = run_case(base, case, n, b, args.repeat)
            new = run_case(here, case, n, b, args.repeat)
            note = f"answers max rel diff {max_rel(old['answers'], new['answers']):.1e}"
            if case == "select":
                note += f"; chosen {old['best']} / {new['best']}"
            if case == "many":
                note += (
                    f"; per fit: batch {old['batch_per_fit'] * 1e3:.1f} / {new['batch_per_fit'] * 1e3:.1f} ms, "
                    f"loop {old['loop_per_fit'] * 1e3:.1f} / {new['loop_per_fit'] * 1e3:.1f} ms; batch vs loop "
                    f"{old['loop_per_fit'] / old['batch_per_fit']:.2f}x / {new['loop_per_fit'] / new['batch_per_fit']:.2f}x"
                )
            label = {
                "select": f"select, default candidates, N = {n:,}",
                "bootstrap": f"bootstrap WN+GM+RW, B = {b}, N = {n:,}",
            }
            label["many"] = f"fit_many WN+GM+RW, B = {b}, N = {n:,}"
            rows.append(
                f"| {label[case]} | {old['cold']:.1f} | {new['cold']:.1f} | {old['warm']:.2f} | {new['warm']:.2f} | "
                f"{old['warm'] / new['warm']:.2f}x | {note} |"
            )
            print(rows[-1], flush=True)
    lines = [
        f"# Issue 18 waits: this tree ({rev}{', with uncommitted changes' if dirty else ''}) against {args.base}",
        "",
        f"{os.cpu_count()} CPU cores; load average {os.getloadavg()[0]:.1f} at the end (a shared machine: upper "
        f"bounds; the ratio compares two runs made one after the other). Cold = first call of a fresh process "
        f"(no persistent compile cache), warm = best of {args.repeat}. Each cell: previous / this.",
        "",
        f"| case | cold {args.base} [s] | cold this [s] | warm {args.base} [s] | warm this [s] | warm speed-up | answers |",
        "|---|---:|---:|---:|---:|---:|---|",
        *rows,
        "",
        f"Command: `python -m validation.bench_against_tree {' '.join(argv if argv is not None else sys.argv[1:])}`",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
