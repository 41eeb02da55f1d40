"""Benchmark: peak resident memory of the one-shot commands on long recordings, before and after.

    python -m validation.bench_memory [--n 10000000] [--before REF|DIR] [--out results/bench_memory.md]

Runs ``gmwm wv FILE --column gyro_x --json`` and ``gmwm fit FILE --column gyro_x --freq 100
--model WN+RW --json`` as subprocesses on a seeded N-row CSV (columns time, gyro_x, gyro_y, as
in :mod:`validation.bench_cli`), each with the tree before (``--before``, default ``4e93791``, as
bench_cli) and with this tree, and reads each child's peak RSS
(``ru_maxrss`` from ``os.wait4``, the same figure as ``/usr/bin/time -v``). The aim (issue 18):
at most 1.5 GB at N = 1e7. The figure per 1e6 samples is the peak divided by N / 1e6 (it
includes the interpreter and JAX, about 0.3 GB, so it overstates the per-sample cost at small N).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from validation.bench_cli import BEFORE_REF, ROOT, before_tree, write_recording

COMMANDS = {
    "wv": ["wv", "{file}", "--column", "gyro_x", "--json"],
    "fit": ["fit", "{file}", "--column", "gyro_x", "--freq", "100", "--model", "WN+RW", "--json"],
}


def peak_rss(tree: Path, argv: list[str], cache: Path) -> tuple[float, float, str]:
    """(peak RSS in GB, wall s, stdout) of one ``gmwm`` process."""
    env = dict(os.environ, PYTHONPATH=str(tree), GMWM_CACHE_DIR=str(cache))
    t = time.perf_counter()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "faces.cli", *argv], cwd=tree, env=env, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t
        out.seek(0)
        err.seek(0)
        text, errors = out.read().decode(), err.read().decode()
    if proc.returncode != 0:
        raise RuntimeError(f"gmwm {' '.join(argv)} failed ({proc.returncode}): {errors[-2000:]}")
    return usage.ru_maxrss * 1024 / 1e9, wall, text  # ru_maxrss is in KiB on Linux


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10_000_000)
    p.add_argument("--before", default=BEFORE_REF, help="git ref or folder of the tree before (default %(default)s)")
    p.add_argument("--after", default=str(ROOT), help="git ref or folder of the tree after (default: this tree)")
    p.add_argument("--commands", default="wv,fit")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    from validation.files import emit

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_memory.") as tmp:
        tmp = Path(tmp)
        file = tmp / "rec.csv"
        write_recording(file, args.n)
        size_mb = file.stat().st_size / 1e6
        trees = {"before": before_tree(args.before, tmp), "after": before_tree(args.after, tmp, "after")}
        for name in args.commands.split(","):
            cmd = [a.format(file=file) for a in COMMANDS[name]]
            res = {}
            for k, tree in trees.items():
                peak_rss(tree, cmd, tmp / f"cache-{k}")  # warm the caches: the figure is a warm run's
                res[k] = peak_rss(tree, cmd, tmp / f"cache-{k}")
            same = json.loads(res["before"][2]) == json.loads(res["after"][2])
            rows.append((name, res, same))
    lines = [
        f"# Peak memory of the one-shot commands (N = {args.n:,} rows, CSV)",
        "",
        f"A seeded WN+RW recording of {args.n:,} rows (3 columns, {size_mb:.0f} MB); each command a subprocess, "
        f"warm caches, peak RSS from `os.wait4` (as `/usr/bin/time -v`). Machine: {platform.machine()}, "
        f"{os.cpu_count()} CPU cores (shared: the wall times are upper bounds). Before = tree `{args.before}`. "
        "Aim: at most 1.5 GB at 1e7.",
        "",
        "| command | peak RSS before [GB] | peak RSS after [GB] | after per 1e6 samples [GB] | wall before [s] | "
        "wall after [s] | JSON identical |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, res, same in rows:
        b, a = res["before"], res["after"]
        lines.append(
            f"| gmwm {name} | {b[0]:.2f} | {a[0]:.2f} | {a[0] / (args.n / 1e6):.3f} | {b[1]:.1f} | "
            f"{a[1]:.1f} | {'yes' if same else 'NO'} |"
        )
    lines.append("")
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
