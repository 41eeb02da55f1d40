"""Benchmark: the one-shot ``gmwm fit`` command, whole process and per stage, before and after.

    python -m validation.bench_cli [--n 1048576] [--repeat 3] [--cold-repeat 1] [--before REF|DIR]
                                   [--out results/bench_cli.md]

Whole command: ``gmwm fit FILE --column gyro_x --freq 100 --model WN+RW --json`` on a seeded
WN+RW recording of N rows (columns time, gyro_x, gyro_y, written here as CSV), run as a
subprocess (``python -m faces.cli``) with this tree and with the tree *before* the speed-ups
(``--before``: a git ref, extracted with ``git archive`` into a temporary folder, or a folder).
Wall time and CPU time (user + sys of the child, from ``os.wait4``) are the medians of
``--repeat`` runs after one warm-up, before and after alternating, with a warm persistent cache
(JAX's compilation cache and, after, the store of compiled programs, :mod:`faces.programs`); the
empty-cache rows use a fresh cache folder for every run.

Per stage: the same work in a fresh subprocess, timed stage by stage: the Python start (spawn
to the first line), the imports (the CLI's parser, jax, the estimator), CSV parsing, the
conversion to a JAX array, loading or compiling the fit program, the fit itself and the output
(``to_dict`` and the JSON text). *Before* is the code path of the old tree (the csv module into a
Python list, ``jnp.asarray`` of the list, ``estimator.gmwm.fit`` traced in the process, which
loads from JAX's cache only after tracing and lowering); its "load or compile" is the first
fit call minus a second one.

The R peer (``gmwm()`` of the R package through ``Rscript``, CSV read included) is not installed
here: its figures are those measured on the same 2-core machine and quoted in issue 18 (4.9 s
CPU, 4.9 s wall at 2^20 rows), unless ``--r-cpu`` / ``--r-wall`` give others.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE_REF = "82c5f6f"  # the tree issue 18's speed-ups started from
COMMAND = ["fit", "{file}", "--column", "gyro_x", "--freq", "100", "--model", "WN+RW", "--json"]
R_CPU, R_WALL = 4.9, 4.9


def write_recording(path: Path, n: int, seed: int = 18) -> None:
    """A WN+RW gyro at 100 Hz (sqrt_q 1e-3 /sqrt(Hz) white noise, random walk), as CSV."""
    import numpy as np

    rng = np.random.default_rng(seed)
    x = 1e-2 * rng.standard_normal(n) + np.cumsum(1e-4 * rng.standard_normal(n))
    y = rng.standard_normal(n)
    np.savetxt(path, np.c_[np.arange(n) / 100.0, x, y], delimiter=",", header="time,gyro_x,gyro_y", comments="", fmt="%.9g")


def _run(tree: Path, file: Path, cache: Path) -> tuple[float, float, str]:
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = dict(os.environ, PYTHONPATH=str(tree), GMWM_CACHE_DIR=str(cache))
    argv = [sys.executable, "-m", "faces.cli"] + [a.format(file=file) for a in COMMAND]
    t = time.perf_counter()
    proc = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, cpu, proc.stdout


STAGE_SCRIPT = r"""
import json, sys, time
t_first = time.time()
stages, cpu = {}, {}
t = time.perf_counter()
c = time.process_time()
def lap(name):
    global t, c
    now, cnow = time.perf_counter(), time.process_time()
    stages[name] = now - t; cpu[name] = cnow - c; t, c = now, cnow
