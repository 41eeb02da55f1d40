"""Regression testing of the estimator: re-run a fixed-seed study and compare its accuracy with a
committed summary (``tests/golden/quick.json``).

A parameter regresses at a frequency when its relative RMSE got worse beyond Monte Carlo noise:

    RMSE_new - RMSE_golden > Z * sqrt(SE_new^2 + SE_golden^2),   Z = 3,

with the delta-method standard errors of :mod:`validation.study` (treating the two runs as
independent, which is conservative: with the same seeds their errors are positively correlated).
Its boundary and convergence shares are compared too (worse by more than 3 binomial SEs). A
parameter that was identifiable and no longer is, is a regression as well.

    python -m validation.regression            # compare, exit 1 on a regression
    python -m validation.regression --update   # rewrite the golden summary (after a reviewed change)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from sim.files import write_atomic

from .study import StudyResult, load_study, run_study

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "golden" / "quick.json"
Z = 3.0


def golden_summary(res: StudyResult) -> dict:
    out = {
        "study": res.study.name,
        "model": res.study.model,
        "seed": res.study.seed,
        "replications": res.study.replications,
        "parameters": {},
    }
    for freq, sums in res.summaries().items():
        for s in sums:
            out["parameters"][f"{s.label}.{s.name}@{freq:g}"] = {
                "rmse": s.rmse,
                "rmse_se": s.rmse_se,
                "bias": s.bias,
                "bias_se": s.bias_se,
                "boundary": s.boundary,
                "converged": s.converged,
                "identifiable": s.identifiable,
            }
    return out


def compare(new: dict, golden: dict, z: float = Z) -> list[str]:
    """The regressions of ``new`` against ``golden`` (both from :func:`golden_summary`), as sentences."""
    problems = []
    reps = golden["replications"]
    for key, g in golden["parameters"].items():
        n = new["parameters"].get(key)
        if n is None:
            problems.append(f"{key}: missing from the new run")
            continue
        limit = z * math.sqrt(n["rmse_se"] ** 2 + g["rmse_se"] ** 2)
        if n["rmse"] - g["rmse"] > limit:
            problems.append(
                f"{key}: relative RMSE {n['rmse']:.4f} vs golden {g['rmse']:.4f} (worse by more than {z:g} SE = {limit:.4f})"
            )
        for share, worse in (("boundary", 1), ("converged", -1)):
            p = min(max(g[share], 1 / reps), 1 - 1 / reps)
            se = math.sqrt(p * (1 - p) / reps)
            if worse * (n[share] - g[share]) > z * se * math.sqrt(2):
                problems.append(f"{key}: {share} share {n[share]:.3f} vs golden {g[share]:.3f}")
        if g["identifiable"] and not n["identifiable"]:
            problems.append(f"{key}: was identifiable, no longer is")
    return problems


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--update", action="store_true", help="rewrite the golden summary")
    p.add_argument("--study", default="quick")
    p.add_argument("--golden", default=str(GOLDEN))
    args = p.parse_args(argv)
    res = run_study(load_study(args.study), progress=True)
    new = golden_summary(res)
    if args.update:
        write_atomic(args.golden, json.dumps(new, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.golden}")
        return 0
    problems = compare(new, json.loads(Path(args.golden).read_text()))
    for line in problems:
        print(line)
    print("no regression" if not problems else f"{len(problems)} regression(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
