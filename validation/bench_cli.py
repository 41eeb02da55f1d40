"""Benchmark: the one-shot ``gmwm fit`` command, whole process and per stage, before and after.

    python -m validation.bench_cli [--n 1000000] [--repeat 3] [--cold-repeat 1] [--before REF|DIR]
                                   [--after REF|DIR] [--ml-dtypes DIR] [--out results/bench_cli.md]

Whole command: ``gmwm fit FILE --column gyro_x --freq 100 --model WN+RW --json`` on a seeded
WN+RW recording of N rows (columns time, gyro_x, gyro_y, written here as CSV), run as a
subprocess (``python -m faces.cli``) with this tree and with the tree *before* (``--before``, default
``4e93791``: a git ref, extracted with ``git archive`` into a temporary folder, or a folder), and,
with ``--ml-dtypes DIR``, the after tree once more with another ml_dtypes first on its path (the
effect of the pyproject pin ``ml_dtypes<0.7`` on a machine where 0.7.0 is still installed).
Wall time and CPU time (user + sys of the child, from ``getrusage``) are the medians of
``--repeat`` runs after one warm-up, the variants alternating, with a warm persistent cache
(JAX's compilation cache and the store of traced programs, :mod:`faces.programs`); the
empty-cache rows use a fresh cache folder for every run.

Per stage: the real command once more in a fresh subprocess per variant, timed at its own
progress stages (``faces.progress.Stages.step``, the same in both trees) after importing numpy,
jax and the packages first: Python start, numpy, jax, estimator and faces, the parser and checks,
the CSV parse, the fit (program load, compile-cache hit, execution, and in the after tree the KF
table and lag-one diagnostic inside the program) and the output.

Per stage, empty cache: the real command once more in a fresh subprocess per variant with a new
cache folder, timed by ``faces/cold_stage_timer.py`` (nested intervals: imports, the CSV parse, the
trace, the eager ``ci_factors``, the lowering, XLA's compile of the fit program and of the small eager
programs, the persistent cache's writes, the one-shot entry's store), with the programs XLA compiled.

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
BEFORE_REF = "4e93791"  # the tree before faces/oneshot.py (e66c87a: before the program store; 82c5f6f: before issue 18)
COMMAND = ["fit", "{file}", "--column", "gyro_x", "--freq", "100", "--model", "WN+RW", "--json"]
R_CPU, R_WALL = 4.9, 4.9


def write_recording(path: Path, n: int, seed: int = 18) -> None:
    """A WN+RW gyro at 100 Hz (sqrt_q 1e-3 /sqrt(Hz) white noise, random walk), as CSV: written by
    ``faces/stage_timer.py write`` (numpy's writer, at the edge where files are written)."""
    subprocess.run([sys.executable, "-P", str(STAGE_TIMER), "write", str(path), str(n), str(seed)], check=True)


def _run(tree: Path, file: Path, cache: Path, extra_path: str = "") -> tuple[float, float, str]:
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (extra_path, str(tree)) if p), GMWM_CACHE_DIR=str(cache))
    argv = [sys.executable, "-m", "faces.cli"] + [a.format(file=file) for a in COMMAND]
    t = time.perf_counter()
    proc = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall, cpu, proc.stdout


STAGE_TIMER = ROOT / "faces" / "stage_timer.py"  # run by path: the tree under test need not have it
STAGE_NAMES = {
    "import numpy": "Python start-up and numpy",
    "import jax (ml_dtypes, jaxlib)": "import jax (ml_dtypes, jaxlib)",
    "import estimator, faces (equinox, ...)": "import estimator, faces (equinox, ...)",
    "import faces": "import faces (a tree with faces/oneshot.py: no jax)",
    "reading": "CLI parser, checks",
    "fitting": "CSV parsing (numpy array)",
    "output": "fit: trace, lower, run (the rest of the fit)",  # faces/stage_timer.py's FIT_REST
    "end": "output (JSON object, text)",
}


