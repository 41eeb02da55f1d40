"""gmwm select draws its stage bar on stderr when asked (GMWM_PROGRESS=1), names each stage, and keeps
stdout (the JSON) clean; off a terminal it draws nothing."""

import json

from faces.cli import main

CANDIDATES = "WN,RW,QN,WN+RW,QN+RW,WN+QN+RW"  # tests/faces/test_select_cli.py's (shared compiled functions)


def _select(series_file):
    argv = ["select", str(series_file), "--column", "gyro", "--freq", "100", "--candidates", CANDIDATES, "--json"]
    return main(argv + ["--criterion", "asymptotic"])


def test_select_bar_names_every_stage(series_file, capsys, monkeypatch):
    monkeypatch.setenv("GMWM_PROGRESS", "1")
    assert _select(series_file) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["best"]  # stdout is the JSON object alone
    for stage in ("reading", "wavelet variance", "fitting the union WN+QN+RW (7 sub-models)", "criteria of 6 candidates"):
        assert f"gmwm select: {stage}" in out.err, stage


def test_select_no_bar_off_a_terminal(series_file, capsys, monkeypatch):
    monkeypatch.delenv("GMWM_PROGRESS", raising=False)
    assert _select(series_file) == 0
    assert capsys.readouterr().err == ""
