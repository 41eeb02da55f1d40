"""Benchmark: ``gmwm fit --ci bootstrap`` (issue 18, aim 5: B = 100, N = 1e6, WN+GM+RW, at most
10 s warm on the 2-core CPU), this tree against a previous one, in one run.

    python -m validation.bench_bootstrap_speed [--base 4e93791] [--n 1000000] [--b 100] [--seeds 0]
        [--repeat 1] [--out results/bench_bootstrap_speed.md]

Each tree runs in a fresh subprocess (``git archive BASE`` unpacked to a temporary folder for the
previous tree; this tree from its own root), the previous one first. In each: the WN+GM+RW gyro of
:mod:`validation.bench_bootstrap` (100 Hz, GM tau = 30 s) is simulated (key 0) and fitted, then
:func:`estimator.inference.bootstrap` runs with B replications: cold = the first call (tracing +
compilation + run, no persistent compile cache), warm = the best of ``--repeat`` further calls;
this tree also runs ``bootstrap(..., fast=False)`` (its old path) once warm. For every seed the
subprocess prints the B refitted KF links and the interval endpoints; the report gives the
speed-up (previous / this) and how far the answers moved: the largest difference of a replication's
refitted link between the trees (the same draws: any difference is the refit's), and of the
interval endpoints on the link scale in units of their Monte Carlo standard error ``se / sqrt(2 B)``
(the normal interval's endpoints are ``l_hat -/+ z se``, and ``se`` from B draws has a relative
standard error of ``1 / sqrt(2 B)``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from validation.files import emit

CHILD = r"""
import json, sys, time, inspect
import jax, jax.numpy as jnp
import sim.imu_models  # noqa: float64 on
from sim.imu_models import NoiseModel
from estimator.gmwm import fit
from estimator.inference import bootstrap
n, b, repeat, seeds = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), [int(s) for s in sys.argv[4].split(",")]
slow = sys.argv[5] == "1"
kf = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]  # validation.bench_bootstrap's WN+GM+RW
x = NoiseModel.from_continuous("WN+GM+RW", kf, 100.0).simulate(jax.random.key(0), n)
r = fit(x, "WN+GM+RW", 100.0)
cpu = [0.0]
def timed(fn, k):
    t = time.perf_counter(); out = jax.block_until_ready(fn()); cold = time.perf_counter() - t
    warm = float("inf")
    for _ in range(k):
        t = time.perf_counter(); c = time.process_time(); out = jax.block_until_ready(fn())
        if time.perf_counter() - t < warm:
            warm, cpu[0] = time.perf_counter() - t, time.process_time() - c
    return cold, warm, out
res = {"levels": r.wv.levels}
cold, warm, bs = timed(lambda: bootstrap(r, seeds[0], b).kf_links, repeat)
res.update(cold=cold, warm=warm, warm_cpu=cpu[0])
if slow and "fast" in inspect.signature(bootstrap).parameters:
    c2, w2, _ = timed(lambda: bootstrap(r, seeds[0], b, fast=False).kf_links, 1)
    res.update(slow_cold=c2, slow_warm=w2)
runs = []
for s in seeds:
    bs = bootstrap(r, s, b)
    iv = bs.intervals
    runs.append(dict(seed=s, links=bs.kf_links.tolist(), low=iv.kf_low.tolist(), high=iv.kf_high.tolist(),
                     se=iv.kf_se.tolist(), converged=float(jnp.mean(bs.converged)), p=float(bs.p_value)))
