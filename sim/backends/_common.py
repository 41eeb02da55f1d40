"""The implementation behind :mod:`sim.backends` (its docstring says what the backends are): the
registry of backends, the checks of their common arguments, initial states and the inputs of every
world, shared by ``capi``, ``mjx`` and ``warp``."""

from __future__ import annotations

import importlib
import importlib.util
from functools import lru_cache

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ..scene import Scene
from ..signals import full_state, random_controls_jax, start_state

BACKENDS = ("capi", "mjx", "warp")
_REQUIRES = {"capi": "mujoco", "mjx": "mujoco.mjx", "warp": "mujoco_warp"}
_EXTRA = {"mjx": "mjx", "warp": "warp"}
INIT_SALT = 0x1A17
"""Initial-state draws of world ``b`` come from ``fold_in(keys[b], INIT_SALT)``, apart from its inputs."""


def available(name: str) -> bool:
    """Whether backend ``name`` can be imported here (its optional extra is installed)."""
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; backends: {', '.join(BACKENDS)}")
    try:
        return importlib.util.find_spec(_REQUIRES[name]) is not None
    except ModuleNotFoundError:
        return False


def get(name: str):
    """The ``rollout_batch`` function of backend ``name`` (imports it; a clear error when its extra is absent)."""
    if not available(name):
        raise ImportError(f"backend {name!r} needs {_REQUIRES[name]}: pip install -e '.[{_EXTRA.get(name, name)}]'")
    return importlib.import_module(f"sim.backends.{name}").rollout_batch


def check_args(scene: Scene, freq: float, n: int, keys, init, chunk: int) -> tuple[int, int]:
    """Validate the common arguments; returns ``(B, substeps)``."""
    if scene.motion != "dynamic":
        raise ValueError(
            f"scene {scene.name!r} is {scene.motion}: the batched backends step the physics of dynamic scenes; "
            "its signal comes from sim.signals.true_signals without stepping"
        )
    if getattr(scene, "latency", 0.0) or getattr(scene, "hold", 0.0):
        # MJX and MJWarp have no sensor history; one semantics for every backend keeps them comparable.
        raise ValueError(
            f"scene {scene.name!r} has IMU latency or sample-and-hold (sensor history): the batched backends give "
            "instantaneous readings; load the scene without latency/hold, or use sim.signals.true_signals"
        )
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive number of samples, got {n!r}")
    if not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ValueError(f"chunk must be a positive number of samples, got {chunk!r}")
    k = scene.substeps(freq)
    if getattr(keys, "ndim", 0) < 1 or keys.shape[0] < 1:
        raise ValueError("keys must be a batch of JAX keys, one per world (jax.random.split(key, B))")
    b = int(keys.shape[0])
    if init is not None:
        qpos, qvel = init
        if tuple(qpos.shape) != (b, scene.model.nq) or tuple(qvel.shape) != (b, scene.model.nv):
            raise ValueError(
                f"init must be (qpos {(b, scene.model.nq)}, qvel {(b, scene.model.nv)}), "
                f"got {tuple(qpos.shape)}, {tuple(qvel.shape)}"
            )
    return b, k


