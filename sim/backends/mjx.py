"""The MJX backend: ``mujoco.mjx`` in pure JAX, float64 (jit, vmap over worlds, lax.scan over samples).

:func:`make_rollout` returns the traceable function ``(keys, qpos, qvel) -> (B, n_imu, n, 6)``
itself, so the physics can sit inside a larger jitted computation (noise, wavelet variance, GMWM
fit) and never leave the device; :func:`rollout_batch` is that function jitted, with the common
signature of :mod:`sim.backends`.

Two MJX traps are handled here (mujoco-mjx 3.17.0):

- ``mjx.forward`` returns before the acceleration-stage sensors when the model has no constraint
  rows (``efc_J`` empty, as in every scene whose contact and constraint stages are disabled), leaving
  the accelerometer at zero; each sample's reading is therefore ``forward`` then ``sensor_acc``.
- With x64 on, ``put_data`` makes some integer fields int64 where ``step`` returns int32 (seen on a
  model with contacts), and ``lax.scan`` refuses a carry whose dtype changes; every step's data is
  cast back to the dtypes it came in with.

Semantics follow ``mj_step``: the sensors of step ``i`` read the state before that step's
integration, under that step's inputs; sample ``j`` is the reading at step ``j * substeps``.
"""

from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from ..scene import Scene
from ..signals import CHANNELS, CHUNK
from . import batch_controls, check_args, first_input, imu_columns, scan_chunks, start_state

_INTEGRATORS = {
    mujoco.mjtIntegrator.mjINT_EULER: mjx.euler,
    mujoco.mjtIntegrator.mjINT_RK4: mjx.rungekutta4,
    mujoco.mjtIntegrator.mjINT_IMPLICITFAST: mjx.implicit,
}


def _keep_dtypes(new, old):
    """``new`` with every array leaf cast to the dtype of the same leaf of ``old`` (the x64 carry trap)."""
    return jax.tree.map(lambda a, b: a.astype(b.dtype) if a.dtype != b.dtype else a, new, old)


def sensors_forward(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """``mjx.forward`` with every sensor evaluated, the acceleration stage included (see the module
    docstring); equals ``mj_forward``'s ``sensordata``."""
    d = mjx.forward(m, d)
    if d._impl.efc_J.size == 0:  # static: forward skipped sensor_acc
        d = mjx.sensor_acc(m, d)
    return d


def step_fns(scene: Scene, model: mujoco.MjModel | None = None):
    """``(mjx model, sample)`` of ``model`` (default the scene's; :mod:`sim.backends.hold` passes
    its servo model): ``sample(d, u (substeps, nu)) -> (d, reading)``, one IMU sample."""
    model = scene.model if model is None else model
    integrator = _INTEGRATORS.get(mujoco.mjtIntegrator(int(model.opt.integrator)))
    if integrator is None:
        raise ValueError(f"scene {scene.name!r}: MJX has no integrator {model.opt.integrator}")
    m = mjx.put_model(model)
    cols = jnp.asarray(imu_columns(scene))

    def sample(d, u):
        """One IMU sample: ``substeps`` physics steps under inputs ``u (substeps, nu)``; returns the
        data after them and the reading at the first step."""
        d_in = d
        d = sensors_forward(m, d.replace(ctrl=u[0]))
        reading = d.sensordata[cols]
        d = _keep_dtypes(integrator(m, d), d_in)

        def substep(d, uk):
            return _keep_dtypes(mjx.step(m, d.replace(ctrl=uk)), d), None

        d, _ = jax.lax.scan(substep, d, u[1:])
        return d, reading

    return m, sample


@lru_cache(maxsize=16)
def make_rollout(scene: Scene, freq: float, n: int, chunk: int = CHUNK):
    """The pure-JAX rollout of ``scene``: a function ``(keys (B,), qpos (B, nq), qvel (B, nv)) ->
    (B, n_imu, n, 6)`` float64 (rad/s, m/s^2), traceable (jit it, or call it inside a jitted
    pipeline). Inputs follow :func:`sim.signals.random_controls`, ``chunk`` samples a chunk; a
    chunk's inputs are held for every world at once (``B * min(chunk, n) * substeps * nu * 8`` bytes,
    beside the ``B * n_imu * n * 6 * 8`` bytes of the result): lower ``chunk`` for very large B, at
    the price of other draws than ``true_signals``' (which uses :data:`sim.signals.CHUNK`)."""
    model = scene.model
    k = scene.substeps(freq)
    nu = model.nu
    n_imu = len(scene.imus)
    _, sample = step_fns(scene)
    d_ref = mjx.put_data(model, start_state(scene))

    def world(qpos, qvel, key):
        d = d_ref.replace(qpos=qpos, qvel=qvel)

        def run(d, x, start, m):
            if nu:
                u, x = batch_controls(scene, freq, m, key[None], start, x[None])
                u, x = u[0], x[0]
            else:
                u = jnp.zeros((m * k, 0))
            d, y = jax.lax.scan(sample, d, u.reshape(m, k, nu))
            return d, x, y

        x = first_input(scene, freq, key) if nu else jnp.zeros(0)
        y = scan_chunks(run, d, x, n, chunk)
        return y.reshape(n, n_imu, len(CHANNELS)).transpose(1, 0, 2)

    def rollout(keys, qpos, qvel):
        return jax.vmap(world)(qpos, qvel, keys)

    return rollout


@lru_cache(maxsize=16)
def _jitted(scene: Scene, freq: float, n: int, chunk: int):
    return jax.jit(make_rollout(scene, freq, n, chunk))


def rollout_batch(scene: Scene, freq: float, n: int, keys: jax.Array, *, init=None, chunk: int = CHUNK) -> jax.Array:
    """Clean IMU signals of B worlds, ``(B, n_imu, n, 6)`` float64 JAX array (rad/s, m/s^2), stepped
    by MJX (compiled once per scene, frequency, length and chunk). See :mod:`sim.backends`."""
    b, _ = check_args(scene, freq, n, keys, init, chunk)
    if init is None:
        d = start_state(scene)
        qpos, qvel = jnp.tile(d.qpos, (b, 1)), jnp.tile(d.qvel, (b, 1))
    else:
        qpos, qvel = (jnp.asarray(a, jnp.float64) for a in init)
    return _jitted(scene, float(freq), int(n), int(chunk))(keys, qpos, qvel)