mode, file = sys.argv[1], sys.argv[2]
import faces.cli
faces.cli.build_parser()
from faces.fit_cmd import enable_compile_cache
enable_compile_cache()
import jax, jax.numpy as jnp
import estimator.gmwm
lap("imports (CLI parser, jax, estimator)")
if mode == "before":
    from faces.io import read_column
    values = read_column(file, "gyro_x")
    lap("CSV parsing")
    x = jnp.asarray(values)
    jax.block_until_ready(x)
    lap("conversion to a JAX array")
    r = estimator.gmwm.fit(x, "WN+RW", 100.0)
    jax.block_until_ready(r)
    first, cfirst = time.perf_counter() - t, time.process_time() - c
    t0, c0 = time.perf_counter(), time.process_time()
    r = estimator.gmwm.fit(x, "WN+RW", 100.0)
    jax.block_until_ready(r)
    run, crun = time.perf_counter() - t0, time.process_time() - c0
    stages["program: load from the store (or trace)"] = cpu["program: load from the store (or trace)"] = 0.0
    stages["trace + compile or cache load"], cpu["trace + compile or cache load"] = first - run, cfirst - crun
    stages["fit (execution)"], cpu["fit (execution)"] = run, crun
    how = "traced; JAX cache"
    t, c = time.perf_counter(), time.process_time()
else:
    from faces.io import read_column_array
    from faces import programs
    values = read_column_array(file, "gyro_x")
    lap("CSV parsing")
    x = jnp.asarray(values)
    f = jnp.asarray(100.0, dtype=jnp.float64)
    jax.block_until_ready(x)
    lap("conversion to a JAX array")
    opts = dict(robust=False, eff=0.6, weighting="diag", levels=None)
    program = lambda s, g: estimator.gmwm.fit(s, "WN+RW", g, **opts)
    compiled, how = programs.load_or_export(program, "estimator.gmwm.fit", ("WN+RW", tuple(sorted(opts.items()))), x, f)
    lap("program: load from the store (or trace)")
    r = compiled(x, f)
    jax.block_until_ready(r)
    first, cfirst = time.perf_counter() - t, time.process_time() - c
    t0, c0 = time.perf_counter(), time.process_time()
    r = compiled(x, f)
    jax.block_until_ready(r)
    run, crun = time.perf_counter() - t0, time.process_time() - c0
    stages["trace + compile or cache load"], cpu["trace + compile or cache load"] = first - run, cfirst - crun
    stages["fit (execution)"], cpu["fit (execution)"] = run, crun
    t, c = time.perf_counter(), time.process_time()
