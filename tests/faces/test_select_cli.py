"""gmwm select and gmwm fit --ci: one JSON object, intervals beside the KF values, clear errors."""

import json

import pytest

from faces.cli import main

CANDIDATES = "WN,RW,QN,WN+RW,QN+RW,WN+QN+RW"


def test_select_json_and_out(series_file, tmp_path, capsys):
    out_file = tmp_path / "sel.json"
    code = main(
        [
            "select",
            str(series_file),
            "--column",
            "gyro",
            "--freq",
            "100",
            "--candidates",
            CANDIDATES,
            "--json",
            "--out",
            str(out_file),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out == json.loads(out_file.read_text())
    ranking = out["ranking"]
    assert out["best"] == ranking[0]["model"] == "WN+RW"
    assert [r["wic"] for r in ranking] == sorted(r["wic"] for r in ranking)
    assert {r["model"] for r in ranking} == set(CANDIDATES.split(","))
    for r in ranking:
        assert r["wic"] == pytest.approx(r["objective"] + r["penalty"])
        for c in r["components"]:
            assert set(c["ci"]) == set(c["kf"])


def test_select_human_report(series_file, capsys):
    assert (
        main(["select", str(series_file), "--freq", "100", "--candidates", CANDIDATES, "--top", "2", "--unit", "rad/s"]) == 0
    )
    text = capsys.readouterr().out
    assert "WIC" in text and "p-value" in text and "95% CI (asymptotic)" in text
    assert text.count("#1 WN+RW") == 1 and "#2 " in text and "#3 " not in text
    assert text.strip().endswith("chosen model: WN+RW") and "rad/s/√Hz" in text


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--candidates", "WN+FOO"], "unknown model term 'FOO'"),
        (["--B", "10"], "--B 10 needs --criterion bootstrap"),
        (["--max-gm", "9"], "--max-gm must be in 0..6, got 9"),
        (["--criterion", "bootstrap", "--B", "1"], "--B must be an integer >= 2"),
    ],
)
def test_select_errors_name_the_bad_value(series_file, capsys, extra, message):
    assert main(["select", str(series_file), "--freq", "100"] + extra) == 2
    assert message in capsys.readouterr().err


def test_fit_with_intervals(series_file, capsys):
    assert main(["fit", str(series_file), "--freq", "100", "--model", "WN+RW", "--ci", "asymptotic", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["inference"]["method"] == "asymptotic"
    for c in out["components"]:
        assert set(c["ci"]) == set(c["kf"]) and set(c["estimated_ci"]) == set(c["estimated"])
        for name, (lo, hi) in c["ci"].items():
            assert 0 < lo < c["kf"][name] < hi
    assert main(["fit", str(series_file), "--freq", "100", "--model", "WN+RW", "--ci", "bootstrap", "--B", "8"]) == 0
    text = capsys.readouterr().out
    assert "95% CI (bootstrap-normal)" in text and "B = 8 replications" in text
    assert main(["fit", str(series_file), "--freq", "100", "--model", "WN+RW", "--B", "8"]) == 2
    assert "--B 8 needs --ci bootstrap" in capsys.readouterr().err
