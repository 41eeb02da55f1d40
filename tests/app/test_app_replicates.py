"""The app's replicates (issue 16): several dataset folders or uploads fitted together, the checks of
``gmwm fit FILE1 FILE2 ...`` naming the recording, and the per-run WVs drawn over the joint model."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import pytest

from app import replicates
from sim.imu_models import NoiseModel

MODEL = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)


def _folder(path, n, seed, freq=100.0, name="gyro_x"):
    path.mkdir()
    x = MODEL.simulate(jax.random.key(seed), n)
    (path / "imu.csv").write_text(f"t,{name}\n" + "\n".join(f"{i / freq:.10g},{float(v):.10e}" for i, v in enumerate(x)))
    (path / "truth.json").write_text(json.dumps({"freq": freq, "files": ["imu.csv"]}))
    return path


def test_folders_fitted_jointly_with_the_runs_over_the_joint_model(tmp_path):
    from estimator.replicates import fit_replicates

    dirs = [_folder(tmp_path / f"run{i}", n, i) for i, n in enumerate((2048, 4096))]
    sources = replicates.open_folders(" ; ".join(map(str, dirs)))
    assert [s.freq for s in sources] == [100.0, 100.0]
    res, obj = replicates.run_joint_fit(sources, "gyro_x", "WN+RW", 100.0, ci="asymptotic")
    # the same joint fit as gmwm fit FILE1 FILE2 (same series, same estimator)
    xs = [jnp.asarray(s.read("gyro_x")) for s in sources]
    ref = fit_replicates(xs, "WN+RW", 100.0)
    assert obj["objective"] == pytest.approx(float(ref.objective), rel=1e-9)
    assert [r["n"] for r in obj["replicates"]] == [2048, 4096] and obj["n"] == 6144
    assert obj["components"][0]["ci"]["sqrt_q"][0] < obj["components"][0]["kf"]["sqrt_q"]
    headers, rows, verdict = replicates.replicate_table(obj)
    assert headers[0] == "file" and [r[0] for r in rows] == [str(d / "imu.csv") for d in dirs]
    assert verdict.startswith("agreement test: joint p-value")
    png = tmp_path / "joint.png"
    replicates.plot_joint(res, obj, png)
    assert png.stat().st_size > 10_000


def test_replicate_checks_name_the_recording(tmp_path):
    a = _folder(tmp_path / "a", 512, 0)
    other = _folder(tmp_path / "b", 512, 1, name="accel_x")
    slow = _folder(tmp_path / "c", 512, 2, freq=50.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,gyro_x\n0,1.0\n0.01,x\n0.02,2.0\n0.03,1.0\n")
    cases = [
        ([a, other], "gyro_x", 100.0, "b/imu.csv: its columns ['t', 'accel_x'] differ"),
        ([a, slow], "gyro_x", 100.0, "c/imu.csv: its metadata give a sampling frequency of 50 Hz, not 100 Hz"),
        ([a], "temp", 100.0, "'temp' is not a column of the recordings"),
    ]
    for dirs, column, freq, msg in cases:
        with pytest.raises(ValueError) as err:
            replicates.read_replicates(replicates.open_folders(";".join(map(str, dirs))), column, freq)
        assert msg in str(err.value) and "\n" not in str(err.value)
    up = replicates.open_uploads(
        [{"datapath": str(a / "imu.csv"), "name": "one.csv"}, {"datapath": str(bad), "name": "two.csv"}], "comma", True
    )
    with pytest.raises(ValueError) as err:
        replicates.read_replicates(up, "gyro_x", 100.0)
    assert str(err.value).startswith("two.csv: row 3") and str(tmp_path) not in str(err.value)
    with pytest.raises(ValueError, match="give the path of a dataset folder"):
        replicates.open_folders(" ; ")
