"""``gmwm fit --method mle``: the Whittle ML fit through the command line."""

import json

import jax
import pytest

from faces.cli import main
from sim.imu_models import NoiseModel


def test_fit_method_mle_json_and_errors(tmp_path, capsys):
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)
    x = model.simulate(jax.random.key(0), 4096)
    f = tmp_path / "gyro.csv"
    f.write_text("gyro\n" + "\n".join(f"{float(v):.10e}" for v in x) + "\n")
    out_file = tmp_path / "mle.json"
    code = main(
        [
            "fit",
            str(f),
            "--column",
            "gyro",
            "--freq",
            "100",
            "--model",
            "WN+RW",
            "--method",
            "mle",
            "--json",
            "--out",
            str(out_file),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out == json.loads(out_file.read_text())
    assert out["method"] == "mle" and out["model"] == "WN+RW" and out["n"] == 4096 and out["converged"] is True
    assert [c["kind"] for c in out["components"]] == ["WN", "RW"]
    assert out["components"][0]["kf"]["sqrt_q"] == pytest.approx(1e-2, rel=0.1)
    assert main(["fit", str(f), "--freq", "100", "--model", "WN+RW", "--method", "mle", "--unit", "rad/s"]) == 0
    assert "Whittle ML fit of WN+RW" in capsys.readouterr().out
    assert main(["fit", str(f), "--freq", "100", "--model", "WN+RW", "--method", "mle", "--ci", "asymptotic"]) == 2
    assert "--method mle takes none of" in capsys.readouterr().err
