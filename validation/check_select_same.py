"""Check: ``select`` with the default candidates gives the same answers in this tree as in a previous one.

    python -m validation.check_select_same [--base 4e93791] [--n 262144] [--seeds 20]
        [--truths WN+RW,WN+GM+RW,QN+WN+RW,WN+DR] [--base-results FILE] [--out results/check_select_same.md]

For every truth and seed, a series of ``--n`` samples is simulated and ``select`` ranks the 63 default
candidates (default criterion), in this tree and in ``--base`` (``git archive`` unpacked to a temporary
folder), each tree in its own subprocess that writes one JSON line per case as it goes (so a cut run
keeps its cases; ``--base-results`` reuses such a file of the base tree instead of recomputing it).
The check, per case: the same chosen model, and every candidate's GMWM objective no larger than the
base's plus 1e-9 relative (a faster search may find a lower optimum, never a higher one). Cases that
differ are listed with both figures. Exit status 1 when a case fails.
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

REL = 1e-9
TRUTHS = {
    "WN+RW": (100.0, [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}]),
    "WN+GM+RW": (100.0, [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-4, "tau": 30.0}, {"sqrt_q": 1e-4}]),
    "QN+WN+RW": (1000.0, [{"Q": 3.65e-3}, {"sqrt_q": 1e-4}, {"sqrt_q": 1.7e-4}]),
    "WN+DR": (50.0, [{"sqrt_q": 1e-3}, {"omega": 4.5e-5}]),
}

CHILD = r"""
import json, sys, time
import jax
import sim.imu_models  # noqa: float64 on
from sim.imu_models import NoiseModel
from estimator.selection import select
truths, n, seeds, out = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
with open(out, "a") as f:
    for name, (freq, kf) in truths.items():
        model = NoiseModel.from_continuous(name, kf, freq)
        for seed in range(seeds):
            x = model.simulate(jax.random.key(seed), n)
            t = time.perf_counter()
            s = select(x, freq)
            row = dict(truth=name, seed=seed, best=s.best, candidates=s.candidates, objective=s.objective,
                       wic=s.wic, seconds=time.perf_counter() - t)
            f.write(json.dumps(row) + "\n")
            f.flush()
"""


def run_tree(tree: Path, truths: dict, n: int, seeds: int, out: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-c", CHILD, json.dumps(truths), str(n), str(seeds), str(out)]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"select in {tree} failed:\n{proc.stderr[-3000:]}")


def load(path: Path) -> dict:
    rows = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows[(r["truth"], r["seed"])] = r
    return rows


def compare(old: dict, new: dict) -> tuple[list[str], list[str], dict]:
    """(failures, notes, summary): per common case, the chosen models and each candidate's objective."""
    fails, notes = [], []
    worst, lower, cases = -float("inf"), 0, 0
    for key in sorted(set(old) & set(new)):
        a, b = old[key], new[key]
        cases += 1
        assert a["candidates"] == b["candidates"]
        if a["best"] != b["best"]:
            fails.append(f"{key[0]} seed {key[1]}: chose {b['best']}, base chose {a['best']}")
        for name, qa, qb in zip(a["candidates"], a["objective"], b["objective"], strict=True):
            rel = (qb - qa) / max(abs(qa), 1e-300)
            worst = max(worst, rel)
            if qb > qa + REL * abs(qa):
                fails.append(f"{key[0]} seed {key[1]} {name}: objective {qb:.12g} > base {qa:.12g} (rel {rel:+.2e})")
            elif qb < qa - REL * abs(qa):
                lower += 1
                notes.append(f"{key[0]} seed {key[1]} {name}: objective {qb:.12g} < base {qa:.12g} (rel {rel:+.2e})")
    return fails, notes, dict(cases=cases, worst=worst, lower=lower)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", default="4e93791", help="the previous tree (a git revision)")
    p.add_argument("--n", type=int, default=2**18)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--truths", default=",".join(TRUTHS))
    p.add_argument("--base-results", default=None, help="JSON lines of the base tree from an earlier run")
    p.add_argument("--new-results", default=None, help="JSON lines of this tree from an earlier run")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    truths = {t: TRUTHS[t] for t in args.truths.split(",")}
    here = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.base_results is None:
            base = tmp / "base"
            base.mkdir()
            archive = subprocess.run(["git", "archive", args.base], cwd=here, capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            old_path = tmp / "base.jsonl"
            run_tree(base, truths, args.n, args.seeds, old_path)
        else:
            old_path = Path(args.base_results)
        if args.new_results is None:
            new_path = tmp / "new.jsonl"
            run_tree(here, truths, args.n, args.seeds, new_path)
        else:
            new_path = Path(args.new_results)
        old, new = load(old_path), load(new_path)
    fails, notes, summ = compare(old, new)
    t_old = sum(r["seconds"] for k, r in old.items() if k in new)
    t_new = sum(r["seconds"] for k, r in new.items() if k in old)
    lines = [
        f"# select, default candidates: this tree against {args.base}",
        "",
        f"N = {args.n:,}; truths {', '.join(truths)}; seeds 0..{args.seeds - 1}; {summ['cases']} cases compared "
        f"(63 candidates each). Chosen model and every candidate's objective (no larger than the base's + "
        f"{REL:g} relative).",
        "",
        f"- failures: {len(fails)}",
        f"- candidates with a lower objective than the base's: {summ['lower']}",
        f"- largest relative increase of an objective: {summ['worst']:+.2e}",
        f"- select time, all cases (first call of each process includes compilation; a shared machine): "
        f"base {t_old:.0f} s, this {t_new:.0f} s",
        "",
        *(["Failures:", "", *[f"- {f}" for f in fails], ""] if fails else []),
        *(["Lower objectives:", "", *[f"- {n}" for n in notes[:40]], ""] if notes else []),
        f"Command: `python -m validation.check_select_same {' '.join(argv if argv is not None else sys.argv[1:])}`",
        "",
    ]
    emit("\n".join(lines), args.out)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