from faces.io import dumps
text = dumps(r.to_dict() | {"file": file, "column": "gyro_x"})
lap("output (to_dict, JSON)")
print(json.dumps({"t_first": t_first, "stages": stages, "cpu": cpu, "how": how}))
"""


def stage_run(mode: str, file: Path, cache: Path, tree: Path = ROOT) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), GMWM_CACHE_DIR=str(cache))
    t_spawn = time.time()
    proc = subprocess.run(
        [sys.executable, "-c", STAGE_SCRIPT, mode, str(file)], cwd=tree, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"stage script ({mode}) failed: {proc.stderr[-2000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["stages"] = {"Python start": res["t_first"] - t_spawn} | res["stages"]
    res["cpu"] = {"Python start": float("nan")} | res["cpu"]
    return res


def before_tree(spec: str, tmp: Path, name: str = "before") -> Path:
    """The folder ``spec``, or the git ref ``spec`` extracted into ``tmp / name``."""
    if Path(spec).is_dir():
        return Path(spec).resolve()
    dest = tmp / name
    dest.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", spec], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=2**20)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--cold-repeat", type=int, default=1)
    p.add_argument("--before", default=BEFORE_REF, help="git ref or folder of the tree before (default %(default)s)")
    p.add_argument("--after", default=str(ROOT), help="git ref or folder of the tree after (default: this tree)")
    p.add_argument("--r-cpu", type=float, default=R_CPU)
    p.add_argument("--r-wall", type=float, default=R_WALL)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from validation.files import emit

    with tempfile.TemporaryDirectory(prefix="bench_cli.") as tmp:
        tmp = Path(tmp)
        file = tmp / "wnrw.csv"
        write_recording(file, args.n)
        size_mb = file.stat().st_size / 1e6
        old = before_tree(args.before, tmp)
        trees = {"before": old, "after": before_tree(args.after, tmp, "after")}
        warm = {k: tmp / f"cache-{k}" for k in trees}
        outputs = {}
        for k, tree in trees.items():  # warm-up: fills the caches
            outputs[k] = _run(tree, file, warm[k])[2]
        same_json = json.loads(outputs["before"]) == json.loads(outputs["after"])
        same_text = outputs["before"] == outputs["after"]
        times = {k: [] for k in trees}
        for _ in range(args.repeat):
            for k, tree in trees.items():
                times[k].append(_run(tree, file, warm[k])[:2])
        cold = {k: [] for k in trees}
        for i in range(args.cold_repeat):
            for k, tree in trees.items():
                cold[k].append(_run(tree, file, tmp / f"cold-{k}-{i}")[:2])
        # both stage scripts run in the after tree (the before path's functions are still there)
        stages = {k: stage_run(k, file, warm[k], trees["after"]) for k in trees}

    after_name = args.after if args.after != str(ROOT) else "this tree"
    med = lambda xs, i: statistics.median(x[i] for x in xs)  # noqa: E731
    load = os.getloadavg()[0]
    lines = [
        f"# One-shot `gmwm fit` (N = {args.n} rows, CSV)",
        "",
        f"Command: `gmwm {' '.join(COMMAND).format(file='FILE')}`, a WN+RW recording of {args.n} rows "
        f"(3 columns, {size_mb:.0f} MB), run as a subprocess. Machine: "
        f"{platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}; load average "
        f"{load:.1f} at the end (a shared machine: the figures are upper bounds). Before = tree `{args.before}`, "
        f"after = `{after_name}`. Warm: medians of {args.repeat} runs after a warm-up, alternating; empty cache: "
        f"{args.cold_repeat} run(s) each with a fresh cache folder. R peer: `gmwm()` through `Rscript`, CSV read "
        f"included, {args.r_cpu:g} s CPU / {args.r_wall:g} s wall (quoted from issue 18, same machine; R is not "
        "installed here).",
        "",
        "| command | cache | wall [s] | CPU user+sys [s] | R CPU / CPU | R wall / wall |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for k in trees:
        for label, xs in (("warm", times[k]), ("empty", cold[k])):
            w, c = med(xs, 0), med(xs, 1)
            lines.append(f"| gmwm fit ({k}) | {label} | {w:.2f} | {c:.2f} | {args.r_cpu / c:.2f} | {args.r_wall / w:.2f} |")
    lines.append(f"| R gmwm() (quoted) | - | {args.r_wall:.2f} | {args.r_cpu:.2f} | 1 | 1 |")
    w_b, w_a = med(times["before"], 0), med(times["after"], 0)
    c_b, c_a = med(times["before"], 1), med(times["after"], 1)
    lines += [
        "",
        f"After against before (warm): {w_b / w_a:.1f}x less wall, {c_b / c_a:.1f}x less CPU. "
        f"`--json` output identical before and after: {'yes' if same_text else 'NO'} "
        f"(as parsed JSON: {'yes' if same_json else 'NO'}).",
        "",
        "Per stage (one fresh process each, warm cache; wall and CPU seconds of the process, all its threads):",
        "",
        "| stage | before wall [s] | after wall [s] | before CPU [s] | after CPU [s] |",
        "|---|---:|---:|---:|---:|",
    ]
    names = list(dict.fromkeys(list(stages["before"]["stages"]) + list(stages["after"]["stages"])))
    for name in names:
        b, a = stages["before"]["stages"].get(name), stages["after"]["stages"].get(name)
        cb, ca = stages["before"]["cpu"].get(name), stages["after"]["cpu"].get(name)
        lines.append(f"| {name} | {b:.3f} | {a:.3f} | {cb:.3f} | {ca:.3f} |")
    tot = {k: (sum(v["stages"].values()), sum(x for x in v["cpu"].values() if x == x)) for k, v in stages.items()}
    lines.append(
        f"| total | {tot['before'][0]:.3f} | {tot['after'][0]:.3f} | {tot['before'][1]:.3f} | {tot['after'][1]:.3f} |"
    )
    lines += ["", f"Fit program: before {stages['before']['how']}; after {stages['after']['how']}.", ""]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