res["runs"] = runs
print("RESULT " + json.dumps(res))
"""


def run_tree(tree: Path, n: int, b: int, repeat: int, seeds: str, slow: bool = True) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), str(b), str(repeat), seeds, "1" if slow else "0"],
        cwd=tree,
        env=dict(os.environ, PYTHONPATH=str(tree)),
        capture_output=True,
        text=True,
        check=False,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"the bootstrap in {tree} failed:\n{proc.stderr[-3000:]}")


def compare(old: dict, new: dict, b: int) -> tuple[float, float]:
    """``(max |l*_old - l*_new|`` over replications and links, ``max |endpoint difference| / (se / sqrt(2B)))``
    on the log scale of the KF parameters."""
    d_link = max(abs(a - c) for ra, rc in zip(old["links"], new["links"], strict=True) for a, c in zip(ra, rc, strict=True))
    d_end = 0.0
    for key in ("low", "high"):
        for a, c, se in zip(old[key], new[key], old["se"], strict=True):
            d_end = max(d_end, abs(math.log(a) - math.log(c)) / (se / math.sqrt(2 * b)))
    return d_link, d_end


def cpu_of(res: dict) -> str:
    return f"{res['warm_cpu']:.1f}" if "warm_cpu" in res else "-"


def agreement(old_runs: list, new_runs: list, b: int) -> list[str]:
    """Where the two trees draw different series (this tree's innovations form, estimator.bootstrap_fast),
    the endpoints agree only in law: per KF parameter, the mean over seeds of ``log(se_new / se_old)`` and
    of each endpoint's log difference in units of ``se / sqrt(2B)``, with the standard error of that mean
    from the spread over seeds (``sd / sqrt(S)``) and their ratio ``z`` (|z| < 2 or so: no detectable
    difference). Two independent bootstraps differ per seed by about ``z_level sqrt(2)`` such units."""
    s = len(old_runs)
    if s < 2:
        return ["(one seed: no statistical comparison; pass several --seeds)", ""]
    rows = []
    k = len(old_runs[0]["se"])
    for j in range(k):
        cells = []
        for what in ("se", "low", "high"):
            d = []
            for ro, rn in zip(old_runs, new_runs, strict=True):
                unit = 1.0 if what == "se" else ro["se"][j] / math.sqrt(2 * b)
                d.append((math.log(rn[what][j]) - math.log(ro[what][j])) / unit)
            mean = sum(d) / s
            sd = math.sqrt(sum((v - mean) ** 2 for v in d) / (s - 1))
            se = sd / math.sqrt(s)
            cells.append(f"{mean:+.3f} +/- {se:.3f} (z = {mean / se if se > 0 else 0.0:+.1f})")
        rows.append(f"| {j} | " + " | ".join(cells) + " |")
    return [
        f"Agreement in law over {s} seeds (this tree minus previous; mean +/- its SE over seeds, z = mean / SE):",
        "",
        "| KF parameter | log(se ratio) | low endpoint [MC SE] | high endpoint [MC SE] |",
        "|---:|---:|---:|---:|",
        *rows,
        "",
    ]


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--base", default="4e93791", help="the previous tree (a git revision)")
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--b", type=int, default=100)
    p.add_argument("--seeds", default="0", help="comma-separated bootstrap keys whose answers are compared")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--no-slow", action="store_true", help="skip this tree's fast=False run")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    here = Path(__file__).resolve().parents[1]
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True).stdout.strip()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "archive", args.base], cwd=here, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        old = run_tree(base, args.n, args.b, args.repeat, args.seeds)
        new = run_tree(here, args.n, args.b, args.repeat, args.seeds, not args.no_slow)
    rows = []
    for ro, rn in zip(old["runs"], new["runs"], strict=True):
        d_link, d_end = compare(ro, rn, args.b)
        rows.append(
            f"| {ro['seed']} | {d_link:.1e} | {d_end:.2e} | {ro['converged']:.0%} / {rn['converged']:.0%} | "
            f"{ro['p']:.3f} / {rn['p']:.3f} |"
        )
    slow = f"{new['slow_warm']:.1f}" if "slow_warm" in new else "-"
    cpu_ratio = f"{old['warm_cpu'] / new['warm_cpu']:.2f}x" if "warm_cpu" in old and "warm_cpu" in new else "-"
    lines = [
        f"# Bootstrap speed (WN+GM+RW, B = {args.b}, N = {args.n:,}): this tree ({rev}) against {args.base}",
        "",
        f"{os.cpu_count()} CPU cores; load average {load0:.1f} at the start and {os.getloadavg()[0]:.1f} at the end "
        f"(a shared machine: upper bounds; the ratio compares two processes run one after the other). "
        f"Cold = first call of a fresh process (no persistent compile cache), warm = best of {args.repeat}.",
        "",
        "| tree | cold [s] | warm [s] | warm CPU (user+sys) [s] | warm speed-up | CPU ratio "
        "| this tree with `fast=False` warm [s] |",
        "|---|---:|---:|---:|---:|---:|---:|",
        f"| {args.base} | {old['cold']:.1f} | {old['warm']:.2f} | {cpu_of(old)} | 1.00x | 1.00x | |",
        f"| {rev} | {new['cold']:.1f} | {new['warm']:.2f} | {cpu_of(new)} | {old['warm'] / new['warm']:.2f}x "
        f"| {cpu_ratio} | {slow} |",
        "",
        "Answers, previous / this: the largest difference of a replication's refitted log KF parameter, and of an "
        "interval endpoint (log scale) in units of its Monte Carlo SE `se / sqrt(2B)` (small only where both trees "
        "draw the same series; otherwise see the agreement in law below).",
        "",
        "| seed | max refit link diff | max endpoint diff [MC SE] | converged | bootstrap GOF p |",
        "|---:|---:|---:|---:|---:|",
        *rows,
        "",
        *agreement(old["runs"], new["runs"], args.b),
        f"Command: `python -m validation.bench_bootstrap_speed {' '.join(argv if argv is not None else sys.argv[1:])}`",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
