"""Scenes load with only their IMU sensors, unused stages disabled, and clear errors."""

import mujoco
import pytest

from sim.scene import list_scenes, load_scene


def test_shipped_scenes():
    assert {"static_bench", "turntable", "pendulum", "multirotor"} <= set(list_scenes())
    for name in list_scenes():
        s = load_scene(name)
        assert s.description, f"scene {name} documents what it is for"
        # Only the IMU sensors remain: 2 sensors (gyro, accel) of 3 values per IMU.
        assert s.model.nsensor == 2 * len(s.imus) and s.model.nsensordata == 6 * len(s.imus)
        assert "contact" in s.disabled  # none of the shipped scenes has contacts
        assert s.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_multirotor_has_two_imus_and_loses_its_other_sensor():
    s = load_scene("multirotor")
    assert [i.name for i in s.imus] == ["imu", "imu_arm"]
    full = mujoco.MjModel.from_xml_path(str(s.path))
    assert full.nsensor == 5  # a framepos sensor that the IMU pipeline must not compute
    one = load_scene("multirotor", imus=["imu_arm"])
    assert [i.name for i in one.imus] == ["imu_arm"] and one.model.nsensordata == 6


def test_constraint_stage_kept_when_the_scene_has_limits(tmp_path):
    xml = load_scene("pendulum").path.read_text().replace('damping="0.05"/>', 'damping="0.05" limited="true" range="-1 1"/>')
    f = tmp_path / "limited.xml"
    f.write_text(xml)
    s = load_scene(f)
    assert s.disabled == ("contact",)


def test_bad_scenes(tmp_path):
    with pytest.raises(ValueError, match="unknown scene 'nope'.*shipped scenes: .*static_bench"):
        load_scene("nope")
    f = tmp_path / "noimu.xml"
    f.write_text("<mujoco><worldbody><site name='s'/></worldbody><sensor><gyro site='s'/></sensor></mujoco>")
    with pytest.raises(ValueError, match="no IMU"):
        load_scene(f)
    with pytest.raises(ValueError, match="no IMU 'x'"):
        load_scene("multirotor", imus=["x"])
    g = tmp_path / "broken.xml"
    g.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match="MuJoCo could not load it"):
        load_scene(g)


def test_timestep_must_divide_the_imu_period():
    s = load_scene("pendulum")  # 0.5 ms physics
    assert s.substeps(100.0) == 20 and s.substeps(2000.0) == 1
    with pytest.raises(ValueError, match=r"timestep 0.0005 s does not divide the IMU period 1/300 Hz"):
        s.substeps(300.0)
    with pytest.raises(ValueError, match="freq must be a positive"):
        s.substeps(0.0)
