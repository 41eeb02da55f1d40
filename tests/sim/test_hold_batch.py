"""Batches of held (``--control hold``) quadruped worlds: the C batch against ``controlled_signals``
and MJX against the C batch.

Tolerances:

- C batch vs ``controlled_signals``: bit for bit (the same servo model, the same draws through the
  same ``gauss_markov``, the same ``mujoco.rollout`` calls chunk by chunk).
- MJX (float64) vs the C batch: ``MJX_HOLD_ATOL`` (rad/s and m/s^2; readings reach ~20 m/s^2 at
  the feet's landing). Before the feet touch, both are the same float64 rigid-body algebra: 4e-14
  (seen). With contacts, every step solves a contact problem (four sphere-plane contacts, pyramidal
  friction cones, joint limits, friction loss) by Newton's method in both, stopped when the cost
  improves by less than ``opt.tolerance = 1e-8`` relative, from different warm starts and line
  searches. A cost within ``tol`` of its minimum puts the accelerations within ``sqrt(tol) = 1e-4``
  relative of the solution (the cost is quadratic near it): 1e-3 m/s^2 at 10 m/s^2, an a-priori
  bound per step; Newton's quadratic convergence makes the real gap far smaller (9e-6 m/s^2 on the
  accelerometer and 8e-7 rad/s on the gyro, seen at the landing of perturbed starts, 1e-7 once
  standing). The stance is a stable, damped equilibrium under the servos, so the gaps do not grow.
  ``1e-4`` lies between the seen gap (10x below) and the a-priori bound (10x above); a real
  modelling difference (an input one step late, the servo's damping or bias lost, a missed
  acceleration stage) moves the readings by >= 1e-2 (the 0.02 rad perturbation at kp = 100 N m/rad).
- MuJoCo Warp (float32) vs the C batch: ``WARP_HOLD_ATOL = 1e-2``. Float32's unit roundoff 6e-8
  puts a contact solution within ``sqrt(6e-8) = 2.4e-4`` relative of the float64 one at best (the
  same quadratic-cost argument), 2.4e-3 m/s^2 at 10 m/s^2; 1e-2 is 4x that, over 20 samples.
  Passed with mujoco-warp 4.0.0 on a CPU (warp's CPU device); not yet run on a GPU.
- The perturbation in JAX vs ``gauss_markov`` (scipy's lfilter): the same draws and recursion,
  1e-15 relative.
"""

from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest

from sim import backends
from sim import control as C
from sim.backends import hold
from sim.scene import load_scene

QUADRUPED = Path(__file__).parent / "models" / "quadruped.xml"
MJX_HOLD_ATOL = 1e-4
KEY = jax.random.key(4)
WARP_HOLD_ATOL = 1e-2
needs_warp = pytest.mark.skipif(not backends.available("warp"), reason="extra 'warp' (mujoco-warp) not installed")
needs_mjx = pytest.mark.skipif(not backends.available("mjx"), reason="extra 'mjx' (mujoco-mjx) not installed")


def _scene():
    return load_scene(QUADRUPED, imu_sites=["imu"], keyframe="home")


def test_capi_hold_batch_is_controlled_signals():
    scene = _scene()
    ctl = C.Control(kind="hold", perturb=0.02, settle=0.1)
    keys = jax.random.split(KEY, 2)
    y = hold.capi_batch(scene, 100.0, 40, keys, ctl, threads=2)
    assert y.shape == (2, 1, 40, 6)
    for b in range(2):
        np.testing.assert_array_equal(y[b], C.controlled_signals(scene, 100.0, 40, ctl, keys[b])[0].values)
    assert np.abs(y[0] - y[1]).max() > 1e-3  # the worlds' perturbations differ
    # Several chunks continue one another (the perturbation and the state), at any rollout block. Each
    # rollout call restarts the contact solver's warm start (not part of MuJoCo's physics state), so
    # the solver reaches the same solution by another path: equal to ~1e-14 (seen), 1e-9 allowed
    # (the solver's own tolerance is 1e-8 relative; an input or state lost at a call boundary is >= 1e-3).
    ref = hold.capi_batch(scene, 100.0, 40, keys, ctl, chunk=25)  # 50 samples with the settling: two chunks
    old = hold.STEP_BYTES
    try:
        hold.STEP_BYTES = 1  # one sample per rollout call
        blocks = hold.capi_batch(scene, 100.0, 40, keys, ctl, chunk=25, threads=1)
    finally:
        hold.STEP_BYTES = old
    np.testing.assert_allclose(blocks, ref, rtol=0, atol=1e-9)


