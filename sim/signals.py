"""True (noise-free) IMU signals of a scene, sampled at the IMU's frequency.

Sample ``k`` is the sensor reading at ``t_k = k / freq``: gyro (rad/s) then accelerometer
(specific force, m/s^2), each in its IMU's frame. Three paths, chosen from the scene's motion,
so that no more physics runs than the scene needs:

- ``broadcast``: the signal is constant in time (a static scene, or a prescribed constant-rate
  motion whose readings are the same at every phase, which is checked); one evaluation is
  returned with a time axis of length 1, to be broadcast. Cost: one forward pass, whatever N.
- ``kinematic``: a prescribed motion whose readings vary; ``qpos(t)`` is integrated from the
  keyframe's constant ``qvel`` and ``mj_inverse`` (``qacc = 0``) evaluates positions,
  velocities, accelerations and sensors per sample, without dynamics.
- ``stepped``: ``mujoco.rollout`` steps the physics in chunks (bounded memory), ``substeps``
  physics steps per IMU sample; an actuated scene is driven by random inputs (first-order
  Gauss-Markov, from the seed). In ``mj_step`` the sensors are evaluated before the state is
  integrated, so step ``i * substeps`` of a chunk holds the reading at that sample's time.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from tqdm.auto import tqdm

from .imu_models import x64  # noqa: F401  (float64: this path does not go through the noise models)
from .scene import Scene

PATHS = ("auto", "broadcast", "kinematic", "stepped")
CHUNK = 1 << 14
"""IMU samples per rollout chunk (the chunk's states and sensor values are held in memory)."""
STEADY_RTOL = 1e-12
"""A prescribed motion is steady when its readings at several phases agree to this (relative to g)."""
CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")


@dataclass(frozen=True, eq=False)
class TrueSignals:
    """The clean signals of every IMU of a scene: ``values[i, k, c]`` for IMU ``i``, sample ``k``,
    channel ``c`` in :data:`CHANNELS` order. A constant signal has a time axis of length 1."""

    scene: str
    imus: tuple[str, ...]
    freq: float
    n: int
    values: np.ndarray
    path: str
    substeps: int

    @property
    def constant(self) -> bool:
        return self.values.shape[1] == 1

    def of(self, imu: int = 0) -> np.ndarray:
        """One IMU's ``(n, 6)`` signal (a read-only broadcast view when constant)."""
        return np.broadcast_to(self.values[imu], (self.n, len(CHANNELS)))


def _read(scene: Scene, data: mujoco.MjData) -> np.ndarray:
    return np.stack(
        [np.concatenate([data.sensordata[i.gyro : i.gyro + 3], data.sensordata[i.accel : i.accel + 3]]) for i in scene.imus]
    )


def start_state(scene: Scene) -> mujoco.MjData:
    """A fresh ``MjData`` at the scene's keyframe (``start`` unless the scene names another; the
    model's defaults when it has none)."""
    data = mujoco.MjData(scene.model)
    name = getattr(scene, "keyframe", None) or "start"
    key = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_KEY, name)
    if key >= 0:
        mujoco.mj_resetDataKeyframe(scene.model, data, key)
    return data


def imu_columns(scene: Scene) -> np.ndarray:
    """The ``sensordata`` indices of every IMU's six channels, IMU by IMU in :data:`CHANNELS` order."""
    return np.concatenate([np.r_[i.gyro : i.gyro + 3, i.accel : i.accel + 3] for i in scene.imus])


def full_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``data``'s full physics state (``mjSTATE_FULLPHYSICS``, sized by ``model``): what
    ``mujoco.rollout`` starts from and continues."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


def _inverse_at(scene: Scene, data: mujoco.MjData, qpos0: np.ndarray, t: float) -> np.ndarray:
    mujoco.mj_integratePos(scene.model, qpos := qpos0.copy(), data.qvel, t)
    data.qpos[:] = qpos
    data.qacc[:] = 0.0
    mujoco.mj_inverse(scene.model, data)
    return _read(scene, data)


