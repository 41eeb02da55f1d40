"""True signals: each scene's readings against closed forms or an independent integration."""

import math

import numpy as np
import pytest

import sim.signals as signals
from sim.scene import load_scene
from sim.signals import random_controls, true_signals

G = 9.81


def test_static_bench_reads_gravity_reaction_exactly():
    s = true_signals(load_scene("static_bench"), 400.0, 1_000_000)
    assert s.path == "broadcast" and s.values.shape == (1, 1, 6)  # one forward pass, whatever N
    assert s.of(0).shape == (1_000_000, 6)
    # Float precision: MuJoCo computes the specific force as -gravity exactly for a body at rest.
    np.testing.assert_array_equal(s.values[0, 0], [0, 0, 0, 0, 0, G])
    stepped = true_signals(load_scene("static_bench"), 400.0, 1000, path="stepped")
    assert stepped.path == "stepped"
    np.testing.assert_allclose(stepped.of(0), s.of(0)[:1000], rtol=0, atol=1e-12)


def test_turntable_reads_its_set_rate():
    scene = load_scene("turntable")
    rate, r = scene.numeric["gmwm_rate"][0], 0.1
    s = true_signals(scene, 200.0, 10_000)
    assert s.path == "broadcast"  # steady in the IMU frame: checked at several phases, then broadcast
    # Closed form: gyro (0, 0, w), specific force (-r w^2, 0, g); to rounding.
    np.testing.assert_allclose(s.values[0, 0], [0, 0, rate, -r * rate**2, 0, G], rtol=0, atol=1e-12)
    # Stepping the free hinge (no torque about a vertical axis) keeps the same readings.
    stepped = true_signals(scene, 200.0, 2000, path="stepped")
    np.testing.assert_allclose(stepped.of(0), s.of(0)[:2000], rtol=0, atol=1e-9)


def test_tilted_turntable_takes_the_kinematic_path(tmp_path):
    """Axis tilted by alpha about x: the gravity reaction turns in the IMU frame,
    f(t) = (sin(w t) sin(a) g, cos(w t) sin(a) g, cos(a) g), gyro (0, 0, w)."""
    alpha = 0.3
    xml = (
        load_scene("turntable")
        .path.read_text()
        .replace(
            '<body name="platter" pos="0 0 0.12">', f'<body name="platter" pos="0 0 0.12" euler="{math.degrees(alpha)} 0 0">'
        )
        .replace('pos="0.1 0 0.03" size="0.005"', 'pos="0 0 0.03" size="0.005"')
    )
    f = tmp_path / "tilted.xml"
    f.write_text(xml)
    scene = load_scene(f)
    w, freq, n = 0.5, 50.0, 500
    s = true_signals(scene, freq, n)
    assert s.path == "kinematic"
    th = w * np.arange(n) / freq
    sa, ca = math.sin(alpha), math.cos(alpha)
    expect = np.stack([0 * th, 0 * th, w + 0 * th, np.sin(th) * sa * G, np.cos(th) * sa * G, ca * G + 0 * th], 1)
    np.testing.assert_allclose(s.of(0), expect, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="not steady"):
        true_signals(scene, freq, n, path="broadcast")


def _pendulum_reference(theta0, freq, n, m=1.0, L=0.5, r=0.05, b=0.05, h=1e-4):
    """I th'' = -m g L sin(th) - b th', I = m L^2 + 2/5 m r^2, by RK4 at step h (an independent
    integration), then the IMU on the bob: gyro (0, th', 0) and the specific force in the bob frame."""
    inertia = m * L**2 + 0.4 * m * r**2

    def acc(th, om):
        return (-m * G * L * math.sin(th) - b * om) / inertia

    per = round(1 / (freq * h))
    th, om, out = theta0, 0.0, []
    for k in range(n * per):
        if k % per == 0:
            a = acc(th, om)
            fx = -L * (math.cos(th) * a - math.sin(th) * om**2)
            fz = L * (math.sin(th) * a + math.cos(th) * om**2) + G
            out.append([0, om, 0, math.cos(th) * fx - math.sin(th) * fz, 0, math.sin(th) * fx + math.cos(th) * fz])

        def f(y):
            return (y[1], acc(y[0], y[1]))

        y = (th, om)
        k1 = f(y)
        k2 = f((y[0] + h / 2 * k1[0], y[1] + h / 2 * k1[1]))
        k3 = f((y[0] + h / 2 * k2[0], y[1] + h / 2 * k2[1]))
        k4 = f((y[0] + h * k3[0], y[1] + h * k3[1]))
        th += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        om += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return np.array(out)


