"""Datasets: the truth beside the data, exact CSV, bit-for-bit seeds, atomic files, clear errors."""

import csv
import json

import numpy as np
import pytest

from sim.dataset import generate
from sim.imu_models import NoiseModel
from sim.imu_spec import spec_from_dict

SPEC = spec_from_dict(
    {
        "name": "t",
        "freq": 100.0,
        "duration": 20.0,
        "gyro": {"terms": [{"kind": "WN", "sqrt_q": 4e-5}, {"kind": "GM", "sqrt_q": 1e-6, "tau": 10.0}]},
        "accel": {"terms": [{"kind": "WN", "sqrt_q": 6e-4}]},
    }
)


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_same_seed_same_bytes_and_other_seed_differs(tmp_path):
    a = generate(tmp_path / "a", imu=SPEC, seed=5, formats=("csv", "npz"))
    generate(tmp_path / "b", imu=SPEC, seed=5, formats=("csv", "npz"))
    generate(tmp_path / "c", imu=SPEC, seed=6, formats=("csv", "npz"))
    fa, fb, fc = _files(tmp_path / "a"), _files(tmp_path / "b"), _files(tmp_path / "c")
    assert set(fa) == {"imu.csv", "imu.npz", "truth.json"}  # no temporary file left behind
    assert fa == fb
    assert fa["imu.csv"] != fc["imu.csv"]
    assert a["n"] == 2000 and a["scene"]["path"] == "broadcast"


def test_csv_reads_back_exactly_and_matches_npz_and_truth(tmp_path):
    truth = generate(tmp_path, scene="turntable", imu=SPEC, seed=1, formats=("csv", "npz"), clean=True)
    with open(tmp_path / "imu.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:7] == ["t", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]
    table = np.array(rows[1:], dtype=float)
    with np.load(tmp_path / "imu.npz") as z:
        np.testing.assert_array_equal(table[:, 1:7], z["data"])  # %.17g round-trips float64 exactly
        np.testing.assert_array_equal(table[:, 7:], z["clean"])
        assert list(z["channels"]) == rows[0][1:7]
    np.testing.assert_array_equal(table[:, 0], np.arange(2000) / 100.0)
    # The clean turntable signal is its set rate; the noise is what is left.
    np.testing.assert_allclose(table[:, 9], 0.5, rtol=0, atol=1e-15)
    # The truth's discrete parameters are the seed's conversions of its KF table at this frequency.
    gx = truth["channels"]["gyro_x"]
    model = NoiseModel.from_continuous("WN+GM", [{"sqrt_q": 4e-5}, {"sqrt_q": 1e-6, "tau": 10.0}], 100.0)
    assert gx["discrete"][1]["phi"] == pytest.approx(float(model.components[1].phi), rel=1e-15)
    on_disk = json.loads((tmp_path / "truth.json").read_text())
    assert on_disk["seed"] == 1 and on_disk["scene"]["name"] == "turntable" and on_disk["freq"] == 100.0
    assert {"jax", "mujoco", "numpy", "python"} <= set(on_disk["versions"])


def test_a_scene_with_two_imus_writes_two_files(tmp_path):
    truth = generate(tmp_path, scene="multirotor", imu=SPEC, freq=400.0, n=400, formats=("npz",))
    assert truth["files"] == ["imu.npz", "imu_arm.npz"]
    with np.load(tmp_path / "imu.npz") as a, np.load(tmp_path / "imu_arm.npz") as b:
        assert not np.array_equal(a["data"], b["data"])  # each IMU has its own noise


def test_bad_arguments_write_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="does not divide the IMU period"):
        generate(out, scene="pendulum", imu=SPEC, freq=300.0)
    with pytest.raises(ValueError, match="unknown output format 'xls'"):
        generate(out, imu=SPEC, formats=("xls",))
    with pytest.raises(ValueError, match="at least 2 samples"):
        generate(out, imu=SPEC, n=1)
    with pytest.raises(ValueError, match="freq must be a positive"):
        generate(out, imu=SPEC, freq=0.0)
    assert not out.exists() or not any(out.iterdir())
