"""Control that makes sense: a quadruped that stands, a quadrotor that hovers, recorded inputs."""

from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest
from mujoco import rollout

from sim import control as C
from sim.scene import load_scene
from sim.signals import start_state, true_signals

MODELS = Path(__file__).parent / "models"
QUADRUPED = MODELS / "quadruped.xml"
QUADROTOR = MODELS / "quadrotor.xml"
KEY = jax.random.key(0)


def test_hold_stands_for_60_s():
    # Done when: --imu-site imu --keyframe home --control hold stands for 60 s, the base within
    # 2 cm of the keyframe's height and the mean accel_z 9.81 +- 0.05 m/s^2.
    s = load_scene(QUADRUPED, imu_sites=["imu"], keyframe="home")
    sig, info = C.controlled_signals(s, 50.0, 3000, C.Control(kind="hold", settle=1.0), KEY)
    assert info["servos"] == 12 and sig.values.shape == (1, 3000, 6)
    acc = sig.values[0, :, 3:]
    assert abs(acc[:, 2].mean() - 9.81) < 0.05
    assert np.abs(sig.values[0, -500:, :3]).max() < 1e-3  # standing still, not tumbling
    # The base height along the same physics (the servo model and inputs hold uses).
    model, u0, _ = C.servo_model(s, C.Control().kp, C.Control().kd)
    d = start_state(s)
    h0 = float(d.qpos[2])
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, d, x0, spec)
    steps = round(61.0 / s.timestep)
    states, _ = rollout.rollout(model, d, x0[None], np.broadcast_to(u0, (1, steps, model.nu)).copy(), nstep=steps)
    height = states[0, :, 1 + 2]  # FULLPHYSICS: time, then qpos
    assert np.abs(height - h0).max() < 0.02
    # Without the servos (the zero torques of the keyframe's ctrl), the same robot collapses.
    states, _ = rollout.rollout(s.model, d, x0[None], np.zeros((1, 1000, model.nu)), nstep=1000)
    assert h0 - states[0, -1, 3] > 0.05


def test_hold_perturbations_make_it_vibrate_and_are_seeded():
    s = load_scene(QUADRUPED, imu_sites=["imu"], keyframe="home")
    ctl = C.Control(kind="hold", perturb=0.02, settle=0.5)
    a, _ = C.controlled_signals(s, 50.0, 200, ctl, KEY)
    b, _ = C.controlled_signals(s, 50.0, 200, ctl, KEY)
    c, _ = C.controlled_signals(s, 50.0, 200, C.Control(kind="hold", settle=0.5), KEY)
    assert np.array_equal(a.values, b.values)
    gyro_std = a.values[0, :, :3].std(axis=0)
    assert (gyro_std > 10 * c.values[0, :, :3].std(axis=0)).all() and gyro_std.max() < 1.0


def test_hover_stays_near_its_start():
    s = load_scene(QUADROTOR, keyframe="hover")
    pos = C.hover_track(s, 50.0, 500, C.Control(kind="hover"), KEY)  # 10 s
    assert np.linalg.norm(pos - pos[0], axis=1).max() < 0.5
    assert np.linalg.norm(pos - pos[0], axis=1).max() > 0.005  # it manoeuvres
    sig, info = C.controlled_signals(s, 50.0, 500, C.Control(kind="hover"), KEY)
    assert info["kind"] == "hover" and abs(sig.values[0, :, 5].mean() - 9.81) < 0.1
    # Today's random inputs (zero mean) let it fall: the thrust balancing the weight is the controller's.
    rnd = load_scene(QUADROTOR, keyframe="hover")
    assert abs(true_signals(rnd, 50.0, 10).values[0, :, 5].mean() - 9.81) > 5.0  # 0.2 s: falling, not yet landed