def initial_qpos_qvel(scene: Scene, b: int, init) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos (B, nq), qvel (B, nv))`` as float64 numpy: ``init`` or the keyframe for every world."""
    if init is not None:
        return np.asarray(init[0], np.float64), np.asarray(init[1], np.float64)
    data = start_state(scene)
    return np.tile(data.qpos, (b, 1)), np.tile(data.qvel, (b, 1))


def initial_states(scene: Scene, b: int, init, model: mujoco.MjModel | None = None) -> np.ndarray:
    """The B worlds' initial full physics states (``mjSTATE_FULLPHYSICS``), ``(B, nstate)``: the
    scene's keyframe with each world's qpos/qvel from ``init`` (default: the keyframe's). ``model``
    (default the scene's; :mod:`sim.backends.hold` passes its servo model, same sizes) sizes the state."""
    model = scene.model if model is None else model
    data = start_state(scene)
    qpos, qvel = initial_qpos_qvel(scene, b, init)
    states = []
    for w in range(b):
        data.qpos[:], data.qvel[:] = qpos[w], qvel[w]
        states.append(full_state(model, data))
    return np.stack(states)


def scan_chunks(run, d, x, total: int, chunk: int) -> jax.Array:
    """The readings ``(total, ncols)`` of ``total`` samples stepped ``chunk`` samples at a time inside
    a trace (the MJX rollouts): ``run(d, x, start, m) -> (d, x, y (m, ncols))`` steps the ``m``
    samples from sample ``start`` on, carrying the physics ``d`` and the inputs' state ``x``. The
    whole chunks run in one ``lax.scan`` (``start`` traced, one compiled chunk), the remainder after
    it (``start`` a Python int), so a chunk's inputs are the most ever held at once."""
    nfull, rem = divmod(total, chunk)
    ys = []
    if nfull:

        def body(carry, c):
            d, x = carry
            d, x, y = run(d, x, c * chunk, chunk)
            return (d, x), y

        (d, x), y = jax.lax.scan(body, (d, x), jnp.arange(nfull))
        ys.append(y.reshape(nfull * chunk, -1))
    if rem:
        ys.append(run(d, x, nfull * chunk, rem)[2])
    return jnp.concatenate(ys) if len(ys) > 1 else ys[0]


def random_init(scene: Scene, keys: jax.Array, *, qpos_std: float = 0.0, qvel_std: float = 0.0):
    """Randomized initial states around the keyframe ``start``, one per key: a Gaussian tangent
    perturbation ``dq ~ N(0, qpos_std^2)`` per degree of freedom (rad for hinges and rotations, m for
    translations) integrated onto the configuration manifold (``mj_integratePos``, so quaternions stay
    unit), and ``qvel + N(0, qvel_std^2)`` (rad/s, m/s). Returns ``(qpos (B, nq), qvel (B, nv))`` float64."""
    model = scene.model
    data = start_state(scene)
    draws = jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(k, INIT_SALT), (2, model.nv)))(keys)
    draws = np.asarray(draws)
    qpos = np.empty((draws.shape[0], model.nq))
    for b, (dq, _) in enumerate(draws):
        qpos[b] = data.qpos
        mujoco.mj_integratePos(model, qpos[b], qpos_std * dq, 1.0)
    return jnp.asarray(qpos), jnp.asarray(data.qvel[None] + qvel_std * draws[:, 1])


def batch_controls(scene: Scene, freq: float, m: int, keys: jax.Array, start, x0=None):
    """The inputs of every world for samples ``start .. start + m``: ``random_controls`` vmapped over
    ``keys`` (``x0`` the ``(B, nu)`` inputs after the previous chunk, ``None`` for the first).
    Returns ``(u (B, m * substeps, nu), last (B, nu))`` as JAX float64 arrays. Traceable (``start``
    too); one compiled computation per scene, frequency and chunk length."""
    return _controls(scene, float(freq), int(m), x0 is None)(keys, start, x0)


@lru_cache(maxsize=64)
def _controls(scene: Scene, freq: float, m: int, first: bool):
    @jax.jit
    def controls(keys, start, x0):
        if first:
            return jax.vmap(lambda key: random_controls_jax(scene, freq, m, key, start=start))(keys)
        return jax.vmap(lambda key, x: random_controls_jax(scene, freq, m, key, start=start, x0=x))(keys, x0)

    return controls


def first_input(scene: Scene, freq: float, key: jax.Array) -> jax.Array:
    """The stationary first input of a world (what ``random_controls`` draws when ``x0`` is None):
    row 0 of its inputs, which is ``x0`` itself. Traceable in ``key``."""
    return random_controls_jax(scene, freq, 1, key)[0][0]
