"""The studies' CRLB and efficiency columns, against the closed-form bound of white noise."""

import math

import pytest

from validation.report import summary_csv, summary_markdown
from validation.study import FreqResult, StudyResult, study_from_dict, summarize

WN = {"name": "t", "freqs": [100.0], "samples": 1024, "replications": 4, "terms": [{"kind": "WN", "sqrt_q": 2.0}]}


def test_crlb_and_efficiency_of_white_noise():
    """WN alone: CRLB rel. SD of sqrt_q = sqrt(1 / (2 (M - 1))), M = N - 1 (Whittle over M - 1 ordinates);
    efficiency = CRLB^2 / mean(e^2)."""
    st = study_from_dict(WN)
    fr = FreqResult(100.0, 1024, [[1.8, 2.2, 2.4, 1.6]], [True] * 4, [[False]] * 4, [1.0] * 4, 0.1)
    (s,) = summarize(st, fr)
    bound = math.sqrt(0.5 / 1022)
    assert s.crlb_rel_sd == pytest.approx(bound, rel=1e-9)
    assert s.efficiency == pytest.approx(bound**2 / (0.1 / 4), rel=1e-9)
    assert s.crlb_identifiable
    res = StudyResult(st, [fr])
    assert res.recovered() == (1, 0, 1)
    md = summary_markdown(res, figures=False)
    assert "CRLB rel. SD | efficiency" in md and "Recovered: 1 of 1" in md
    header, row = summary_csv(res).splitlines()[:2]
    assert header.endswith("crlb_rel_sd,efficiency,crlb_identifiable") and row.endswith(",1")


def test_not_identifiable_by_the_crlb():
    """A random walk far under the white noise at N = 1024 has CRLB rel. SD > 50%: reported as not
    identifiable by the CRLB, counted apart from GMWM's shortfalls."""
    st = study_from_dict({**WN, "terms": [{"kind": "WN", "sqrt_q": 1e-2}, {"kind": "RW", "sqrt_q": 1e-6}]})
    fr = FreqResult(100.0, 1024, [[1e-2] * 4, [0.0, 0.0, 3e-6, 0.0]], [True] * 4, [[False, True]] * 4, [1.0] * 4, 0.1)
    wn, rw = summarize(st, fr)
    assert wn.crlb_identifiable and not rw.crlb_identifiable and rw.crlb_rel_sd > 0.5
    res = StudyResult(st, [fr])
    assert res.recovered() == (1, 1, 2)
    assert "not identifiable (CRLB rel. SD" in summary_markdown(res, figures=False)


def test_every_shipped_study_table_has_the_crlb_columns():
    """results/studies/*/summary.{csv,md} carry the CRLB relative SD, the efficiency and the verdict
    (issue 17's Done-when); no rerun: only a file check."""
    import csv

    from validation.crlb_tables import RESULTS

    folders = sorted(p for p in RESULTS.iterdir() if (p / "summary.csv").is_file())
    assert folders
    for folder in folders:
        rows = list(csv.DictReader((folder / "summary.csv").open()))
        assert rows and all(r["crlb_rel_sd"] and r["efficiency"] and r["crlb_identifiable"] in "01" for r in rows), folder
        md = (folder / "summary.md").read_text()
        assert "| CRLB rel. SD | efficiency | check |" in md and "Recovered: " in md, folder


def test_restating_a_shipped_study_reproduces_its_figures():
    """validation.crlb_tables.restate reads back replications.csv: bias and RMSE equal the shipped
    summary.csv's (restate raises otherwise) and the new columns equal a fresh summarize()."""
    import csv

    from validation.crlb_tables import RESULTS, restate

    res = restate("quick")
    shipped = {(float(r["freq"]), r["parameter"]): r for r in csv.DictReader((RESULTS / "quick" / "summary.csv").open())}
    for freq, sums in res.summaries().items():
        for s in sums:
            r = shipped[(freq, f"{s.label}.{s.name}")]
            assert float(r["crlb_rel_sd"]) == pytest.approx(s.crlb_rel_sd, rel=1e-12)
            assert float(r["coverage95"]) == pytest.approx(s.coverage, rel=1e-12)
