"""The CRLB and efficiency columns for the shipped recovery studies' existing results, without refitting.

``python -m validation.crlb_tables [NAME ...]`` reads ``results/studies/NAME/summary.csv`` (written by
``gmwm validate``), computes each parameter's Cramér-Rao relative SD at the study's rates and lengths
(:mod:`estimator.crlb`) and writes ``results/studies/NAME/crlb.md``: the relative RMSE measured for GMWM, the
CRLB, the efficiency ``CRLB^2 / MSE`` and whether the parameter is identifiable at all (CRLB relative SD
<= 50%). A fresh ``gmwm validate`` puts the same columns into summary.csv/summary.md themselves.

``python -m validation.crlb_tables --summary [NAME ...]`` restates a shipped study's summary.csv and
summary.md in the current layout (CRLB relative SD, efficiency and the CRLB verdict per row, the
"Recovered: k of n" line) from the same Monte Carlo draws, without refitting: the estimates,
convergence and boundary flags are read back from replications.csv (17 significant digits), the
coverage columns (which need the intervals, not stored per replication) and the fit times from the
old summary files. The recomputed bias and RMSE must equal the old summary.csv's to 1e-9 (checked),
so nothing but the new columns can change.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from sim.files import write_atomic

from .study import FreqResult, StudyResult, crlb_rel_sd, load_study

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


class RestatedResult(StudyResult):
    """A :class:`StudyResult` read back from replications.csv whose coverage figures come from the old
    summary.csv (``coverage``: ``{(freq, parameter): (coverage95, coverage95_se, interval_share)}``)."""

    def __init__(self, study, freqs, coverage):
        super().__init__(study, freqs)
        object.__setattr__(self, "coverage", coverage)

    def summaries(self):
        import dataclasses

        out = super().summaries()
        for freq, sums in out.items():
            fixed = []
            for s in sums:
                cov, se, share = self.coverage[(freq, f"{s.label}.{s.name}")]
                fixed.append(dataclasses.replace(s, coverage=cov, coverage_se=se, interval_share=share))
            out[freq] = fixed
        return out


def _float(v: str) -> float:
    return float(v) if v not in ("", "nan") else float("nan")


def restate(name: str) -> RestatedResult:
    """The study's result rebuilt from its shipped replications.csv (see the module docstring)."""
    import re

    study = load_study(name)
    folder = RESULTS / name
    params = study.parameters()
    comps = sorted({(i, label) for i, label, _, _ in params})
    rows = list(csv.DictReader((folder / "replications.csv").open()))
    old = list(csv.DictReader((folder / "summary.csv").open()))
    times = dict(re.findall(r"([0-9.]+) Hz: ([0-9.]+) ms", (folder / "summary.md").read_text().split("Fit time per")[-1]))
    freqs = []
    for freq in study.freqs:
        mine = [r for r in rows if float(r["freq"]) == float(freq)]
        est = [[float(r[f"{label}.{p}"]) for r in mine] for _, label, p, _ in params]
        edge = [[False] * len(study.ordered_terms()) for _ in mine]
        for k, r in enumerate(mine):
            for i, label in comps:
                edge[k][i] = r[f"{label}.at_boundary"] == "1"
        per_rep_s = float(times.get(f"{freq:g}", "nan")) / 1e3
        freqs.append(
            FreqResult(
                float(freq),
                int(mine[0]["n"]),
                est,
                [r["converged"] == "1" for r in mine],
                edge,
                [float(r["objective"]) for r in mine],
                per_rep_s * len(mine),
            )
        )
    coverage = {
        (float(r["freq"]), r["parameter"]): (
            _float(r["coverage95"]),
            _float(r["coverage95_se"]),
            _float(r["interval_share"]),
        )
        for r in old
    }
    res = RestatedResult(study, freqs, coverage)
    new = {(s_freq, f"{s.label}.{s.name}"): s for s_freq, sums in res.summaries().items() for s in sums}
    for r in old:  # the same draws: the old figures come back
        s = new[(float(r["freq"]), r["parameter"])]
        for col, v in (("bias", s.bias), ("rel_rmse", s.rmse), ("boundary_share", s.boundary)):
            if abs(float(r[col]) - v) > 1e-9 * (1 + abs(v)):
                raise ValueError(f"{name}: {r['parameter']} at {r['freq']} Hz: {col} {v!r} != summary.csv {r[col]}")
    return res


def write_restated(name: str) -> str:
    from .report import summary_csv, summary_markdown

    res = restate(name)
    write_atomic(RESULTS / name / "summary.csv", summary_csv(res))
    text = summary_markdown(res, figures=True)
    write_atomic(RESULTS / name / "summary.md", text)
    return text


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (``PROG: error: ...``, exit code 2), as the house's
    commands give them; ``--help`` prints the usage as usual."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def shipped_results() -> list[str]:
    """The studies with results to read: ``results/studies/NAME/summary.csv`` exists."""
    return sorted(p.name for p in RESULTS.iterdir() if (p / "summary.csv").is_file())


def parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="python -m validation.crlb_tables", description=__doc__.splitlines()[0])
    p.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help=f"studies under results/studies with a summary.csv (default all: {', '.join(shipped_results())})",
    )
    p.add_argument(
        "--summary",
        action="store_true",
        help="restate summary.csv and summary.md with the CRLB columns (from replications.csv) instead of writing crlb.md",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    shipped = shipped_results()
    for name in args.names:  # checked before any work: a misspelt name was skipped silently before
        if name not in shipped:
            p.error(f"unknown study {name!r}: expected one of {', '.join(shipped)} (results/studies/NAME/summary.csv)")
    for name in args.names or shipped:
        text = write_restated(name) if args.summary else table(name)
        if not args.summary:
            write_atomic(RESULTS / name / "crlb.md", text)
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