def test_pendulum_agrees_with_an_independent_integration():
    scene = load_scene("pendulum")
    freq, n = 100.0, 300  # 3 s, about 2 periods
    s = true_signals(scene, freq, n)
    assert s.path == "stepped" and s.substeps == 20
    ref = _pendulum_reference(0.6, freq, n)
    # MuJoCo's RK4 at 0.5 ms and ours at 0.1 ms both have global errors far below 1e-8 on this
    # smooth problem; 1e-7 (rad/s and m/s^2, against signals of order 1 to 10) leaves room for the
    # different step sizes while catching a wrong sample time (a one-step shift costs ~1e-3).
    np.testing.assert_allclose(s.of(0), ref, rtol=0, atol=1e-7)


def test_chunked_rollout_continues_exactly(monkeypatch):
    """The stepped path runs in chunks; the result equals one unchunked rollout of the same inputs."""
    scene = load_scene("multirotor")
    import jax

    key = jax.random.key(3)
    freq, n = 400.0, 96
    monkeypatch.setattr(signals, "CHUNK", 32)
    chunked = true_signals(scene, freq, n, key=key)
    monkeypatch.setattr(signals, "CHUNK", 1 << 14)
    # The inputs of the chunks, built the same way and concatenated, in a single rollout.
    u_parts, last = [], None
    for start in range(0, n, 32):
        u, last = random_controls(scene, freq, 32, key, start=start, x0=last)
        u_parts.append(u)
    import mujoco
    from mujoco import rollout

    data = signals.start_state(scene)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(scene.model, spec))
    mujoco.mj_getState(scene.model, data, state, spec)
    _, sd = rollout.rollout(scene.model, data, state[None], np.concatenate(u_parts)[None])
    k = scene.substeps(freq)
    np.testing.assert_allclose(chunked.of(0), sd[0, ::k, 0:6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(chunked.of(1), sd[0, ::k, 6:12], rtol=0, atol=1e-12)
    # One rigid body: both IMUs read the same angular rate (their frames are aligned).
    np.testing.assert_allclose(chunked.of(0)[:, :3], chunked.of(1)[:, :3], rtol=0, atol=1e-12)
    assert np.std(chunked.of(0)[:, 3]) > 0.01  # it does move


def test_random_controls_are_gauss_markov_with_the_scene_figures():
    """Stationary AR(1) per actuator: variance std^2 and lag-1 correlation phi = exp(-dt/tau),
    checked on 6 x 40000 draws (SE of a variance ratio ~ sqrt(2(1+phi^2)/(1-phi^2)/N) ~ 0.07 here
    with phi ~ 0.99; tolerance 4 SE)."""
    import jax

    scene = load_scene("multirotor")
    u, _ = random_controls(scene, 400.0, 8000, jax.random.key(0))
    assert u.shape == (8000 * 5, 6)
    phi = math.exp(-scene.timestep / scene.numeric["gmwm_force_tau"][0])
    std = scene.numeric["gmwm_force_std"][0]
    assert abs(np.var(u) / std**2 - 1) < 4 * math.sqrt(2 * (1 + phi**2) / (1 - phi**2) / u.size)
    lag1 = np.mean(u[1:] * u[:-1]) / np.mean(u * u)
    assert abs(lag1 - phi) < 2e-3


def test_bad_arguments():
    scene = load_scene("static_bench")
    with pytest.raises(ValueError, match="path must be one of"):
        true_signals(scene, 100.0, 10, path="fast")
    with pytest.raises(ValueError, match="positive number of samples"):
        true_signals(scene, 100.0, 0)
    with pytest.raises(ValueError, match="static: path 'kinematic' does not apply"):
        true_signals(scene, 100.0, 10, path="kinematic")
    with pytest.raises(ValueError, match="dynamic: only path 'stepped'"):
        true_signals(load_scene("pendulum"), 100.0, 10, path="broadcast")


def test_latency_and_sample_and_hold_use_mujoco_sensor_history():
    """MuJoCo's sensor delay and interval: with latency = one IMU period the readings are the
    instantaneous ones one sample late (the first repeats the initial reading: the history is
    filled with it); with hold = two periods every other sample repeats the previous one. Exact:
    the same physics, only the read-out differs."""
    a = true_signals(load_scene("pendulum"), 100.0, 50).of(0)
    late = true_signals(load_scene("pendulum", latency=0.01), 100.0, 50).of(0)
    np.testing.assert_array_equal(late[1:], a[:-1])
    np.testing.assert_array_equal(late[0], a[0])
    held = true_signals(load_scene("pendulum", hold=0.02), 100.0, 50).of(0)
    np.testing.assert_array_equal(held[0::2], a[0::2])
    np.testing.assert_array_equal(held[1::2], a[0::2])
    with pytest.raises(ValueError, match="not a multiple of the scene's physics timestep"):
        load_scene("pendulum", latency=0.0003)
    with pytest.raises(ValueError, match="apply to a dynamic scene"):
        load_scene("static_bench", latency=0.01)