def test_gauss_markov_jax_is_gauss_markov():
    key = jax.random.key(9)
    first = C.gauss_markov(key, 300, 3, 0.02, 0.05, 0.002)
    np.testing.assert_allclose(hold.gauss_markov_jax(key, 300, 3, 0.02, 0.05, 0.002), first, rtol=1e-13, atol=1e-17)
    more = C.gauss_markov(jax.random.fold_in(key, 1), 200, 3, 0.02, 0.05, 0.002, first[-1])
    got = jax.jit(lambda k, x, f: hold.gauss_markov_jax(k, 200, 3, 0.02, 0.05, 0.002, x, f))(
        jax.random.fold_in(key, 1), first[-1], False
    )
    np.testing.assert_allclose(got, more, rtol=1e-13, atol=1e-17)
    assert abs(first[0, 0] - first[1, 0]) < abs(first[0, 0] - more[0, 0]) + 0.02  # a slow process, not white


def test_hold_batch_refuses_other_controls():
    with pytest.raises(ValueError, match="needs control 'hold'"):
        hold.hold_batch(_scene(), 100.0, 10, jax.random.split(KEY, 2), C.Control(kind="random"))
    with pytest.raises(ValueError, match="unknown hold backend 'gpu'; expected one of capi, mjx, warp"):
        hold.hold_batch(_scene(), 100.0, 10, jax.random.split(KEY, 2), C.Control(kind="hold"), backend="gpu")


@needs_mjx
@pytest.mark.slow  # MJX compiles the contact model for about a minute on a CPU
def test_mjx_hold_matches_capi():
    scene = _scene()
    ctl = C.Control(kind="hold", perturb=0.02, settle=0.05)
    keys = jax.random.split(KEY, 3)
    init = backends.random_init(scene, keys, qpos_std=0.01, qvel_std=0.05)  # each world its own start
    ref = hold.capi_batch(scene, 100.0, 60, keys, ctl, init=init, chunk=25)  # two chunks and a remainder
    y = hold.hold_batch(scene, 100.0, 60, keys, ctl, init=init, chunk=25, backend="mjx")
    assert y.shape == ref.shape and y.dtype == np.float64
    np.testing.assert_allclose(np.asarray(y), ref, rtol=0, atol=MJX_HOLD_ATOL)
    assert np.abs(ref[0] - ref[1]).max() > 1e-2  # the comparison sees each world's own inputs
    assert abs(ref[:, 0, :, 5].mean() - 9.81) < 0.5  # standing: the accelerometer carries the weight


@needs_warp
def test_warp_hold_matches_capi():
    scene = _scene()
    ctl = C.Control(kind="hold", perturb=0.1)  # 0.1 rad: readings move by ~1 against the 1e-2 allowed
    keys = jax.random.split(KEY, 3)
    ref = hold.capi_batch(scene, 100.0, 20, keys, ctl, chunk=8)
    y = hold.hold_batch(scene, 100.0, 20, keys, ctl, chunk=8, backend="warp")
    assert y.shape == ref.shape
    np.testing.assert_allclose(y, ref, rtol=0, atol=WARP_HOLD_ATOL)
    assert np.abs(ref[0] - ref[1]).max() > 0.1


def test_bare_batch_is_a_plain_mj_step_loop():
    """The benchmark floor steps the same physics as a Python loop of ``mj_step`` from each world's
    initial state under its inputs (``u0`` plus a 0.02 rad perturbation per world)."""
    scene = _scene()
    ctl = C.Control(kind="hold", perturb=0.02)
    keys = jax.random.split(KEY, 2)
    qpos, qvel = backends.initial_qpos_qvel(scene, 2, None)
    qpos[:, 7:] += np.array([[0.01], [-0.02]])  # hinge angles (rad) off the keyframe, the free joint kept
    qvel[1] += 0.05
    init = (qpos, qvel)
    run, u = hold.bare_batch(scene, 100.0, 3, keys, ctl, init=init, threads=2)
    sens = run()
    model, u0, _ = C.servo_model(scene, ctl.kp, ctl.kd)
    k = scene.substeps(100.0)
    assert u.shape == sens.shape[:2] + (model.nu,) == (2, 3 * k, model.nu)
    assert 0.005 < np.abs(u - u0).max() < 0.2  # perturbed, within 10 std
    for b in range(2):
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
        d.qpos[:], d.qvel[:] = np.asarray(init[0][b]), np.asarray(init[1][b])
        want = []
        for i in range(3 * k):
            d.ctrl[:] = u[b, i]
            mujoco.mj_step(model, d)
            want.append(d.sensordata.copy())
        np.testing.assert_allclose(sens[b], np.array(want), rtol=0, atol=1e-12)
