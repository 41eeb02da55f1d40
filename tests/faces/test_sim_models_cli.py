"""gmwm simulate with your own model: --imu-site, --keyframe, --timestep, --control, --trajectory,
--latency/--hold reaching the data; bad input exits 2 with nothing written."""

import json
from pathlib import Path

import numpy as np
import pytest

from faces.cli import main
from sim.dataset import generate
from sim.imu_spec import load_spec
from sim.scene import load_scene

MODELS = Path(__file__).parents[1] / "sim" / "models"
QUADRUPED = str(MODELS / "quadruped.xml")
QUADROTOR = str(MODELS / "quadrotor.xml")


@pytest.fixture
def wn(tmp_path):
    """A white-noise-only IMU (a quick compile: the tests are about the signal, not the noise)."""
    f = tmp_path / "wn.json"
    f.write_text(
        json.dumps(
            {
                "name": "wn",
                "gyro": {"terms": [{"kind": "WN", "sqrt_q": 1e-4}]},
                "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}]},
            }
        )
    )
    return str(f)


def test_latency_and_hold_reach_the_data_as_the_api_does(tmp_path, capsys, wn):
    args = ["simulate", "--scene", "pendulum", "--freq", "100", "--n", "300", "--seed", "2", "--imu", wn]
    assert main([*args, "--latency", "0.05", "--hold", "0.01", "--out", str(tmp_path / "cli")]) == 0
    assert main([*args, "--out", str(tmp_path / "plain")]) == 0
    generate(
        tmp_path / "api", scene=load_scene("pendulum", latency=0.05, hold=0.01), imu=load_spec(wn), freq=100.0, n=300, seed=2
    )
    cli, api = (tmp_path / "cli" / "imu.csv").read_bytes(), (tmp_path / "api" / "imu.csv").read_bytes()
    assert cli == api and cli != (tmp_path / "plain" / "imu.csv").read_bytes()
    truth = json.loads((tmp_path / "cli" / "truth.json").read_text())
    assert truth["scene"]["latency"] == 0.05 and truth["scene"]["hold"] == 0.01


def test_quadruped_stands_and_the_dataset_says_what_made_it(tmp_path, capsys, wn):
    out = tmp_path / "go"
    assert (
        main(
            [
                "simulate",
                "--scene",
                QUADRUPED,
                "--imu-site",
                "imu",
                "--keyframe",
                "home",
                "--control",
                "hold",
                "--settle",
                "1",
                "--freq",
                "50",
                "--imu",
                wn,
                "--duration",
                "20",
                "--out",
                str(out),
                "--format",
                "npz",
            ]
        )
        == 0
    )
    truth = json.loads((out / "truth.json").read_text())
    sc = truth["scene"]
    assert sc["name"] == "quadruped" and sc["keyframe"] == "home" and len(sc["model_sha256"]) == 64
    assert sc["control"]["kind"] == "hold" and sc["control"]["settle"] == 1.0 and "quadruped.xml" in sc["files"]
    with np.load(out / "imu.npz") as z:
        assert abs(z["data"][:, 5].mean() - 9.81) < 0.05


def test_quadrotor_hovers_from_the_cli(tmp_path, capsys, wn):
    out = tmp_path / "x2"
    assert (
        main(
            [
                "simulate",
                "--scene",
                QUADROTOR,
                "--keyframe",
                "hover",
                "--control",
                "hover",
                "--freq",
                "50",
                "--imu",
                wn,
                "--duration",
                "4",
                "--out",
                str(out),
                "--format",
                "npz",
            ]
        )
        == 0
    )
    with np.load(out / "imu.npz") as z:
        assert abs(z["data"][:, 5].mean() - 9.81) < 0.2
    assert json.loads((out / "truth.json").read_text())["scene"]["control"]["kind"] == "hover"


def test_trajectory_from_the_cli(tmp_path, capsys, wn):
    t = np.arange(0.0, 6.0 + 1e-9, 0.02)
    rows = np.column_stack([t, np.cos(t), np.sin(t), 1 + 0 * t, np.cos(t / 4), 0 * t, 0 * t, np.sin(t / 4)])
    f = tmp_path / "traj.csv"
    np.savetxt(f, rows, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="")
    out = tmp_path / "tr"
    assert main(["simulate", "--trajectory", str(f), "--freq", "50", "--imu", wn, "--out", str(out), "--clean"]) == 0
    truth = json.loads((out / "truth.json").read_text())
    assert truth["n"] == 301 and truth["scene"]["path"] == "trajectory"
    assert truth["scene"]["trajectory"]["sha256"] and truth["scene"]["trajectory"]["rows"] == t.size
    table = np.loadtxt(out / "imu.csv", delimiter=",", skiprows=1)
    assert np.abs(table[50:-50, 9] - 0.5).max() < 1e-6  # gyro_z_true: yaw rate 1/2 rad/s


def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "o"
    cases = [
        (["--scene", QUADRUPED, "--imu-site", "nose"], "no site 'nose' to attach an IMU to; its sites: imu"),
        (["--scene", QUADRUPED, "--imu-site", "imu", "--keyframe", "stand"], "no keyframe 'stand'; its keyframes: home"),
        (["--scene", QUADROTOR, "--timestep", "-1"], "timestep must be a finite number of seconds > 0"),
        (["--scene", QUADROTOR, "--control", "fly"], "unknown control 'fly'"),
        (["--scene", QUADRUPED, "--imu-site", "imu", "--control", "hover"], "hover needs thrusters"),
    ]
    bad_ctrl = tmp_path / "u.csv"
    bad_ctrl.write_text("t,a\n0,1\n")
    cases.append((["--scene", QUADROTOR, "--control", str(bad_ctrl)], "1 input columns after t, but the model has 4"))
    traj = tmp_path / "t.csv"
    traj.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(f"{k * 0.1},0,0,0,1,0,0,0" for k in (0, 1, 2, 2, 3, 4, 5)))
    cases.append((["--trajectory", str(traj)], "t must increase strictly; row 4"))
    for extra, message in cases:
        assert main(["simulate", "--freq", "100", "--n", "20", "--out", str(out), *extra]) == 2, extra
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (extra, err)
        assert not out.exists()
