"""The C API reference backend: ``mujoco.rollout`` over B worlds in C threads, float64.

World ``b`` is stepped exactly as :func:`sim.signals.true_signals` steps one world (same inputs,
same chunks, same continuation of the full physics state), so with the default ``chunk`` its
signal equals ``true_signals(scene, freq, n, key=keys[b]).values`` bit for bit.
"""

from __future__ import annotations

import os

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from ..scene import Scene
from ..signals import CHANNELS, CHUNK
from . import batch_controls, check_args, imu_columns, initial_states

STEP_BYTES = 1 << 28
"""Bound (bytes) on the states and sensor values one ``rollout`` call returns; longer chunks are
stepped in several calls, each resuming from the last state (rollout returns every step's state)."""


def rollout_batch(
    scene: Scene,
    freq: float,
    n: int,
    keys: jax.Array,
    *,
    init=None,
    chunk: int = CHUNK,
    threads: int | None = None,
) -> np.ndarray:
    """Clean IMU signals of B worlds, ``(B, n_imu, n, 6)`` float64 (rad/s, m/s^2), from ``mujoco.rollout``
    with ``threads`` MjData (default: the machine's cores, at most B). See :mod:`sim.backends`."""
    b, k = check_args(scene, freq, n, keys, init, chunk)
    model = scene.model
    threads = max(1, min(b, threads or os.cpu_count() or 1))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    state = initial_states(scene, b, init)
    cols = imu_columns(scene)
    n_imu = len(scene.imus)
    out = np.empty((b, n_imu, n, len(CHANNELS)))
    per_step = b * (state.shape[1] + model.nsensordata) * 8
    block = max(1, STEP_BYTES // per_step // k) * k  # whole samples per rollout call
    u_last = None
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        control = None
        if model.nu:
            u, u_last = batch_controls(scene, freq, m, keys, start, u_last)
            control = np.asarray(u)
        for s in range(0, m * k, block):
            steps = min(block, m * k - s)
            states, sensordata = mj_rollout.rollout(
                model, datas, state, None if control is None else control[:, s : s + steps], nstep=steps
            )
            i0 = start + s // k
            rows = sensordata[:, ::k][:, :, cols]  # the reading at each sample's first step: its time
            out[:, :, i0 : i0 + steps // k] = rows.reshape(b, steps // k, n_imu, len(CHANNELS)).transpose(0, 2, 1, 3)
            state = np.ascontiguousarray(states[:, -1])
    return out


def bare_rollout_batch(scene: Scene, freq: float, n: int, keys: jax.Array, *, init=None, threads: int | None = None):
    """A benchmark floor: a zero-argument function running ``mujoco.rollout`` alone over the B worlds'
    ``n * substeps`` physics steps in one call (``threads`` MjData), with the same inputs and initial
    states as :func:`rollout_batch` and every array allocated beforehand."""
    b, k = check_args(scene, freq, n, keys, init, CHUNK)
    model = scene.model
    threads = max(1, min(b, threads or os.cpu_count() or 1))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    state0 = initial_states(scene, b, init)
    control = np.asarray(batch_controls(scene, freq, n, keys, 0)[0]) if model.nu else None
    states = np.empty((b, n * k, state0.shape[1]))
    sensordata = np.empty((b, n * k, model.nsensordata))

    def run():
        mj_rollout.rollout(model, datas, state0, control, nstep=n * k, state=states, sensordata=sensordata)

    return run
