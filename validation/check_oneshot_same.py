"""Check: the one-shot ``gmwm fit --json`` prints the same bytes in two trees, with an empty compile
cache (the traced path) and then warm (the stored executable), over several lengths, models and options.

    python -m validation.check_oneshot_same [--before REF|DIR] [--after REF|DIR] [--n 4096,100000,1000000]

Why: issue 18's "outputs unchanged" (``--json`` identical before and after). Each case is a fresh
cache folder per tree: one cold process, then one warm process; all four outputs must be equal.
The recordings are ``faces/stage_timer.py write``'s WN+RW gyro (seeded); the models fitted to them
include ones that do not fit (GM terms at their boundary), so that the notes and flags are compared
too. Prints one line per case and exits 1 when any differs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from validation.bench_cli import STAGE_TIMER, before_tree

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("WN+RW", []),
    ("WN+GM+RW", []),
    ("GM+GM", []),
    ("WN+RW", ["--robust"]),
    ("QN+WN+RW", ["--weighting", "full"]),
]


def _fit(tree: Path, file: Path, cache: Path, model: str, extra: list[str]) -> str:
    import os

    env = dict(os.environ, PYTHONPATH=str(tree), GMWM_CACHE_DIR=str(cache))
    argv = [sys.executable, "-m", "faces.cli", "fit", str(file), "--column", "gyro_x", "--freq", "100"]
    proc = subprocess.run(argv + ["--model", model, "--json", *extra], cwd=tree, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        return f"exit {proc.returncode}: {proc.stderr.strip()[-300:]}"
    return proc.stdout


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--before", default="9dda9cb")
    p.add_argument("--after", default=str(ROOT))
    p.add_argument("--n", default="4096,100000,1000000")
    args = p.parse_args(argv)
    bad = 0
    with tempfile.TemporaryDirectory(prefix="check_oneshot.") as tmp:
        tmp = Path(tmp)
        trees = {"before": before_tree(args.before, tmp), "after": before_tree(args.after, tmp, "after")}
        for n in (int(v) for v in args.n.split(",")):
            file = tmp / f"rec-{n}.csv"
            subprocess.run([sys.executable, "-P", str(STAGE_TIMER), "write", str(file), str(n), "18"], check=True)
            for i, (model, extra) in enumerate(CASES):
                outs = {}
                for name, tree in trees.items():
                    cache = tmp / f"cache-{name}-{n}-{i}"
                    outs[f"{name} cold"] = _fit(tree, file, cache, model, extra)
                    outs[f"{name} warm"] = _fit(tree, file, cache, model, extra)
                same = len(set(outs.values())) == 1
                bad += not same
                print(f"N = {n}, {model} {' '.join(extra)}: {'same bytes' if same else 'DIFFERENT'}", flush=True)
                if not same:
                    for k, v in outs.items():
                        print(f"  {k}: {v[:300]}")
    print("all the same" if not bad else f"{bad} case(s) differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
