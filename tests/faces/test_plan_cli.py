"""``gmwm plan``: the proposed length against a Monte Carlo of the ML estimator at that length."""

import json
import math

import pytest

from faces.cli import main


@pytest.mark.slow  # a Monte Carlo, about 30 s on 2 cores
def test_plan_length_reaches_target_by_monte_carlo(tmp_path, capsys):
    """WN+RW at 10 Hz, target 5%: the plan's length makes the CRLB of the RW (the limiting parameter)
    5%, and the ML estimator's Monte Carlo relative SD at that length (R = 100, SE = 5%/sqrt(200)) is
    within 3.5 SE of it; the plot is written."""
    fit = tmp_path / "fit.json"
    fit.write_text(
        json.dumps(
            {
                "model": "WN+RW",
                "freq": 10.0,
                "components": [{"kind": "WN", "kf": {"sqrt_q": 1e-2}}, {"kind": "RW", "kf": {"sqrt_q": 3e-2}}],
            }
        )
    )
    png = tmp_path / "plan.png"
    assert (
        main(
            [
                "plan",
                "--fit",
                str(fit),
                "--target",
                "0.05",
                "--reps",
                "100",
                "--max-log2",
                "16",
                "--json",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    wn, rw = d["parameters"]
    assert d["proposed_n"] == rw["n"] >= wn["n"]
    assert rw["check"]["crlb_rel_sd"] == pytest.approx(0.05, rel=0.02)  # log-log interpolation of the grid
    se = 0.05 / math.sqrt(200)
    assert abs(rw["check"]["mle_rel_sd"] - 0.05) < 3.5 * se, rw["check"]
    assert wn["check"]["mle_rel_sd"] < 0.05
    assert png.stat().st_size > 5_000


def test_plan_errors(tmp_path, capsys):
    assert main(["plan", "--imu", "industrial-mems", "--target", "0"]) == 2
    assert "--target must be" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["plan", "--fit", str(bad), "--freq", "10"]) == 2
    assert "not the JSON object of gmwm fit" in capsys.readouterr().err
    assert main(["plan", "--imu", "nope-grade"]) == 2
    assert "unknown IMU" in capsys.readouterr().err