def stage_run(file: Path, cache: Path, tree: Path, extra_path: str = "") -> dict:
    """One fresh process of the real command (``faces.cli.main``), timed between its own stages
    (``faces.progress.Stages.step``, the same in both trees): per stage the wall and CPU seconds
    (``time.process_time``: all the process's threads)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (extra_path, str(tree)) if p), GMWM_CACHE_DIR=str(cache))
    argv = [a.format(file=file) for a in COMMAND]
    t_spawn = time.time()
    proc = subprocess.run(
        [sys.executable, "-P", str(STAGE_TIMER), "time", *argv], cwd=tree, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"stage script failed: {proc.stderr[-2000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    marks = res["marks"]
    wall = {"Python start (spawn to first line)": res["t_first"] - t_spawn}
    cpu = {"Python start (spawn to first line)": float("nan")}
    for (_, t0, c0), (name, t1, c1) in zip(marks[:-1], marks[1:], strict=True):
        label = STAGE_NAMES.get(name, name)
        wall[label], cpu[label] = wall.get(label, 0.0) + t1 - t0, cpu.get(label, 0.0) + c1 - c0  # a stage may recur
    return {"wall": wall, "cpu": cpu} | {k: res.get(k) for k in ("scipy.linalg", "tqdm", "ml_dtypes", "jax")}


COLD_STAGE_TIMER = ROOT / "faces" / "cold_stage_timer.py"
FIT_PROGRAMS = ("jit_flat", "jit__fit_one", "jit_fit_report", "jit_call_exported")  # as in faces/cold_stage_timer.py


def cold_stage_run(file: Path, cache: Path, tree: Path, extra_path: str = "") -> dict:
    """One fresh process of the real command with an empty cache folder ``cache``, timed stage by
    stage (``faces/cold_stage_timer.py``: nested intervals, each to its innermost stage; XLA's
    compiles of the fit program and of the small eager programs apart): per stage the wall and CPU
    seconds, the programs XLA compiled, and the command's stdout."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (extra_path, str(tree)) if p), GMWM_CACHE_DIR=str(cache))
    argv = [a.format(file=file) for a in COMMAND]
    t_spawn = time.time()
    proc = subprocess.run(
        [sys.executable, "-P", str(COLD_STAGE_TIMER), *argv], cwd=tree, env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"cold stage script failed: {proc.stderr[-2000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    wall = {"Python start (spawn to first line)": res["t_first"] - t_spawn}
    cpu = {"Python start (spawn to first line)": float("nan")}
    for label, w, c in res["rows"]:
        if label != "end":
            wall[label], cpu[label] = w, c
    return {"wall": wall, "cpu": cpu, "compiles": res["compiles"], "stdout": res["stdout"]}


def before_tree(spec: str, tmp: Path, name: str = "before") -> Path:
    """The folder ``spec``, or the git ref ``spec`` extracted into ``tmp / name``."""
    if Path(spec).is_dir():
        return Path(spec).resolve()
    dest = tmp / name
    dest.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", spec], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _variants(args, tmp: Path) -> dict[str, tuple[Path, str]]:
    """``{label: (tree, extra PYTHONPATH)}``: before, after, and after with ``--ml-dtypes DIR``."""
    out = {"before": (before_tree(args.before, tmp), ""), "after": (before_tree(args.after, tmp, "after"), "")}
    if args.ml_dtypes:
        out["after, ml_dtypes<0.7"] = (out["after"][0], str(Path(args.ml_dtypes).resolve()))
    return out


def stage_table(stages: dict, variants) -> list[str]:
    """The per-stage markdown table: a row per stage (wall then CPU seconds of each variant; "-" where a
    variant has no such stage) and the totals."""
    lines = [
        "| stage | "
        + " | ".join(f"{k} wall [s]" for k in variants)
        + " | "
        + " | ".join(f"{k} CPU [s]" for k in variants)
        + " |",
        "|---|" + "---:|" * (2 * len(variants)),
    ]
    for name in dict.fromkeys(n for k in variants for n in stages[k]["wall"]):
        w = [stages[k]["wall"].get(name, float("nan")) for k in variants]
        c = [stages[k]["cpu"].get(name, float("nan")) for k in variants]
        lines.append(f"| {name} | " + " | ".join(f"{v:.3f}" if v == v else "-" for v in w + c) + " |")
    tot_w = [sum(stages[k]["wall"].values()) for k in variants]
    tot_c = [sum(v for v in stages[k]["cpu"].values() if v == v) for k in variants]
    lines.append("| total | " + " | ".join(f"{v:.3f}" for v in tot_w + tot_c) + " |")
    return lines


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10**6)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--cold-repeat", type=int, default=1)
    p.add_argument("--before", default=BEFORE_REF, help="git ref or folder of the tree before (default %(default)s)")
    p.add_argument("--after", default=str(ROOT), help="git ref or folder of the tree after (default: this tree)")
    p.add_argument(
        "--ml-dtypes",
        default=None,
        metavar="DIR",
        help="a folder holding another ml_dtypes (e.g. an unpacked 0.6.0 wheel), put first on the path of an "
        "extra 'after' variant: the figure of the pyproject pin ml_dtypes<0.7 before it is installed",
    )
    p.add_argument("--r-cpu", type=float, default=R_CPU)
    p.add_argument("--r-wall", type=float, default=R_WALL)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from validation.files import emit

    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_cli.") as tmp:
        tmp = Path(tmp)
        file = tmp / "wnrw.csv"
        write_recording(file, args.n)
        size_mb = file.stat().st_size / 1e6
        variants = _variants(args, tmp)
        warm = {k: tmp / f"cache-{i}" for i, k in enumerate(variants)}
        outputs = {}
        for k, (tree, extra) in variants.items():  # warm-up: fills the caches
            outputs[k] = _run(tree, file, warm[k], extra)[2]
        times = {k: [] for k in variants}
        for _ in range(args.repeat):  # alternating, so that the machine's load falls on all alike
            for k, (tree, extra) in variants.items():
                times[k].append(_run(tree, file, warm[k], extra)[:2])
        cold = {k: [] for k in variants}
        for i in range(args.cold_repeat):
            for k, (tree, extra) in variants.items():
                w, c, out = _run(tree, file, tmp / f"cold-{i}-{k.replace(' ', '_')}", extra)
                cold[k].append((w, c))
                outputs[f"{k}, empty cache {i}"] = out
        stages = {k: stage_run(file, warm[k], tree, extra) for k, (tree, extra) in variants.items()}
        cold_stages = {
            k: cold_stage_run(file, tmp / f"cold-stages-{k.replace(' ', '_')}", tree, extra)
            for k, (tree, extra) in variants.items()
        }
        same_text = len(set(outputs.values()) | {s["stdout"] for s in cold_stages.values()}) == 1
        same_json = all(json.loads(o) == json.loads(outputs["before"]) for o in outputs.values())

    after_name = args.after if args.after != str(ROOT) else "this tree"
    med = lambda xs, i: statistics.median(x[i] for x in xs)  # noqa: E731
    load = os.getloadavg()[0]
    lines = [
        f"# One-shot `gmwm fit` (N = {args.n} rows, CSV)",
        "",
        f"Command: `gmwm {' '.join(COMMAND).format(file='FILE')}`, a WN+RW recording of {args.n} rows "
        f"(3 columns, {size_mb:.0f} MB), run as a subprocess. Machine: "
        f"{platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}; load average "
        f"{load0:.1f} at the start, {load:.1f} at the end (a shared machine: the figures are upper bounds). "
        f"Before = tree `{args.before}`, after = `{after_name}`"
        + (f"; 'after, ml_dtypes<0.7' = the after tree with `{args.ml_dtypes}` first on the path" if args.ml_dtypes else "")
        + f". Warm: medians of {args.repeat} runs after a warm-up, the variants alternating; empty cache: "
        f"{args.cold_repeat} run(s) each with a fresh cache folder. R peer: `gmwm()` through `Rscript`, CSV read "
        f"included, {args.r_cpu:g} s CPU / {args.r_wall:g} s wall (quoted from issue 18, same machine; R is not "
        "installed here).",
        "",
        "| command | ml_dtypes | cache | wall [s] | CPU user+sys [s] | R CPU / CPU | R wall / wall |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for k in variants:
        for label, xs in (("warm", times[k]), ("empty", cold[k])):
            w, c = med(xs, 0), med(xs, 1)
            lines.append(
                f"| gmwm fit ({k}) | {stages[k]['ml_dtypes']} | {label} | {w:.2f} | {c:.2f} | "
                f"{args.r_cpu / c:.2f} | {args.r_wall / w:.2f} |"
            )
    lines.append(f"| R gmwm() (quoted) | - | - | {args.r_wall:.2f} | {args.r_cpu:.2f} | 1 | 1 |")
    lines.append("")
    for k in list(variants)[1:]:
        w_b, w_a = med(times["before"], 0), med(times[k], 0)
        c_b, c_a = med(times["before"], 1), med(times[k], 1)
        ce_b, ce_a = med(cold["before"], 1), med(cold[k], 1)
        lines.append(
            f"- {k} against before (warm): {w_b / w_a:.2f}x less wall, {c_b / c_a:.2f}x less CPU; empty cache: "
            f"{ce_b / ce_a:.2f}x less CPU; its empty-cache CPU is {ce_a / c_a:.1f}x its warm CPU."
        )
    lines += [
        f"- `--json` output identical in every variant and run (warm, empty cache, the stage processes): "
        f"{'yes' if same_text else 'NO'} "
        f"(as parsed JSON: {'yes' if same_json else 'NO'}).",
        "",
        "Per stage (one more fresh process each, warm cache, the real command timed at its own progress stages; "
        "wall and CPU seconds of the process, all its threads):",
        "",
    ]
    lines += stage_table(stages, variants)
    lines += [
        "",
        "Per stage, **empty cache** (one more fresh process each with a new cache folder, the real command timed "
        "by `faces/cold_stage_timer.py`: nested intervals, each second given to the innermost stage open then, "
        "so the rows add up; jax and the estimator imported first, as the command would import them):",
        "",
    ]
    lines += stage_table(cold_stages, variants)
    lines.append("")
    for k in variants:
        comp = cold_stages[k]["compiles"]
        fit_c = sum(c for n, _, c in comp if n.startswith(FIT_PROGRAMS))
        lines.append(
            f"- {k}: XLA compiled {len(comp)} programs in this process, {sum(c for _, _, c in comp):.2f} s CPU "
            f"({fit_c:.2f} s of it the fit program)."
        )
    warm_c, warm_w = med(times[list(variants)[-1]], 1), med(times[list(variants)[-1]], 0)
    cold_c, cold_w = med(cold[list(variants)[-1]], 1), med(cold[list(variants)[-1]], 0)
    lines.append(
        f"- Aim (issue 18, aim 1, empty cache at most 3x the warm aims: 4.5 s wall, 4.8 s CPU): "
        f"{list(variants)[-1]} {cold_w:.2f} s wall, {cold_c:.2f} s CPU "
        f"({cold_w / warm_w:.1f}x / {cold_c / warm_c:.1f}x its warm median): "
        f"{'met' if cold_w <= 4.5 and cold_c <= 4.8 else 'not met'} in this run."
    )
    lines += [
        "",
        "Imported by the process: "
        + "; ".join(
            f"{k}: scipy.linalg {'yes' if stages[k]['scipy.linalg'] else 'no'}, tqdm {'yes' if stages[k]['tqdm'] else 'no'}"
            + ("" if stages[k]["jax"] is None else f", jax {'yes' if stages[k]['jax'] else 'no'}")
            for k in variants
        )
        + ".",
        "",
    ]
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
