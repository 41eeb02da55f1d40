"""A truth file explains itself (issue 20): its components are laid out like gmwm fit --json, so a fit
of a simulated dataset reads them key by key (same keys, same units, values close)."""

import json

import pytest

from faces.cli import main

SPEC = {
    "name": "wn-rw",
    "freq": 100.0,
    "gyro": {"unit": "rad/s", "terms": [{"kind": "WN", "sqrt_q": 1e-2}, {"kind": "RW", "sqrt_q": 1e-2}]},
    "accel": {"unit": "m/s^2", "terms": [{"kind": "WN", "sqrt_q": 1e-3}, {"kind": "GM", "sqrt_q": 0.0, "tau": 1.0}]},
}


def test_fit_reads_the_truth_files_components(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    ds = tmp_path / "ds"
    assert main(["simulate", "--imu", str(spec), "--n", "4096", "--seed", "4", "--out", str(ds)]) == 0
    capsys.readouterr()
    truth = json.loads((ds / "truth.json").read_text())
    assert {"WN", "GM", "RW", "QN", "DR", "dt", "kf", "estimated", "units"} <= set(truth["conventions"])
    accel = truth["channels"]["accel_x"]
    assert [c["kind"] for c in accel["components"]] == ["WN"]  # the zero GM is not drawn, so not a component
    assert accel["components"][0]["units"] == {"sqrt_q": "m/s^2/√Hz"}
    assert accel["kf"] == [{"kind": "WN", "sqrt_q": 1e-3}, {"kind": "GM", "sqrt_q": 0.0, "tau": 1.0}]  # kept as was

    assert main(["fit", str(ds / "imu.csv"), "--freq", "100", "--model", "WN+RW", "--json"]) == 0
    cap = capsys.readouterr()
    fit = json.loads(cap.out)
    assert fit["column"] == "gyro_x" and "reading column 'gyro_x'" in cap.err  # t is skipped, and said
    want = truth["channels"][fit["column"]]
    unit = want["unit"]
    assert [c["kind"] for c in fit["components"]] == [c["kind"] for c in want["components"]] == ["WN", "RW"]
    for got, true in zip(fit["components"], want["components"], strict=True):
        assert set(got) - {"at_boundary"} == set(true)
        assert set(got["kf"]) == set(true["kf"]) and set(got["estimated"]) == set(true["estimated"])
        assert {k: u.replace("◇", unit) for k, u in got["units"].items()} == true["units"]
    # the discrete truth follows the conventions: sigma2 = sqrt_q^2 freq, gamma2 = sqrt_q^2 / freq
    wn, rw = want["components"]
    assert wn["estimated"]["sigma2"] == pytest.approx(1e-4 * 100) and rw["estimated"]["gamma2"] == pytest.approx(1e-6)
    # WN at N = 4096: sd of sigma2 about sqrt(2 / N) = 2%, so 10% on sqrt_q is a wide margin
    assert fit["components"][0]["kf"]["sqrt_q"] == pytest.approx(wn["kf"]["sqrt_q"], rel=0.1)
    assert fit["components"][1]["kf"]["sqrt_q"] == pytest.approx(rw["kf"]["sqrt_q"], rel=0.6)
