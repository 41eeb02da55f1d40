"""The MuJoCo Warp backend: ``mujoco_warp`` kernels over B worlds, float32 (MJWarp's precision).

Each IMU sample is ``substeps`` calls of ``mjw.step``, each preceded by a kernel that copies that
step's inputs from a device buffer of the chunk's inputs, and followed (at the sample's first step)
by a kernel that copies the IMU columns of ``sensordata`` into a device buffer: ``mjw.step``
evaluates the sensors before integrating (its RK4 stages skip them), so after a sample's first step
``sensordata`` is the reading at the sample's time, as in ``mj_step``. The step and sample indices
live in a device counter, so on a GPU one sample is captured once as a CUDA graph and replayed;
on the CPU (slow; the first call compiles the kernels, cached by warp in ``~/.cache/warp``) the same
launches run one by one.
"""

from __future__ import annotations

import jax
import mujoco_warp as mjw
import numpy as np
import warp as wp

from ..scene import Scene
from ..signals import CHANNELS, CHUNK
from . import batch_controls, check_args, imu_columns, initial_qpos_qvel, start_state

wp.config.quiet = True  # no banner
wp.config.log_level = wp.LOG_WARNING  # no line per module load (dozens on the first call)


@wp.kernel
def _set_ctrl(u: wp.array3d(dtype=wp.float32), counter: wp.array(dtype=wp.int32), ctrl: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    ctrl[w, j] = u[w, counter[0], j]


@wp.kernel
def _record(
    sensordata: wp.array2d(dtype=wp.float32),
    cols: wp.array(dtype=wp.int32),
    counter: wp.array(dtype=wp.int32),
    out: wp.array3d(dtype=wp.float32),
):
    w, c = wp.tid()
    out[w, counter[1], c] = sensordata[w, cols[c]]


@wp.kernel
def _tick(counter: wp.array(dtype=wp.int32), which: int):
    counter[which] = counter[which] + 1


class _Sample:
    """The launches of one IMU sample on data ``d`` (counter[0]: physics step, counter[1]: sample,
    both within the chunk), captured as a CUDA graph where the device allows it."""

    def __init__(self, m, d, u, cols, out, k: int, nu: int):
        self.m, self.d, self.u, self.cols, self.out, self.k, self.nu = m, d, u, cols, out, k, nu
        self.counter = wp.zeros(2, dtype=wp.int32)
        self.graph = None

    def launches(self):
        b = self.d.nworld
        for j in range(self.k):
            if self.nu:
                wp.launch(_set_ctrl, dim=(b, self.nu), inputs=[self.u, self.counter, self.d.ctrl])
            wp.launch(_tick, dim=1, inputs=[self.counter, 0])
            mjw.step(self.m, self.d)
            if j == 0:
                wp.launch(
                    _record, dim=(b, self.cols.shape[0]), inputs=[self.d.sensordata, self.cols, self.counter, self.out]
                )
                wp.launch(_tick, dim=1, inputs=[self.counter, 1])

    def capture(self):
        if wp.get_device().is_cuda:
            with wp.ScopedCapture() as capture:
                self.launches()
            self.graph = capture.graph

    def __call__(self):
        if self.graph is None:
            self.launches()
        else:
            wp.capture_launch(self.graph)


def rollout_batch(
    scene: Scene,
    freq: float,
    n: int,
    keys: jax.Array,
    *,
    init=None,
    chunk: int = CHUNK,
    device: str | None = None,
    model=None,
    inputs=None,
) -> np.ndarray:
    """Clean IMU signals of B worlds, ``(B, n_imu, n, 6)`` (float32 physics returned as float64;
    rad/s, m/s^2), stepped by MuJoCo Warp on ``device`` (default: warp's, a GPU when there is one).
    See :mod:`sim.backends`. ``model`` (default the scene's) and ``inputs(start, m, last) -> (u (B,
    m * substeps, nu), last)`` (default the random inputs) let :mod:`sim.backends.hold` run its servo
    model and inputs."""
    b, k = check_args(scene, freq, n, keys, init, chunk)
    model = scene.model if model is None else model
    nu = model.nu
    cols_np = imu_columns(scene)
    n_imu = len(scene.imus)
    out = np.empty((b, n_imu, n, len(CHANNELS)))
    with wp.ScopedDevice(device):
        m = mjw.put_model(model)
        mjd = start_state(scene)
        qpos, qvel = initial_qpos_qvel(scene, b, init)
        cols = wp.array(cols_np.astype(np.int32), dtype=wp.int32)
        m_chunk = min(chunk, n)
        u = wp.zeros((b, m_chunk * k, max(nu, 1)), dtype=wp.float32)
        buf = wp.zeros((b, m_chunk, cols_np.size), dtype=wp.float32)

        # Load every kernel on a scratch world first: a CUDA graph cannot capture a module load.
        scratch = mjw.put_data(model, mjd, nworld=1)
        _Sample(
            m,
            scratch,
            wp.zeros((1, k, max(nu, 1)), dtype=wp.float32),
            cols,
            wp.zeros((1, 1, cols_np.size), dtype=wp.float32),
            k,
            nu,
        )()
        d = mjw.put_data(model, mjd, nworld=b)
        d.qpos.assign(qpos.astype(np.float32))
        d.qvel.assign(qvel.astype(np.float32))
        sample = _Sample(m, d, u, cols, buf, k, nu)
        sample.capture()

        u_last = None
        for start in range(0, n, chunk):
            mc = min(chunk, n - start)
            if nu:
                if inputs is None:
                    uc, u_last = batch_controls(scene, freq, mc, keys, start, u_last)
                else:
                    uc, u_last = inputs(start, mc, u_last)
                full = np.zeros(u.shape, np.float32)
                full[:, : mc * k] = np.asarray(uc)
                u.assign(full)
            sample.counter.zero_()
            for _ in range(mc):
                sample()
            y = buf.numpy()[:, :mc].astype(np.float64)
            out[:, :, start : start + mc] = y.reshape(b, mc, n_imu, len(CHANNELS)).transpose(0, 2, 1, 3)
    return out
