"""Pins what ``gmwm fit`` / ``gmwm select`` and the app's Summary produce on a small fixed-seed input:
the JSON objects (keys in order, value types, values to 1e-12 relative) and the printed tables (exactly),
so that a refactor of the report layer can be shown to change nothing.

The golden file ``tests/golden/cli_report.json`` was written by the code before that refactor
(``GMWM_WRITE_REPORT_GOLDEN=1 pytest tests/faces/test_report_pin.py`` rewrites it: only do so for a
deliberate change of the schema or of the estimator, and say so in the commit).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from faces.cli import main

GOLDEN = Path(__file__).parent.parent / "golden" / "cli_report.json"
CANDIDATES = "WN,RW,QN,WN+RW,QN+RW,WN+QN+RW"
REL = 1e-12
WIC = ["--criterion", "asymptotic"]  # the pin is of the WIC; the default criterion (hq) is tested in test_criteria.py


def _run(capsys, argv):
    assert main(argv) == 0
    return capsys.readouterr().out


def _produce(series_file, capsys) -> dict:
    from app import results

    f = str(series_file)
    base = ["fit", f, "--column", "gyro", "--freq", "100"]
    out = {
        "fit_plain": json.loads(_run(capsys, base + ["--model", "WN+RW", "--json"])),
        "fit_ci": json.loads(_run(capsys, base + ["--model", "WN+RW", "--ci", "asymptotic", "--json"])),
        "fit_gm_ci": json.loads(_run(capsys, base + ["--model", "WN+GM+RW", "--ci", "asymptotic", "--json"])),
        "fit_text": _run(capsys, base + ["--model", "WN+GM+RW", "--ci", "asymptotic", "--unit", "rad/s"]),
        "fit_plain_text": _run(capsys, base + ["--model", "WN+RW"]),
        "select": json.loads(
            _run(capsys, ["select", f, "--column", "gyro", "--freq", "100", "--candidates", CANDIDATES, "--json"] + WIC)
        ),
        "select_text": _run(
            capsys,
            ["select", f, "--column", "gyro", "--freq", "100", "--candidates", CANDIDATES, "--top", "2", "--unit", "rad/s"]
            + WIC,
        ),
    }
    for key in ("fit_plain", "fit_ci", "fit_gm_ci", "select"):
        out[key]["file"] = "<file>"
    app = {}
    for key in ("fit_plain", "fit_ci", "fit_gm_ci"):
        eh, er, kh, kr = results.tables(out[key], "rad/s")
        app[key] = {
            "est_head": eh,
            "est_rows": er,
            "kf_head": kh,
            "kf_rows": kr,
            "gof": results.gof_text(out[key]),
            "csv": results.kf_csv(out[key], "rad/s"),
        }
    out["app"] = app
    return out


def _same(got, want, where="$"):
    """Same JSON structure (dict keys in order), same types, floats equal to REL relative."""
    assert type(got) is type(want), f"{where}: {type(got).__name__} != {type(want).__name__} ({got!r} vs {want!r})"
    if isinstance(want, dict):
        assert list(got) == list(want), f"{where}: keys {list(got)} != {list(want)}"
        for k in want:
            _same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert len(got) == len(want), f"{where}: length {len(got)} != {len(want)}"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _same(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert math.isclose(got, want, rel_tol=REL, abs_tol=1e-300), f"{where}: {got!r} != {want!r}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def test_cli_and_app_reports_are_pinned(series_file, capsys):
    got = _produce(series_file, capsys)
    if os.environ.get("GMWM_WRITE_REPORT_GOLDEN"):
        GOLDEN.write_text(json.dumps(got, indent=1, ensure_ascii=False) + "\n")
    want = json.loads(GOLDEN.read_text())
    # the JSON objects: schema and values
    for key in ("fit_plain", "fit_ci", "fit_gm_ci", "select"):
        _same(got[key], want[key], key)
    # the printed tables and the app's rows, character for character
    for key in ("fit_text", "fit_plain_text", "select_text"):
        assert got[key] == want[key], key
    assert got["app"] == want["app"]
    # the golden objects exercise what the schema has: intervals, a boundary component, a ranking
    assert want["fit_ci"]["inference"] == {"method": "asymptotic", "level": 0.95}
    assert any(c["at_boundary"] for c in want["fit_gm_ci"]["components"])
    assert len(want["select"]["ranking"]) == len(CANDIDATES.split(","))


def test_the_pin_fails_on_a_changed_value():
    want = json.loads(GOLDEN.read_text())["fit_ci"]
    changed = json.loads(json.dumps(want))
    changed["components"][0]["kf"]["sqrt_q"] *= 1 + 1e-10
    with pytest.raises(AssertionError, match="sqrt_q"):
        _same(changed, want)
    renamed = json.loads(json.dumps(want))
    renamed["components"][0]["kf_ci"] = renamed["components"][0].pop("ci")
    with pytest.raises(AssertionError, match="keys"):
        _same(renamed, want)
