"""Batches of controlled, contact-rich worlds: ``--control hold`` over B worlds at once, on the C
engine (``mujoco.rollout`` in threads), on MJX (pure JAX: jit, vmap over worlds, lax.scan over
samples, so it runs on a GPU) or on MuJoCo Warp (float32 kernels, CUDA graphs; the inputs drawn on
the host a chunk at a time, the servo inside ``mjw.step`` as MuJoCo's affine bias).

Each world is :func:`sim.control.controlled_signals` under a ``hold`` control: the robot's joint
motors become PD servos on the keyframe's pose (:func:`sim.control.servo_model`,
``gear * force = kp (q* - q) - kd qdot + gear u0``, clipped to the motors' ``ctrlrange``). The
servo is MuJoCo's affine actuator bias, so it is part of the model and MJX evaluates it in JAX inside
its step (``mjx.step``'s actuation stage), at every physics step, with the contacts, joint limits
and friction loss of the same model. World ``b``'s inputs are the baseline ``u0`` plus the
Gauss-Markov perturbation (std ``control.perturb``, correlation time :data:`HOLD_TAU`) drawn from
``keys[b]`` exactly as ``controlled_signals`` draws it: chunk ``c`` (``chunk`` samples) draws
``fold_in(key, first_step)``, continuing the previous chunk's last value. With the default
``chunk`` (:data:`sim.signals.CHUNK`) the C batch's world ``b`` *is*
``controlled_signals(scene, freq, n, control, keys[b]).values``; MJX draws the same normals and runs
the same recursion in JAX (a ``lax.scan``, where the C path uses ``scipy.signal.lfilter``; the two
differ by rounding, 1e-16 relative). ``control.settle`` seconds are simulated and dropped. ``init``
(``(qpos (B, nq), qvel (B, nv))``, see :func:`sim.backends.random_init`) gives each world its own
initial state; by default all start from the scene's keyframe.

Memory (MJX): a chunk's inputs are held for every world at once, ``B * chunk * substeps * nu * 8``
bytes, beside the result ``B * n_imu * n * 6 * 8``: 4096 worlds of the 12-motor quadruped at 100 Hz
(5 substeps) need 2 GB per 1024-sample chunk. Lower ``chunk`` for large B; the draws then differ
from ``controlled_signals``' (compare with the C batch at the same ``chunk``).
"""

from __future__ import annotations

import os
from functools import lru_cache

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from scipy.signal import lfilter

from ..control import HOLD_TAU, Control, check, gauss_markov, servo_model
from ..scene import Scene
from ..signals import CHANNELS, CHUNK
from . import check_args, imu_columns, initial_qpos_qvel, initial_states, scan_chunks, start_state

HOLD_BACKENDS = ("capi", "mjx", "warp")
STEP_BYTES = 1 << 28
"""Bound (bytes) on the states and sensor values one ``mujoco.rollout`` call returns (C batch)."""


def _setup(scene: Scene, control: Control):
    """The servo model, its baseline inputs ``u0`` and the perturbation std; refuses other controls."""
    if control.kind != "hold":
        raise ValueError(f"a hold batch needs control 'hold', got {control.kind!r}")
    control = check(scene, control)
    model, u0, _ = servo_model(scene, control.kp, control.kd)
    return control, model, u0, float(control.perturb or 0.0)


def gauss_markov_jax(key: jax.Array, steps: int, dim: int, std: float, tau: float, dt: float, x0=None, first=None):
    """The JAX twin of :func:`sim.control.gauss_markov` (same draws from ``key``, same recursion
    ``x_{k+1} = phi x_k + sqrt(1 - phi^2) std z_k``, ``phi = exp(-dt / tau)``), traceable:
    ``x0 = None`` starts from ``x_0 = std N(0, 1)``, else the block continues from the previous
    block's last value ``x0``; ``first`` (a traced bool) chooses between the two inside a jit."""
    if std == 0 or steps == 0:
        return jnp.zeros((steps, dim))
    phi = float(np.exp(-dt / tau))
    sd = std * float(np.sqrt(-np.expm1(-2.0 * dt / tau)))
    k0, k1 = jax.random.split(key)
    z = sd * jax.random.normal(k1, (steps, dim))
    if x0 is None:
        first, x0 = True, jnp.zeros(dim)
    elif first is None:
        first = False
    # A new process: x_0 is the stationary draw itself (no recursion into it).
    z = z.at[0].set(jnp.where(first, std * jax.random.normal(k0, (dim,)), z[0]))
    prev = jnp.where(first, 0.0, x0)

    def step(x, zk):
        x = phi * x + zk
        return x, x

    return jax.lax.scan(step, prev, z)[1]


# ------------------------------------------------------------------------------------------- C batch