@pytest.mark.slow
def test_hover_for_60_s():
    s = load_scene(QUADROTOR, keyframe="hover")
    pos = C.hover_track(s, 100.0, 6000, C.Control(kind="hover"), KEY)
    assert np.linalg.norm(pos - pos[0], axis=1).max() < 0.5


def test_hover_needs_a_free_body_and_thrusters():
    with pytest.raises(ValueError, match="hover needs a free-flying body"):
        C.check(load_scene("pendulum"), C.Control(kind="hover"))
    with pytest.raises(ValueError, match="hover needs thrusters"):
        C.check(load_scene(QUADRUPED, imu_sites=["imu"]), C.Control(kind="hover"))


def test_recorded_inputs_are_applied_with_a_zero_order_hold(tmp_path):
    s = load_scene(QUADROTOR, keyframe="hover")
    f = tmp_path / "u.csv"
    # Rotor order swapped in the header: columns are matched by name.
    f.write_text("t,thrust2,thrust1,thrust3,thrust4\n0,3.2495625,3.2495625,3.2495625,3.2495625\n0.5,0,0,0,0\n")
    sig, info = C.controlled_signals(s, 50.0, 50, C.parse(str(f)), KEY)
    az = sig.values[0, :, 5]
    assert np.abs(az[:25] - 9.81).max() < 1e-6  # hovering on the keyframe's thrust
    assert np.abs(az[26:35]).max() < 1.0  # falling (air drag only) once the rotors stop, before the floor
    assert info["rows"] == 2 and len(info["sha256"]) == 64
    bad = tmp_path / "bad.csv"
    bad.write_text("t,a,b\n0,1,2\n")
    with pytest.raises(ValueError, match=r"2 input columns after t, but the model has 4 actuators \(thrust1, thrust2"):
        C.check(s, C.parse(str(bad)))
    bad.write_text("t,a,b,c,d\n0,1,2,3,4\n0,1,2,3,4\n")
    with pytest.raises(ValueError, match="t must increase, row 3 has t = 0 after 0"):
        C.check(s, C.parse(str(bad)))
    with pytest.raises(ValueError, match="does not exist"):
        C.parse(str(tmp_path / "none.csv"))
    with pytest.raises(ValueError, match=r"unknown control 'fly'; expected one of random, hold, hover, none"):
        C.parse("fly")
    with pytest.raises(ValueError, match="control applies to a dynamic"):
        C.check(load_scene("static_bench"), C.Control(kind="hold"))


def test_random_with_settling_drops_the_first_seconds():
    s = load_scene("multirotor")
    full = true_signals(s, 100.0, 150, key=KEY).values
    sig, info = C.controlled_signals(s, 100.0, 100, C.Control(kind="random", settle=0.5), KEY)
    assert np.array_equal(sig.values, full[:, 50:]) and info["settle"] == 0.5


def test_gauss_markov_perturbation_is_stationary_with_its_correlation():
    # std 0.5, phi = exp(-dt/tau) = exp(-0.05); 2e5 steps give an effective sample of about
    # N (1 - phi) / (1 + phi) = 5e3: the std's SE is 0.5 / sqrt(2 * 5e3) = 0.005, the lag-1
    # correlation's sqrt((1 - phi^2) / N) = 7e-4.
    x = C.gauss_markov(jax.random.key(1), 200_000, 2, 0.5, 0.2, 0.01)
    phi = np.exp(-0.05)
    assert np.abs(x.std(axis=0) - 0.5).max() < 4 * 0.005
    assert abs(np.corrcoef(x[1:, 0], x[:-1, 0])[0, 1] - phi) < 4 * 7e-4
    assert abs(x[0, 0]) < 3 and np.abs(x[:1000].std() - 0.5) < 0.25  # stationary from the first step


