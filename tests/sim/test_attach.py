"""Bring your own model: paths, MjSpec and MjModel; IMUs attached at sites; keyframes by name;
timestep override; sensor cutoff as output saturation; what made a dataset."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sim.dataset import generate
from sim.imu_spec import spec_from_dict
from sim.scene import load_scene
from sim.signals import start_state, true_signals

MODELS = Path(__file__).parent / "models"
QUADRUPED = MODELS / "quadruped.xml"
QUADROTOR = MODELS / "quadrotor.xml"
QUIET = spec_from_dict({"name": "quiet", "gyro": {"terms": []}, "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}]}})


def test_a_bare_site_gets_an_imu_and_several_sites_several_imus():
    with pytest.raises(ValueError, match=r"no IMU .*attach one with imu_sites \(--imu-site\) at one of its sites: imu"):
        load_scene(QUADRUPED)
    s = load_scene(QUADRUPED, imu_sites=["imu"], keyframe="home")
    assert [i.name for i in s.imus] == ["imu"] and s.model.nsensor == 2 and s.keyframe == "home"
    assert s.disabled == ()  # feet on a floor: contacts and constraints stay on
    spec = mujoco.MjSpec.from_file(str(QUADRUPED))
    spec.body("FR_calf").add_site(name="shin")
    two = load_scene(spec, imu_sites=["imu", "shin"], keyframe="home")
    assert [i.name for i in two.imus] == ["imu", "shin"] and two.model.nsensordata == 12 and two.source == "MjSpec"
    assert not list(spec.sensors)  # the caller's MjSpec is not changed
    # Held at rest (qacc = 0) in the keyframe pose, the level trunk's IMU reads (0, 0, g).
    d = start_state(two)
    d.qacc[:] = 0.0
    mujoco.mj_inverse(two.model, d)
    assert d.sensordata[:6] == pytest.approx([0, 0, 0, 0, 0, 9.81], abs=1e-12)
    with pytest.raises(ValueError, match=r"no site 'nose' to attach an IMU to; its sites: imu"):
        load_scene(QUADRUPED, imu_sites=["nose"])


def test_an_existing_imu_is_not_duplicated_and_an_mjmodel_loads_as_it_is():
    s = load_scene(QUADROTOR, imu_sites=["imu"])
    assert s.model.nsensor == 2  # body_gyro and body_linacc were already there
    m = mujoco.MjModel.from_xml_path(str(QUADROTOR))
    fromm = load_scene(m, keyframe="hover")
    assert fromm.source == "MjModel" and [i.name for i in fromm.imus] == ["imu"]
    a = true_signals(fromm, 100.0, 50).values
    b = true_signals(load_scene(QUADROTOR, keyframe="hover"), 100.0, 50).values
    assert np.array_equal(a, b)  # the framequat left in the MjModel changes nothing
    with pytest.raises(ValueError, match="an MjModel cannot take new sensors"):
        load_scene(m, imu_sites=["imu"])


def test_keyframe_by_name_and_timestep_override():
    with pytest.raises(ValueError, match=r"no keyframe 'start'; its keyframes: hover"):
        load_scene(QUADROTOR, keyframe="start")
    s = load_scene(QUADROTOR, keyframe="hover", timestep=0.0025)
    assert s.timestep == 0.0025 and s.substeps(200.0) == 2
    with pytest.raises(ValueError, match="does not divide the IMU period"):
        load_scene(QUADROTOR).substeps(300.0)
    assert load_scene(QUADROTOR, timestep=1 / 1200).substeps(300.0) == 4
    with pytest.raises(ValueError, match="timestep must be a finite number of seconds > 0"):
        load_scene(QUADROTOR, timestep=0.0)
    # Without a keyframe the model starts from qpos0; with it, from the keyframe's state.
    d = start_state(s)
    assert d.ctrl[0] == pytest.approx(3.2495625)


def test_names_and_hashes_say_what_made_the_dataset(tmp_path):
    folder = tmp_path / "go9"
    folder.mkdir()
    (folder / "robot.xml").write_text(
        '<mujoco><worldbody><body name="b" pos="0 0 1"><freejoint/><geom size="0.1" mass="1"/>'
        '<site name="imu"/></body></worldbody></mujoco>'
    )
    (folder / "scene.xml").write_text('<mujoco><include file="robot.xml"/></mujoco>')
    s = load_scene(folder / "scene.xml", imu_sites=["imu"])
    assert s.name == "go9"  # every Menagerie scene file is scene.xml: the folder names it
    assert set(s.files) == {"scene.xml", "robot.xml"} and len(s.model_sha256) == 64
    h0 = s.model_sha256
    (folder / "robot.xml").write_text((folder / "robot.xml").read_text().replace('mass="1"', 'mass="2"'))
    s2 = load_scene(folder / "scene.xml", imu_sites=["imu"])
    assert s2.model_sha256 != h0 and s2.files["scene.xml"] == s.files["scene.xml"]  # the include changed
    assert s2.files["robot.xml"] != s.files["robot.xml"]
    assert load_scene(QUADROTOR).name == "quadrotor"  # <mujoco model=...>
    moved = tmp_path / "elsewhere" / "go9"
    moved.parent.mkdir()
    import shutil

    shutil.copytree(folder, moved)
    assert load_scene(moved / "scene.xml", imu_sites=["imu"]).model_sha256 == s2.model_sha256  # not the location
    truth = generate(tmp_path / "ds", scene=s2, imu=QUIET, freq=100.0, n=10)
    assert truth["scene"]["model_sha256"] == s2.model_sha256 and truth["scene"]["files"] == s2.files


def test_cutoff_saturates_the_output_not_the_true_signal(tmp_path):
    # The quadrotor falls from rest (random inputs of std 0: no thrust) onto the floor; the
    # impact exceeds an accelerometer cutoff of 12 m/s^2. MuJoCo would clip the true signal and
    # the noise would ride on the clipped value; the dataset clips true + noise instead.
    spec = mujoco.MjSpec.from_file(str(QUADROTOR))
    spec.sensor("body_linacc").cutoff = 12.0
    spec.add_numeric(name="gmwm_force_std", data=[0.0])
    s = load_scene(spec)
    assert s.limits == ((np.inf,) * 3 + (12.0,) * 3,)
    truth = generate(tmp_path, scene=s, imu=QUIET, freq=500.0, n=600, clean=True, formats=("npz",))
    with np.load(tmp_path / "imu.npz") as z:
        data, clean = z["data"], z["clean"]
    assert np.abs(clean[:, 5]).max() > 12.0  # the true signal is not clipped
    assert np.abs(data[:, 3:]).max() <= 12.0
    over = int(np.count_nonzero(np.abs(data[:, 5] - 0) >= 12.0))
    sat = truth["saturation"]["imu"]
    assert sat["accel_z"]["limit"] == 12.0 and sat["accel_z"]["count"] == over > 0
    assert "gyro_x" not in sat  # no limit, nothing to report
    # The spec's range applies alike (the smaller limit wins).
    ranged = spec_from_dict({"name": "r", "range": {"accel": 10.0}, "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}]}})
    t2 = generate(tmp_path / "r", scene=s, imu=ranged, freq=500.0, n=600, formats=("npz",))
    assert t2["saturation"]["imu"]["accel_z"]["limit"] == 10.0
    assert t2["saturation"]["imu"]["accel_z"]["count"] >= sat["accel_z"]["count"]
    with pytest.raises(ValueError, match="range must map some of gyro, accel"):
        spec_from_dict({"name": "r", "range": {"mag": 1.0}})
    json.dumps(truth)


def test_an_mjmodel_is_copied_and_its_cutoff_moves_to_the_output():
    m = mujoco.MjModel.from_xml_path(str(QUADROTOR))
    m.sensor_cutoff[1] = 50.0  # body_linacc
    s = load_scene(m)
    assert s.limits == ((np.inf,) * 3 + (50.0,) * 3,)
    assert m.sensor_cutoff[1] == 50.0 and s.model.sensor_cutoff[1] == 0.0  # the caller's model is untouched