def capi_batch(
    scene: Scene,
    freq: float,
    n: int,
    keys: jax.Array,
    control: Control,
    *,
    init=None,
    chunk: int = CHUNK,
    threads: int | None = None,
) -> np.ndarray:
    """Clean IMU signals of B held worlds, ``(B, n_imu, n, 6)`` float64 (rad/s, m/s^2), from
    ``mujoco.rollout`` with ``threads`` MjData (default: the machine's cores, at most B)."""
    control, model, u0, std = _setup(scene, control)
    b, k = check_args(scene, freq, n, keys, init, chunk)
    ns = round(control.settle * freq)
    total = n + ns
    threads = max(1, min(b, threads or os.cpu_count() or 1))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    state = initial_states(scene, b, init, model)
    cols, n_imu = imu_columns(scene), len(scene.imus)
    out = np.empty((b, n_imu, total, len(CHANNELS)))
    per_step = b * (state.shape[1] + model.nsensordata) * 8
    block = max(1, STEP_BYTES // per_step // k) * k
    inputs = _host_inputs(scene, model, u0, std, keys, k)
    last = None
    for start in range(0, total, chunk):
        m = min(chunk, total - start)
        u, last = inputs(start, m, last)
        for s in range(0, m * k, block):
            steps = min(block, m * k - s)
            states, sensordata = mj_rollout.rollout(model, datas, state, u[:, s : s + steps], nstep=steps)
            i0 = start + s // k
            rows = sensordata[:, ::k][:, :, cols]
            out[:, :, i0 : i0 + steps // k] = rows.reshape(b, steps // k, n_imu, len(CHANNELS)).transpose(0, 2, 1, 3)
            state = np.ascontiguousarray(states[:, -1])
    return out[:, :, ns:]


def bare_batch(
    scene: Scene, freq: float, n: int, keys: jax.Array, control: Control, *, init=None, threads: int | None = None
):
    """A benchmark floor for :func:`capi_batch`: ``(run, u)``, where ``run()`` is ``mujoco.rollout``
    (returning every step's sensor values, ``(B, n * substeps, nsensordata)``, overwritten by the next call)
    alone over the B held worlds' ``n * substeps`` physics steps in one call (``threads`` MjData,
    default the machine's cores, at most B), from the keyframe (or ``init``), with its inputs and
    outputs allocated beforehand (no chunks, no sample extraction, no settle); ``u`` (B, n *
    substeps, nu) are those inputs, the servo model's baseline ``u0`` plus
    ``gauss_markov(keys[b], n * substeps, nu, control.perturb, HOLD_TAU, timestep)``, one draw per
    world (so not ``capi_batch``'s chunked draws; the cost is the same)."""
    control, model, u0, std = _setup(scene, control)
    b, k = check_args(scene, freq, n, keys, init, CHUNK)
    steps = n * k
    state0 = initial_states(scene, b, init, model)
    u = np.stack([u0 + gauss_markov(key, steps, model.nu, std, HOLD_TAU, scene.timestep) for key in keys])
    threads = max(1, min(b, threads or os.cpu_count() or 1))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    states = np.empty((b, steps, state0.shape[1]))
    sensordata = np.empty((b, steps, model.nsensordata))

    def run():
        mj_rollout.rollout(model, datas, state0, u, nstep=steps, state=states, sensordata=sensordata)
        return sensordata

    return run, u


def _host_inputs(scene: Scene, model, u0, std: float, keys, k: int):
    """``inputs(start, m, last) -> (u (B, m * k, nu), last)``: each world's baseline plus its
    perturbation, :func:`sim.control.gauss_markov` for every world at once (numpy, float64): the
    draws of all worlds in one vmapped computation (the same numbers as one call per world's key),
    the recursion by one ``lfilter`` along time, so the inputs equal ``controlled_signals``' bit
    for bit."""
    phi = float(np.exp(-scene.timestep / HOLD_TAU))
    sd = std * float(np.sqrt(-np.expm1(-2.0 * scene.timestep / HOLD_TAU)))

    def inputs(start, m, last):
        b, steps = keys.shape[0], m * k
        u = np.broadcast_to(u0, (b, steps, model.nu)).copy()
        if not std:
            return u, last
        x0, z = (np.array(a) for a in _draws(steps, model.nu)(keys, start * k))
        if last is None:
            x0 = std * x0
            z[:, 0] = 0.0  # x_0 itself is the first value
            decay = phi ** np.arange(steps, dtype=np.float64)
        else:
            x0 = last
            decay = phi ** np.arange(1, steps + 1, dtype=np.float64)
        x = lfilter([sd], [1.0, -phi], z, axis=1) + decay[None, :, None] * x0[:, None, :]
        u += x
        return u, x[:, -1].copy()

    return inputs


@lru_cache(maxsize=16)
def _draws(steps: int, dim: int):
    @jax.jit
    def draws(keys, step):
        def one(key):
            k0, k1 = jax.random.split(jax.random.fold_in(key, step))
            return jax.random.normal(k0, (dim,)), jax.random.normal(k1, (steps, dim))

        return jax.vmap(one)(keys)

    return draws


def warp_batch(
    scene: Scene, freq: float, n: int, keys: jax.Array, control: Control, *, init=None, chunk: int = CHUNK, device=None
) -> np.ndarray:
    """Clean IMU signals of B held worlds, ``(B, n_imu, n, 6)`` (float32 physics returned as float64),
    stepped by MuJoCo Warp (:mod:`sim.backends.warp`) with the servo model and the same inputs as
    :func:`capi_batch` (drawn on the host, a chunk at a time). Needs the ``warp`` extra."""
    from .warp import rollout_batch

    control, model, u0, std = _setup(scene, control)
    _, k = check_args(scene, freq, n, keys, init, chunk)
    ns = round(control.settle * freq)
    inputs = _host_inputs(scene, model, u0, std, keys, k)
    y = rollout_batch(scene, freq, n + ns, keys, init=init, chunk=chunk, device=device, model=model, inputs=inputs)
    return y[:, :, ns:]


# ----------------------------------------------------------------------------------------------- MJX


@lru_cache(maxsize=8)
def make_mjx_rollout(scene: Scene, freq: float, n: int, control: Control, chunk: int = CHUNK):
    """The pure-JAX hold rollout of ``scene``: a function ``(keys (B,), qpos (B, nq), qvel (B, nv)) ->
    (B, n_imu, n, 6)`` float64 (rad/s, m/s^2), traceable (jit it, or call it inside a jitted pipeline
    with the noise and the fit). Needs the ``mjx`` extra."""
    from .mjx import step_fns

    control, model, u0, std = _setup(scene, control)
    k = scene.substeps(freq)
    nu, n_imu = model.nu, len(scene.imus)
    ns = round(control.settle * freq)
    total = n + ns
    _, sample = step_fns(scene, model)
    from mujoco import mjx

    d_ref = mjx.put_data(model, start_state(scene))
    u0 = jnp.asarray(u0)
    dt = scene.timestep

    def world(qpos, qvel, key):
        d = d_ref.replace(qpos=qpos, qvel=qvel)

        def run(d, x, start, m):
            if std:
                p = gauss_markov_jax(jax.random.fold_in(key, start * k), m * k, nu, std, HOLD_TAU, dt, x, start == 0)
                x = p[-1]
                u = u0 + p
            else:
                u = jnp.broadcast_to(u0, (m * k, nu))
            d, y = jax.lax.scan(sample, d, u.reshape(m, k, nu))
            return d, x, y

        y = scan_chunks(run, d, jnp.zeros(nu), total, chunk)
        return y[ns:].reshape(n, n_imu, len(CHANNELS)).transpose(1, 0, 2)

    def rollout(keys, qpos, qvel):
        return jax.vmap(world)(qpos, qvel, keys)

    return rollout


@lru_cache(maxsize=8)
def _jitted(scene: Scene, freq: float, n: int, control: Control, chunk: int):
    return jax.jit(make_mjx_rollout(scene, freq, n, control, chunk))


def mjx_batch(
    scene: Scene, freq: float, n: int, keys: jax.Array, control: Control, *, init=None, chunk: int = CHUNK
) -> jax.Array:
    """Clean IMU signals of B held worlds, ``(B, n_imu, n, 6)`` float64 JAX array (rad/s, m/s^2),
    stepped by MJX (compiled once per scene, frequency, length, control and chunk)."""
    _setup(scene, control)
    b, _ = check_args(scene, freq, n, keys, init, chunk)
    qpos, qvel = (jnp.asarray(a, jnp.float64) for a in initial_qpos_qvel(scene, b, init))
    return _jitted(scene, float(freq), int(n), control, int(chunk))(keys, qpos, qvel)


def hold_batch(scene: Scene, freq: float, n: int, keys: jax.Array, control: Control, *, backend: str = "capi", **kw):
    """B held worlds on ``backend`` (``capi``, ``mjx`` or ``warp``); see the module docstring."""
    if backend == "capi":
        return capi_batch(scene, freq, n, keys, control, **kw)
    if backend in ("mjx", "warp"):
        from . import available

        if not available(backend):
            raise ImportError(f"backend {backend!r} is not installed: pip install -e '.[{backend}]'")
        return (mjx_batch if backend == "mjx" else warp_batch)(scene, freq, n, keys, control, **kw)
    raise ValueError(f"unknown hold backend {backend!r}; expected one of {', '.join(HOLD_BACKENDS)}")