def test_hold_keeps_position_servos_and_their_keyframe_targets(tmp_path):
    # A Menagerie-style position actuator keeps its gains; its target is the keyframe's ctrl.
    f = tmp_path / "arm.xml"
    f.write_text(
        '<mujoco><option timestep="0.002"/><worldbody><body name="a" pos="0 0 1"><joint name="j" axis="0 1 0"/>'
        '<geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/><site name="imu" pos="0.3 0 0"/></body>'
        '</worldbody><actuator><position name="p" joint="j" kp="200" kv="5"/></actuator>'
        '<keyframe><key name="home" qpos="0.1" ctrl="0.3"/></keyframe></mujoco>'
    )
    s = load_scene(f, imu_sites=["imu"], keyframe="home")
    model, u0, converted = C.servo_model(s, 100.0, 2.0)
    assert converted == 0 and u0.tolist() == [0.3] and model.actuator_gainprm[0, 0] == 200.0
    C.controlled_signals(s, 100.0, 300, C.Control(kind="hold"), KEY)
    d = start_state(s)
    for _ in range(1500):
        d.ctrl[:] = u0
        mujoco.mj_step(model, d)
    assert abs(d.qpos[0] - 0.3) < 0.05  # settles near the target, less the gravity sag


def test_hold_servo_statics_and_the_keyframe_ctrl_as_feed_forward(tmp_path):
    # A 1 kg arm, centre of mass 0.15 m from a hinge about y: gravity's torque is
    # tau_g(q) = m g 0.15 cos q. The servo's equilibrium solves kp (q* - q) + u0 + tau_g(q) = 0:
    # with u0 = -tau_g(q*) (the keyframe's ctrl) it is q*, without it q* + d, kp d = tau_g(q* + d).
    from scipy.optimize import brentq

    def model(ctrl):
        f = tmp_path / f"arm{ctrl}.xml"
        f.write_text(
            '<mujoco><option timestep="0.001" integrator="implicitfast"/><worldbody><body name="a" pos="0 0 1">'
            '<joint name="j" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>'
            '<site name="imu" pos="0.3 0 0"/></body></worldbody><actuator><motor name="m" joint="j" gear="2"/>'
            f'</actuator><keyframe><key name="home" qpos="0.1" ctrl="{ctrl}"/></keyframe></mujoco>'
        )
        return load_scene(f, imu_sites=["imu"], keyframe="home")

    tau = lambda q: 1.0 * 9.81 * 0.15 * np.cos(q)  # noqa: E731
    kp = 100.0
    sag = 0.1 + brentq(lambda d: kp * d - tau(0.1 + d), 0, 1)
    # A keyframe ctrl equal to the joint's position is a pose, not a torque: no feed-forward.
    for ctrl, want in ((-tau(0.1) / 2, 0.1), (0.0, sag), (0.1, sag)):
        s = model(ctrl)  # the motor's gear 2: a ctrl of -tau/2 is a torque of -tau
        m, u0, converted = C.servo_model(s, kp, 2.0)
        assert converted == 1 and u0.tolist() == [0.1]
        d = start_state(s)
        for _ in range(4000):
            d.ctrl[:] = u0
            mujoco.mj_step(m, d)
        assert abs(d.qpos[0] - want) < 1e-6, (ctrl, d.qpos[0], want)


def test_gauss_markov_blocks_continue_one_another():
    # x_{k+1} = phi x_k + sqrt(1 - phi^2) std z_k, the second block starting from the first's end.
    a = C.gauss_markov(jax.random.key(3), 100, 2, 1.0, 0.5, 0.01)
    b = C.gauss_markov(jax.random.key(4), 100, 2, 1.0, 0.5, 0.01, x0=a[-1])
    phi = np.exp(-0.02)
    sd = np.sqrt(1 - phi**2)
    z = np.asarray(jax.random.normal(jax.random.split(jax.random.key(4))[1], (100, 2)))
    want = np.empty_like(b)
    x = a[-1]
    for k in range(100):
        x = phi * x + sd * z[k]
        want[k] = x
    assert np.abs(b - want).max() < 1e-12