def _prescribed(scene: Scene, freq: float, n: int, path: str, progress: bool) -> tuple[np.ndarray, str]:
    data = start_state(scene)
    qpos0 = data.qpos.copy()
    first = _inverse_at(scene, data, qpos0, 0.0)
    if path in ("auto", "broadcast"):
        # Readings at incommensurate phases (and at the end of the recording) equal the first: steady.
        phases = [0.37, 1.913, 13.1, (n - 1) / freq]
        gap = max(float(np.max(np.abs(_inverse_at(scene, data, qpos0, t) - first))) for t in phases)
        if gap <= STEADY_RTOL * 9.81:
            return first[:, None, :], "broadcast"
        if path == "broadcast":
            raise ValueError(
                f"scene {scene.name!r}: the prescribed motion is not steady (readings differ by {gap:.3g}); "
                "use path 'kinematic'"
            )
    out = np.empty((len(scene.imus), n, len(CHANNELS)))
    for k in tqdm(range(n), disable=not progress, desc=f"{scene.name} kinematics", unit="sample", miniters=n // 100 + 1):
        out[:, k] = _inverse_at(scene, data, qpos0, k / freq)
    return out, "kinematic"


def random_controls(scene: Scene, freq: float, n: int, key: jax.Array, *, start: int = 0, x0=None):
    """Random actuator inputs for samples ``start .. start + n`` (``n * substeps`` physics steps):
    a first-order Gauss-Markov process per actuator at the physics rate,
    ``u_{k+1} = phi u_k + sqrt(1 - phi^2) std z_k``, ``phi = exp(-dt / tau)``, stationary from the
    first step, with ``tau`` and ``std`` from the scene's numerics ``gmwm_force_tau`` (s) and
    ``gmwm_force_std`` (actuator units). Chunks continue one another exactly given ``x0``
    (the state after the previous chunk); each chunk's draws come from ``fold_in(key, start)``.
    Returns ``(u, last)`` as float64 arrays of shape ``(n * substeps, nu)`` and ``(nu,)``."""
    u, last = random_controls_jax(scene, freq, n, key, start=start, x0=x0)
    return np.asarray(u), np.asarray(last)


def random_controls_jax(scene: Scene, freq: float, n: int, key: jax.Array, *, start: int = 0, x0=None):
    """:func:`random_controls` as JAX arrays, traceable in ``key`` (and ``x0``): the batched backends
    vmap it over the worlds' keys inside ``jit``, so the inputs never leave the device."""
    nu = scene.model.nu
    k = scene.substeps(freq)
    dt = scene.timestep
    tau = scene.numeric.get("gmwm_force_tau", (0.05,))[0]
    std = scene.numeric.get("gmwm_force_std", (1.0,))[0]
    phi = float(np.exp(-dt / tau))
    sd = std * float(np.sqrt(-np.expm1(-2.0 * dt / tau)))
    k_first, k_steps = jax.random.split(key)
    z = jax.random.normal(jax.random.fold_in(k_steps, start), (n * k, nu))
    if x0 is None:
        x0 = std * jax.random.normal(k_first, (nu,))
    last, u = _ar1(jnp.asarray(x0, jnp.float64), z, phi, sd)
    return u, last


@jax.jit
def _ar1(x0, z, phi, sd):
    def step(x, zk):
        x = phi * x + sd * zk
        return x, x

    last, u = jax.lax.scan(step, x0, z)
    return last, jnp.concatenate([x0[None], u[:-1]])


def _stepped(scene: Scene, freq: float, n: int, key: jax.Array, progress: bool) -> np.ndarray:
    model = scene.model
    k = scene.substeps(freq)
    data = start_state(scene)
    if scene.latency:
        _fill_history(scene, data)
    state = full_state(model, data)
    out = np.empty((len(scene.imus), n, len(CHANNELS)))
    cols = imu_columns(scene)
    u_last = None
    with tqdm(total=n, disable=not progress, desc=f"{scene.name} physics", unit="sample") as bar:
        for start in range(0, n, CHUNK):
            m = min(CHUNK, n - start)
            control = None
            if model.nu:
                control, u_last = random_controls(scene, freq, m, key, start=start, x0=u_last)
                control = control[None]
            states, sensordata = mj_rollout.rollout(model, data, state[None], control, nstep=m * k)
            out[:, start : start + m] = (
                sensordata[0, ::k][:, cols].reshape(m, len(scene.imus), len(CHANNELS)).transpose(1, 0, 2)
            )
            state = states[0, -1]  # the state after the chunk's last step: the next chunk's start
            bar.update(m)
    return out


def _fill_history(scene: Scene, data: mujoco.MjData) -> None:
    """The IMU was running before t = 0: fill each delayed sensor's history with the initial
    (instantaneous) reading, instead of MuJoCo's zeros, so the first ``latency`` seconds read it."""
    ref = mujoco.MjData(scene.instant)
    ref.qpos[:], ref.qvel[:], ref.act[:] = data.qpos, data.qvel, data.act
    mujoco.mj_forward(scene.instant, ref)
    model, dt = scene.model, scene.timestep
    for i in range(model.nsensor):
        ns, dim, adr = int(model.sensor_history[i, 0]), int(model.sensor_dim[i]), int(model.sensor_adr[i])
        times = np.ascontiguousarray(-dt * np.arange(ns)[::-1, None], dtype=np.float64)
        values = np.ascontiguousarray(np.tile(ref.sensordata[adr : adr + dim], (ns, 1)))
        mujoco.mj_initSensorHistory(model, data, i, times, values, 0.0)


def true_signals(
    scene: Scene,
    freq: float,
    n: int,
    *,
    key: jax.Array | None = None,
    path: str = "auto",
    progress: bool = False,
) -> TrueSignals:
    """Sample every IMU of ``scene`` ``n`` times at ``freq`` Hz (see the module docstring for the
    paths). ``key`` drives the random inputs of an actuated dynamic scene; ``path='stepped'``
    forces the physics to be stepped even where a cheaper path exists (for benchmarks)."""
    if path not in PATHS:
        raise ValueError(f"path must be one of {', '.join(PATHS)}, got {path!r}")
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive number of samples, got {n!r}")
    substeps = scene.substeps(freq)
    key = jax.random.key(0) if key is None else key
    if path == "stepped" or (scene.motion == "dynamic" and path == "auto"):
        if scene.motion != "dynamic":
            # The benchmark's baseline: the same scene stepped once per sample.
            scene = _stepped_every_sample(scene, freq)
        values, used = _stepped(scene, freq, n, key, progress), "stepped"
    elif scene.motion == "dynamic":
        raise ValueError(f"scene {scene.name!r} is dynamic: only path 'stepped' applies, not {path!r}")
    elif scene.motion == "static":
        if path == "kinematic":
            raise ValueError(f"scene {scene.name!r} is static: path 'kinematic' does not apply")
        data = start_state(scene)
        mujoco.mj_forward(scene.model, data)
        values, used = _read(scene, data)[:, None, :], "broadcast"
    else:
        values, used = _prescribed(scene, freq, n, path, progress)
    return TrueSignals(scene.name, tuple(i.name for i in scene.imus), float(freq), int(n), values, used, substeps)


def _stepped_every_sample(scene: Scene, freq: float) -> Scene:
    model = copy.copy(scene.model)
    model.opt.timestep = 1.0 / freq
    return replace(scene, model=model, motion="dynamic")


def bare_rollout(scene: Scene, freq: float, n: int, key: jax.Array | None = None):
    """A benchmark baseline: a zero-argument function running ``mujoco.rollout`` alone over the
    ``n * substeps`` physics steps of ``true_signals``' stepped path, in one call, with its inputs
    (the same random controls) and outputs allocated beforehand."""
    if scene.motion != "dynamic":
        scene = _stepped_every_sample(scene, freq)
    k = scene.substeps(freq)
    data = start_state(scene)
    state0 = full_state(scene.model, data)
    control = None
    if scene.model.nu:
        control = random_controls(scene, freq, n, jax.random.key(0) if key is None else key)[0][None]
    states = np.empty((1, n * k, state0.size))
    sensordata = np.empty((1, n * k, scene.model.nsensordata))

    def run():
        mj_rollout.rollout(scene.model, data, state0[None], control, nstep=n * k, state=states, sensordata=sensordata)

    return run


def fill_history(scene: Scene, data: mujoco.MjData) -> None:
    """Public name of :func:`_fill_history` (the controlled paths of :mod:`sim.control` use it)."""
    _fill_history(scene, data)
