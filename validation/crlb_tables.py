"""The CRLB and efficiency columns for the shipped recovery studies' existing results, without refitting.

``python -m validation.crlb_tables [NAME ...]`` reads ``results/studies/NAME/summary.csv`` (written by
``gmwm validate``), computes each parameter's Cramér-Rao relative SD at the study's rates and lengths
(:mod:`estimator.crlb`) and writes ``results/studies/NAME/crlb.md``: the relative RMSE measured for GMWM, the
CRLB, the efficiency ``CRLB^2 / MSE`` and whether the parameter is identifiable at all (CRLB relative SD
<= 50%). A fresh ``gmwm validate`` puts the same columns into summary.csv/summary.md themselves.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from sim.files import write_atomic

from .study import crlb_rel_sd, load_study

RESULTS = Path(__file__).resolve().parent.parent / "results" / "studies"


def table(name: str) -> str:
    study = load_study(name)
    rows = list(csv.DictReader((RESULTS / name / "summary.csv").open()))
    labels = [f"{label}.{p}" for _, label, p, _ in study.parameters()]
    lines = [
        f"# CRLB and efficiency: study `{name}`",
        "",
        "From the existing summary.csv (GMWM's relative RMSE) and `estimator.crlb` (Whittle information of the "
        "differences, QN as Gaussian). Efficiency = CRLB^2 / MSE; not identifiable (CRLB) = CRLB relative SD "
        "> 50%: no estimator can recover it at that length.",
        "",
        "| freq [Hz] | N | parameter | GMWM rel. RMSE | CRLB rel. SD | efficiency | verdict |",
        "|---:|---:|---|---:|---:|---:|---|",
    ]
    ok = crlb_out = total = 0
    by_freq: dict[tuple[float, int], dict[str, dict]] = {}
    for r in rows:
        by_freq.setdefault((float(r["freq"]), int(r["n"])), {})[r["parameter"]] = r
    for (freq, n), params in by_freq.items():
        bounds = crlb_rel_sd(study, freq, n)
        for label, b in zip(labels, bounds, strict=True):
            r = params[label]
            rmse = float(r["rel_rmse"])
            eff = b * b / (rmse * rmse) if rmse > 0 else float("nan")
            total += 1
            if b > 0.5:
                verdict = f"not identifiable (CRLB rel. SD {b:.0%} > 50%)"
                crlb_out += 1
            elif r["identifiable"] == "1" and r["passed"] == "1":
                verdict = "recovered"
                ok += 1
            else:
                verdict = "GMWM falls short of the CRLB"
            lines.append(f"| {freq:g} | {n:,} | {label} | {rmse:.3f} | {b:.3f} | {eff:.2f} | {verdict} |")
    lines[2:2] = [
        f"Recovered: {ok} of {total} parameters x frequencies; {crlb_out} not identifiable by the CRLB; "
        f"{total - ok - crlb_out} that the CRLB allows but GMWM did not recover.",
        "",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or sorted(p.name for p in RESULTS.iterdir() if p.is_dir())
    for name in names:
        if not (RESULTS / name / "summary.csv").is_file():
            continue
        text = table(name)
        write_atomic(RESULTS / name / "crlb.md", text)
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
