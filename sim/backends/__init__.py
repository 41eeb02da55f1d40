"""Batched physics backends: the clean IMU signals of many randomized worlds of one scene at once.

Every backend has one function with the same signature,

    rollout_batch(scene, freq, n, keys, *, init=None, chunk=CHUNK) -> (B, n_imu, n, 6)

giving, for world ``b``, ``n`` IMU samples at ``freq`` Hz of every IMU of ``scene`` (channels
:data:`sim.signals.CHANNELS`: gyro xyz in rad/s, accelerometer xyz in m/s^2, each IMU's frame).
World ``b`` is driven by exactly the inputs :func:`sim.signals.true_signals` would draw from
``keys[b]`` (``random_controls`` chunk by chunk, ``chunk`` samples a chunk), so the backends can be
compared world by world and, with the default ``chunk``, world ``b`` of the C API backend *is*
``true_signals(scene, freq, n, key=keys[b]).values``. ``init`` optionally gives each world its own
initial state, ``(qpos (B, nq), qvel (B, nv))`` (see :func:`random_init`); by default every world
starts from the scene's keyframe ``start``.

- ``capi``: ``mujoco.rollout`` over the B worlds in C threads (float64; the reference).
- ``mjx``: ``mujoco.mjx``, pure JAX (jit, vmap over worlds, lax.scan over samples) in float64, so
  physics, noise, wavelet variance and GMWM fit compose in one device computation
  (:func:`sim.backends.mjx.make_rollout`). Extra ``mjx``.
- ``warp``: ``mujoco_warp`` (NVIDIA Warp kernels, float32; CUDA graphs on a GPU, also runs on the
  CPU). Extra ``warp``.

The backends step the physics, so they apply to dynamic scenes only: a static scene's signal is
constant (one forward pass, broadcast) and a prescribed motion needs no dynamics; use
:func:`sim.signals.true_signals` for those (MJX also refuses a model with no degrees of freedom).
They give instantaneous readings: a scene loaded with IMU latency or sample-and-hold
(``load_scene(..., latency=, hold=)``, MuJoCo's sensor history, which MJX and MJWarp do not model)
is refused.
"""

from ..signals import CHUNK, imu_columns
from ._common import (
    BACKENDS,
    INIT_SALT,
    available,
    batch_controls,
    check_args,
    first_input,
    get,
    initial_qpos_qvel,
    initial_states,
    random_init,
    scan_chunks,
    start_state,
)

__all__ = [
    "BACKENDS",
    "CHUNK",
    "INIT_SALT",
    "available",
    "batch_controls",
    "check_args",
    "first_input",
    "get",
    "imu_columns",
    "initial_qpos_qvel",
    "initial_states",
    "random_init",
    "scan_chunks",
    "start_state",
]
