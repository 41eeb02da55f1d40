"""The hover controller as a digital controller: updated every ``hover_period`` physics steps, its
inputs held in between, MuJoCo stepping the steps between events in C."""

from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest

from sim import control as C
from sim.scene import load_scene
from sim.signals import start_state

QUADROTOR = Path(__file__).parent / "models" / "quadrotor.xml"
KEY = jax.random.key(3)


def test_hover_period():
    assert C.hover_period(0.002, 100.0) == 5  # not 4: 1 / (100 * 0.002) rounds to 4.999... in floats
    assert C.hover_period(0.002, 500.0) == 1 and C.hover_period(0.002, 1e6) == 1  # every step
    assert C.hover_period(0.002, 120.0) == 4  # at least the rate asked: 125 Hz
    assert C.hover_period(0.001, 30.0) == 33
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="hover rate must be a finite number of Hz > 0"):
            C.hover_period(0.002, bad)


def _reference(scene, freq, n, rate, perturb=0.05, tau=2.0):
    """The same closed loop written plainly: one mj_step at a time, the controller called when the
    step index is a multiple of the period, the reading after each sample's first step."""
    model, k = scene.model, scene.substeps(freq)
    data = start_state(scene)
    ctl = C.Hover(model, data, scene.name, C.gauss_markov(KEY, n * k, 4, perturb, tau, scene.timestep))
    mujoco.mj_forward(model, data)
    period = C.hover_period(scene.timestep, rate)
    out = np.empty((n, 6))
    imu = scene.imu()
    for step in range(n * k):
        if step % period == 0:
            ctl(data, step)
        mujoco.mj_step(model, data)
        if step % k == 0:
            out[step // k] = np.r_[data.sensordata[imu.gyro : imu.gyro + 3], data.sensordata[imu.accel : imu.accel + 3]]
    return out


@pytest.mark.parametrize("freq, rate", [(100.0, 100.0), (50.0, 120.0), (100.0, 500.0)])
def test_hover_events_equal_a_plain_step_loop(freq, rate):
    # 100 Hz: one update per sample; 50 Hz at 125 Hz: updates inside samples, not aligned with them
    # (period 4, 10 steps a sample); 500 Hz: every step (the controller as it was before the rate).
    scene = load_scene(QUADROTOR, keyframe="hover")
    sig, info = C.controlled_signals(scene, freq, 60, C.Control(kind="hover", rate=rate), KEY)
    np.testing.assert_array_equal(sig.values[0], _reference(scene, freq, 60, rate))
    assert info["rate"] == pytest.approx(1.0 / (C.hover_period(scene.timestep, rate) * scene.timestep))


def test_hover_rate_changes_only_the_inputs_timing():
    # A 100 Hz and a 500 Hz controller fly the same manoeuvres: the tracks stay within a few mm of
    # each other over 5 s (the set point wanders by 5 cm), and both carry the weight.
    scene = load_scene(QUADROTOR, keyframe="hover")
    slow = C.hover_track(scene, 50.0, 250, C.Control(kind="hover"), KEY)
    fast = C.hover_track(scene, 50.0, 250, C.Control(kind="hover", rate=500.0), KEY)
    assert np.linalg.norm(slow - fast, axis=1).max() < 0.01
    assert np.linalg.norm(slow - slow[0], axis=1).max() > 0.005  # it manoeuvres
    with pytest.raises(ValueError, match="hover rate must be"):
        C.check(scene, C.Control(kind="hover", rate=0.0))


def test_hover_with_the_yaw_tied_to_the_roll(tmp_path):
    # Menagerie's Skydio X2 layout: the rotors on each side share their reaction-torque sign (thrust1
    # and thrust4 at y < 0 negative, thrust2 and thrust3 at y > 0 positive), so the yaw torque is
    # 0.0201 / 0.15 times the roll torque and no heading can be held; and its 0.01 s timestep (the
    # controller at every step at 100 Hz). The hover leaves the yaw free and still holds position.
    xml = QUADROTOR.read_text()
    xml = xml.replace(
        'name="thrust3" site="thrust3" gear="0 0 1 0 0 -.0201"', 'name="thrust3" site="thrust3" gear="0 0 1 0 0 .0201"'
    )
    xml = xml.replace(
        'name="thrust4" site="thrust4" gear="0 0 1 0 0 .0201"', 'name="thrust4" site="thrust4" gear="0 0 1 0 0 -.0201"'
    )
    xml = xml.replace('timestep="0.002"', 'timestep="0.01"')
    assert xml.count(" .0201") == 2 and xml.count("-.0201") == 2 and 'timestep="0.01"' in xml
    (tmp_path / "x2like.xml").write_text(xml)
    scene = load_scene(tmp_path / "x2like.xml", keyframe="hover")
    b, _ = C.hover_allocation(scene.model, start_state(scene), scene.name)
    assert C.yaw_free(b) and not C.yaw_free(C.hover_allocation(*_quad())[0])
    pos = C.hover_track(scene, 100.0, 1000, C.Control(kind="hover"), KEY)  # 10 s
    assert np.linalg.norm(pos - pos[0], axis=1).max() < 0.5
    sig, info = C.controlled_signals(scene, 100.0, 1000, C.Control(kind="hover"), KEY)
    assert info["yaw"] == "free" and info["rate"] == pytest.approx(100.0)
    assert abs(sig.values[0, :, 5].mean() - 9.81) < 0.1 and np.abs(sig.values[0, :, :3]).max() < 2.0  # no tumble


def _quad():
    s = load_scene(QUADROTOR, keyframe="hover")
    return s.model, start_state(s), s.name
