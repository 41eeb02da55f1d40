"""``gmwm fit FILE1 FILE2 ...``: the joint fit of replicates, its JSON, and its errors naming the file."""

import json

import jax
import pytest

from faces.cli import main
from faces.io import dumps, read_column
from sim.imu_models import NoiseModel

MODEL = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)


def _file(path, n, seed, name="gyro", t=None):
    x = MODEL.simulate(jax.random.key(seed), n)
    if t is None:
        path.write_text(f"{name}\n" + "\n".join(f"{float(v):.10e}" for v in x) + "\n")
    else:
        path.write_text(f"t,{name}\n" + "\n".join(f"{i / t:.10g},{float(v):.10e}" for i, v in enumerate(x)) + "\n")
    return path


def test_one_file_is_todays_single_fit(tmp_path, capsys):
    from estimator.gmwm import fit

    f = _file(tmp_path / "a.csv", 2048, 0)
    assert main(["fit", str(f), "--column", "gyro", "--freq", "100", "--model", "WN+RW", "--json"]) == 0
    out = capsys.readouterr().out
    import jax.numpy as jnp

    expect = fit(jnp.asarray(read_column(f, "gyro")), "WN+RW", 100.0).to_dict() | {"file": str(f), "column": "gyro"}
    assert out == dumps(expect) + "\n"  # byte for byte the single fit's object, no replicate keys
    assert "replicates" not in json.loads(out)


def test_replicates_json_text_and_plot(tmp_path, capsys):
    files = [_file(tmp_path / f"run{i}.csv", n, i) for i, n in enumerate((2048, 4096, 2048))]
    out_file, png = tmp_path / "joint.json", tmp_path / "joint.png"
    args = ["fit", *map(str, files), "--column", "gyro", "--freq", "100", "--model", "WN+RW"]
    assert main(args + ["--json", "--out", str(out_file), "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == json.loads(out_file.read_text())
    assert out["n"] == 8192 and out["file"] == [str(f) for f in files]
    assert [r["file"] for r in out["replicates"]] == [str(f) for f in files]
    assert [r["n"] for r in out["replicates"]] == [2048, 4096, 2048]
    assert out["levels"] == 10 + 11 + 10 and out["dof"] == 31 - 2
    assert 0.0 < out["joint_p_value"] < 1.0 and 0.0 < out["p_value"] < 1.0
    assert out["agreement"]["eta_min"] == 8.0
    for r in out["replicates"]:
        assert 0.0 < r["p_value"] < 1.0 and len(r["worst_scales"]) == 3
        assert abs(r["worst_scales"][0]["z"]) >= abs(r["worst_scales"][1]["z"])
    assert out["components"][0]["kf"]["sqrt_q"] == pytest.approx(1e-2, rel=0.1)
    assert png.stat().st_size > 10_000
    assert main(args + ["--ci", "asymptotic"]) == 0
    text = capsys.readouterr().out
    assert "Joint GMWM fit of WN+RW to 3 recordings" in text and "agreement test: joint p-value" in text
    assert str(files[1]) in text and "95% CI (asymptotic)" in text


def error_cases(tmp_path):
    """Bad replicate sets and the message naming the file (shared with ``gmwm select FILES``'s test)."""
    a = _file(tmp_path / "a.csv", 1024, 0)
    other = _file(tmp_path / "b.csv", 1024, 1, name="accel")
    short = _file(tmp_path / "short.csv", 64, 2)
    bad = tmp_path / "bad.csv"
    bad.write_text("gyro\n1.0\nx\n")
    t50 = _file(tmp_path / "t50.csv", 1024, 3, t=50.0)
    t100 = _file(tmp_path / "t100.csv", 1024, 4, t=100.0)
    cases = [
        ([a, other], "b.csv: its columns ['accel'] differ from those of"),
        ([a, short, "--levels", "8"], "short.csv: levels = 8 is not available for N = 64"),
        ([a, bad], "bad.csv: row 3, column 'gyro': 'x' is not a number"),
        ([a, tmp_path / "missing.csv"], "no such file: " + str(tmp_path / "missing.csv")),
        ([t100, t50], "t50.csv: its time column 't' gives a sampling frequency of 50 Hz, not --freq 100 Hz"),
    ]
    return a, cases


def test_replicate_errors_name_the_file(tmp_path, capsys):
    _, cases = error_cases(tmp_path)
    out_file = tmp_path / "never.json"
    for extra, msg in cases:
        code = main(["fit", *map(str, extra), "--freq", "100", "--model", "WN+RW", "--out", str(out_file)])
        err = capsys.readouterr().err
        assert code == 2 and msg in err and "Traceback" not in err, (extra, err)
        assert err.startswith("gmwm: error: ") and err.count("\n") == 1
    assert not out_file.exists()
