"""The gmwm command: file reading errors name the row and column; wv prints one JSON object."""

import json

import pytest

from faces.cli import main
from faces.io import read_column, write_atomic


def test_read_column_reports_bad_cells(tmp_path):
    f = tmp_path / "imu.csv"
    f.write_text("a;b\n1;2\n3;x\n")
    assert read_column(f, "a", sep=";") == [1.0, 3.0]
    with pytest.raises(ValueError, match=r"row 3, column 'b': 'x' is not a number"):
        read_column(f, "b", sep=";")
    g = tmp_path / "nohead.txt"
    g.write_text("1 2\n3 nan\n")
    with pytest.raises(ValueError, match=r"row 2, column 1: 'nan' is not finite"):
        read_column(g, 1, sep=None, header=False)
    with pytest.raises(ValueError, match="no column 'c'"):
        read_column(f, "c", sep=";")


def test_write_atomic_leaves_no_partial_file(tmp_path):
    target = tmp_path / "out.json"
    write_atomic(target, "{}")
    assert target.read_text() == "{}"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_wv_json(tmp_path, capsys):
    f = tmp_path / "x.csv"
    f.write_text("gyro\n" + "\n".join(str((i * 7919) % 13 - 6.0) for i in range(256)) + "\n")
    assert main(["wv", str(f), "--column", "gyro", "--freq", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 256 and len(out["levels"]) == 7
    assert out["levels"][0]["tau_s"] == pytest.approx(0.02)
    assert main(["wv", str(f), "--freq", "0"]) == 2
    assert "--freq must be a finite frequency > 0 Hz, got 0.0" in capsys.readouterr().err


def _series_file(tmp_path, n=4096):
    import jax

    from sim.imu_models import NoiseModel

    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)
    x = model.simulate(jax.random.key(0), n)
    f = tmp_path / "gyro.csv"
    f.write_text("gyro\n" + "\n".join(f"{float(v):.10e}" for v in x) + "\n")
    return f


def test_fit_json_out_and_plot(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    f = _series_file(tmp_path)
    out_file, png = tmp_path / "fit.json", tmp_path / "fit.png"
    code = main(
        [
            "fit",
            str(f),
            "--column",
            "gyro",
            "--freq",
            "100",
            "--model",
            "RW+WN",
            "--json",
            "--out",
            str(out_file),
            "--plot",
            str(png),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)  # exactly one JSON object on stdout
    assert out == json.loads(out_file.read_text())
    assert out["model"] == "WN+RW" and out["freq"] == 100.0 and out["n"] == 4096 and out["converged"] is True
    assert [c["kind"] for c in out["components"]] == ["WN", "RW"]
    assert set(out["components"][0]["kf"]) == {"sqrt_q"} and set(out["components"][0]["estimated"]) == {"sigma2"}
    # WN sqrt_q is estimated to a few percent at N = 4096 (sd of sigma2 ~ sqrt(2/N) ~ 2%)
    assert out["components"][0]["kf"]["sqrt_q"] == pytest.approx(1e-2, rel=0.1)
    assert png.stat().st_size > 10_000


def test_fit_human_summary_and_errors(tmp_path, capsys):
    f = _series_file(tmp_path)
    assert main(["fit", str(f), "--freq", "100", "--model", "WN+RW", "--unit", "rad/s"]) == 0
    text = capsys.readouterr().out
    assert "Estimated parameters" in text and "Kalman-filter parameters" in text
    assert "rad/s/√Hz" in text and "goodness-of-fit p-value" in text
    assert main(["fit", str(f), "--freq", "100", "--model", "WN+FOO"]) == 2
    assert "unknown model term 'FOO'" in capsys.readouterr().err
    assert main(["fit", str(f), "--freq", "0", "--model", "WN"]) == 2
    assert "--freq must be a finite frequency > 0 Hz" in capsys.readouterr().err
