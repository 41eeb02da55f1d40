"""Bad signal chains (issue 15): a decimation that does not divide the internal rate, a filter
cutoff above the internal Nyquist frequency, an LSB of zero or below, a range below the signal's
scale, and bad --scales / --chain combinations. Each is one ``gmwm: error:`` line naming the value
and the limit, exit 2, nothing written, in ``gmwm simulate``, ``gmwm fit --chain`` and
``gmwm select --chain``."""

from __future__ import annotations

import json

import pytest

from faces.cli import main

GOOD = "gyro_x\n" + "".join(f"{((k * 7919) % 13 - 6) / 1000}\n" for k in range(64))
BIG = "gyro_x\n" + "".join(f"{((k * 7919) % 13 - 6) / 1000 + (9.0 if k == 5 else 0.0)}\n" for k in range(64))


def _spec(chain: dict) -> dict:
    return {
        "name": "bad",
        "freq": 100.0,
        "duration": 1.0,
        "gyro": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}], "chain": chain},
        "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-2}]},
    }


SPECS = {
    "dec.json": _spec({"internal_freq": 819.2, "filter": {"kind": "bartlett", "taps": 4}}),
    "nyq.json": _spec({"internal_freq": 800.0, "filter": {"kind": "butterworth", "order": 2, "cutoff": 450.0}}),
    "lsb0.json": _spec({"internal_freq": 800.0, "lsb": 0}),
    "lsbneg.json": _spec({"internal_freq": 800.0, "lsb": -0.05}),
    "good.json": _spec({"internal_freq": 800.0, "filter": {"kind": "bartlett", "taps": 7}, "range": 5.0}),
}
SPECS["accel_range.json"] = dict(
    SPECS["good.json"], accel={**SPECS["good.json"]["accel"], "chain": {"internal_freq": 200.0, "range": 5.0}}
)


@pytest.fixture
def box(tmp_path, monkeypatch):
    for name, raw in SPECS.items():
        (tmp_path / name).write_text(json.dumps(raw))
    (tmp_path / "good.csv").write_text(GOOD)
    (tmp_path / "big.csv").write_text(BIG)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path


def _snapshot(root):
    return sorted(
        (str(p.relative_to(root)), p.is_dir() or p.read_bytes()) for p in root.rglob("*") if "cache" not in p.parts
    )


FIT = ["fit", "good.csv", "--freq", "100", "--model", "WN+RW", "--column", "gyro_x"]
SEL = ["select", "good.csv", "--freq", "100", "--candidates", "WN,WN+RW", "--column", "gyro_x"]
DEC = "internal_freq / freq = 819.2 / 100 = 8.192 is not an integer"
NYQ = "450 Hz is not below the internal Nyquist frequency internal_freq / 2 = 400 Hz"
LSB = "lsb: the output step must be a finite number > 0"
CASES = []
for cmd in (["simulate", "--out", "new", "--n", "100", "--imu"], FIT + ["--chain"], SEL + ["--chain"]):
    CASES += [
        (cmd + ["dec.json"], DEC),
        (cmd + ["nyq.json"], NYQ),
        (cmd + ["lsb0.json"], LSB + " (signal unit), got 0"),
        (cmd + ["lsbneg.json"], "got -0.05"),
    ]
CASES += [
    (["simulate", "--out", "new", "--n", "100", "--imu", "accel_range.json"], "accel_z: chain range 5 is not above"),
    (FIT[:1] + ["big.csv"] + FIT[2:] + ["--chain", "good.json"], "range 5 is below the signal's scale"),
    (SEL[:1] + ["big.csv"] + SEL[2:] + ["--chain", "good.json"], "max|value| = 9.00"),
    (FIT + ["--chain", "good.json", "--freq", "300"], "800 / 300 = 2.66667 is not an integer"),
    (SEL + ["--chain", "good.json", "--freq", "300"], "800 / 300 = 2.66667 is not an integer"),
    (SEL + ["--chain", "good.json", "--column", "accel_x"], "channel accel_x of IMU 'bad' has no chain"),
    (SEL + ["--scales", "5"], "scales must be JMIN:JMAX"),
    (SEL + ["--scales", "4:2"], "scales 4:2 are not available"),
    (SEL + ["--scales", "2:3", "--criterion", "bootstrap"], "--criterion bootstrap is not available with --chain"),
    (SEL + ["--scales", "2:9"], "scales 2:9 are not available"),
]


@pytest.mark.parametrize(("argv", "expected"), CASES)
def test_bad_chain_is_one_line_exit_2_nothing_left(box, capsys, argv, expected):
    before = _snapshot(box)
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("gmwm: warning:") and not ln.startswith("gmwm: no --")]
    assert len(lines) == 1 and lines[0].startswith("gmwm: error: "), err
    assert expected in lines[0], lines[0]
    assert "Traceback" not in err
    assert _snapshot(box) == before
