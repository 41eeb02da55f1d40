"""gmwm scenes / simulate / datasets: datasets on disk with their truth; clear errors, exit code 2."""

import json

import numpy as np

from faces.cli import main
from sim.imu_spec import library_grades


def test_scenes_lists_every_scene(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("static_bench", "turntable", "pendulum", "multirotor"):
        assert name in out


def test_simulate_writes_a_dataset_that_fit_reads(tmp_path, capsys):
    out = tmp_path / "ds"
    assert (
        main(
            [
                "simulate",
                "--scene",
                "turntable",
                "--freq",
                "100",
                "--duration",
                "40",
                "--seed",
                "3",
                "--out",
                str(out),
                "--format",
                "csv,npz",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "turntable (prescribed, broadcast path) with IMU 'industrial-mems': 4000 samples at 100 Hz" in text
    truth = json.loads((out / "truth.json").read_text())
    assert truth["imu"]["origin"] == "library:industrial-mems" and truth["seed"] == 3
    with np.load(out / "imu.npz") as z:
        gz = z["data"][:, 2]
    assert abs(gz.mean() - 0.5) < 0.05  # the table's rate under the noise
    assert main(["wv", str(out / "imu.npz"), "--column", "gyro_z", "--freq", "100", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == 4000


def test_datasets_list_and_generate(tmp_path, capsys):
    assert main(["datasets", "list"]) == 0
    out = capsys.readouterr().out
    for name in library_grades():
        assert name in out
    assert main(["datasets", "generate", "consumer-mems", "--duration", "10", "--out", str(tmp_path / "c")]) == 0
    truth = json.loads((tmp_path / "c" / "truth.json").read_text())
    assert truth["n"] == round(10 * truth["freq"]) and truth["scene"]["name"] == "static_bench"


def test_errors_exit_2_and_name_the_value(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path), "--imu", "no-such"]) == 2
    assert "unknown IMU 'no-such'" in capsys.readouterr().err
    assert main(["simulate", "--out", str(tmp_path), "--freq", "-1"]) == 2
    assert "--freq must be a finite number > 0, got -1.0" in capsys.readouterr().err
    assert main(["simulate", "--out", str(tmp_path), "--scene", "pendulum", "--freq", "300", "--n", "10"]) == 2
    assert "does not divide the IMU period" in capsys.readouterr().err
    assert main(["datasets", "generate", "nope"]) == 2
    assert "unknown dataset 'nope'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
