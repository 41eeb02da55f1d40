"""Bad damped-oscillator (OS) terms in an IMU specification: a frequency f0 at or above the Nyquist
frequency of the rate it is sampled at (the spec's freq, or its chain's internal_freq; or a --freq
that lowers it), a zero f0, a negative tau. Each is one ``gmwm: error:`` line naming the value and
the limit, exit 2, nothing written."""

from __future__ import annotations

import json

import pytest

from faces.cli import main


def _spec(os_term: dict, chain: dict | None = None, freq: float = 100.0) -> dict:
    gyro = {"terms": [{"kind": "WN", "sqrt_q": 1e-3}, {"kind": "OS", **os_term}]}
    if chain is not None:
        gyro["chain"] = chain
    return {"name": "bad", "freq": freq, "duration": 1.0, "gyro": gyro, "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-2}]}}


OS = {"sigma": 1e-3, "f0": 20.0, "tau": 0.2}
SPECS = {
    "nyq.json": _spec({**OS, "f0": 60.0}),
    "nyq_chain.json": _spec({**OS, "f0": 120.0}, {"internal_freq": 200.0, "filter": {"kind": "bartlett", "taps": 2}}),
    "f0zero.json": _spec({**OS, "f0": 0}),
    "tauneg.json": _spec({**OS, "tau": -0.2}),
    "fast.json": _spec({**OS, "f0": 60.0}, freq=1000.0),
}
SIM = ["simulate", "--out", "new", "--n", "100", "--imu"]
CASES = [
    (SIM + ["nyq.json"], "gyro.terms[1].f0: 60 Hz is not below the Nyquist frequency freq / 2 = 50 Hz"),
    (SIM + ["nyq_chain.json"], "f0: 120 Hz is not below the Nyquist frequency the chain's internal_freq / 2 = 100 Hz"),
    (SIM + ["f0zero.json"], "gyro.terms[1].f0: Damped oscillator f0 must be positive, got 0"),
    (SIM + ["tauneg.json"], "gyro.terms[1].tau: expected a finite, non-negative number, got -0.2"),
    (SIM + ["fast.json", "--freq", "100"], "OS: f0 = 60.0 Hz is not below the Nyquist frequency freq / 2 = 50 Hz"),
]


@pytest.fixture
def box(tmp_path, monkeypatch):
    for name, raw in SPECS.items():
        (tmp_path / name).write_text(json.dumps(raw))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path


@pytest.mark.parametrize(("argv", "expected"), CASES)
def test_bad_oscillator_is_one_line_exit_2_nothing_left(box, capsys, argv, expected):
    before = sorted(p.name for p in box.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("gmwm: warning:") and not ln.startswith("gmwm: no --")]
    assert len(lines) == 1 and lines[0].startswith("gmwm: error: "), err
    assert expected in lines[0], lines[0]
    assert "Traceback" not in err
    assert sorted(p.name for p in box.iterdir()) == before
