"""Trajectory-driven IMU: a recorded pose track (motion capture, a dataset's ground truth) moved
through MuJoCo kinematically, its true angular rate and specific force from the interpolant's
exact derivatives.

Input: a CSV with header ``t,x,y,z,qw,qx,qy,qz`` (s, m, a unit quaternion world <- body, scalar
first as MuJoCo's), at any rate, even uneven. Checked before anything runs: at least
:data:`MIN_ROWS` rows, finite values, strictly increasing ``t``, quaternions of norm 1 to
:data:`QUAT_TOL` (then normalised), and no gap longer than :data:`GAP_FACTOR` times the median
spacing (an interpolant across a dropout invents the motion).

Interpolant: a quintic B-spline interpolating each coordinate at the rows (``scipy``'s
``make_interp_spline``, ``k = 5``, not-a-knot ends). Why quintic: the specific force needs the
second derivative of the position and the angular acceleration (MuJoCo's ``qacc``) the second of the
orientation; a quintic spline is C^4, so both are continuous (a cubic's second derivative is only
piecewise linear, its third jumps). Error bound (de Boor, *A Practical Guide to Splines*, on a
quasi-uniform mesh of spacing ``h``): ``|f^(j) - s^(j)| <= C_j h^(6-j) max|f^(6)|`` for
``j = 0..4``, so the specific force errs by ``O(h^4 max|f^(6)|)``: at 100 Hz rows and motion of
bandwidth ``w`` rad/s the relative error is about ``(h w)^4``, 1e-8 for ``w = 1``; near the first
and last rows the not-a-knot ends cost accuracy (the closed-form tests hold 1e-6 relative from 1 s
on). Orientation: the same spline through the four quaternion components (their signs made
continuous first), normalised, ``q = s / |s|``; the rates are the exact derivatives of that
normalised curve, ``w_body = 2 Im(q* (x) q')`` and ``dw_body/dt = 2 Im(q* (x) q'')``.

MuJoCo: the trajectory is the pose of the body of the model's first free joint (the built-in rig
:func:`rig_spec` when no scene is given: one body, a free joint, an ``imu`` site at its origin).
At each IMU sample its ``qpos`` (position, quaternion), ``qvel`` (world linear velocity, body angular
velocity) and ``qacc`` (their derivatives) are set from the interpolant, the other joints rest at the
keyframe, and ``mj_inverse`` evaluates the IMU sensors: the site's offset, gravity and frames are
MuJoCo's (accelerometer ``R^T (a_site - g)``, gyro ``w`` in the site frame).
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.interpolate import make_interp_spline
from tqdm.auto import tqdm

from .scene import Scene
from .signals import CHANNELS, TrueSignals, imu_columns, start_state

COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
MIN_ROWS = 6
"""A quintic spline needs at least six points."""
QUAT_TOL = 1e-3
"""A quaternion whose norm differs from 1 by more than this is refused as not a rotation."""
GAP_FACTOR = 10.0
"""A spacing longer than this many median spacings is a gap (a dropout), refused."""
DEGREE = 5


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A checked pose track: ``t`` (s), ``p`` ``(rows, 3)`` m, ``q`` ``(rows, 4)`` unit, sign-continuous."""

    t: np.ndarray
    p: np.ndarray
    q: np.ndarray
    source: str = "<arrays>"
    sha256: str = ""

    @property
    def span(self) -> float:
        return float(self.t[-1] - self.t[0])


def check(t, p, q, where: str = "trajectory", sha256: str = "") -> Trajectory:
    """Validate and normalise a pose track (see the module docstring); errors name the row
    (numbered from 1, the first data row)."""
    t, p, q = (np.asarray(a, dtype=np.float64) for a in (t, p, q))
    if t.ndim != 1 or p.shape != (t.size, 3) or q.shape != (t.size, 4):
        raise ValueError(f"{where}: expected t (rows,), positions (rows, 3), quaternions (rows, 4)")
    if t.size < MIN_ROWS:
        raise ValueError(f"{where}: {t.size} rows; a quintic interpolant needs at least {MIN_ROWS}")
    table = np.column_stack([t, p, q])
    bad = ~np.isfinite(table)
    if bad.any():
        r, c = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"{where}: row {r + 1} has {COLUMNS[c]} = {float(table[r, c])!r}; every value must be finite")
    dt = np.diff(t)
    if (dt <= 0).any():
        r = int(np.argmax(dt <= 0))
        raise ValueError(f"{where}: t must increase strictly; row {r + 2} has t = {t[r + 1]:.17g} after {t[r]:.17g}")
    med = float(np.median(dt))
    if (dt > GAP_FACTOR * med).any():
        r = int(np.argmax(dt > GAP_FACTOR * med))
        raise ValueError(
            f"{where}: a gap of {dt[r]:g} s between rows {r + 1} and {r + 2} (t = {t[r]:g} .. {t[r + 1]:g}), more than "
            f"{GAP_FACTOR:g} times the median spacing {med:g} s; split the recording or fill the gap"
        )
    norm = np.linalg.norm(q, axis=1)
    off = np.abs(norm - 1.0) > QUAT_TOL
    if off.any():
        r = int(np.argmax(off))
        raise ValueError(
            f"{where}: row {r + 1}'s quaternion has norm {norm[r]:.6g}; expected a unit quaternion (qw, qx, qy, qz) "
            f"to {QUAT_TOL:g}"
        )
    q = q / norm[:, None]
    # q and -q are the same rotation: keep neighbours in the same hemisphere, else the spline
    # would swing through the long way round.
    flip = np.cumsum(np.r_[0, (np.einsum("ij,ij->i", q[1:], q[:-1]) < 0).astype(int)]) % 2 == 1
    q = np.where(flip[:, None], -q, q)
    return Trajectory(t, p, q, where, sha256)


def read(path: str | Path) -> Trajectory:
    """A trajectory CSV (header ``t,x,y,z,qw,qx,qy,qz``, columns by name in any order)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"trajectory {path} does not exist")
    raw = path.read_bytes()
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    where = f"trajectory {path}"
    if not rows:
        raise ValueError(f"{where}: empty; expected a header {','.join(COLUMNS)} and rows")
    head = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in head]
    if missing:
        raise ValueError(
            f"{where}: no column {missing[0]!r}; the header must name {','.join(COLUMNS)} (got {','.join(head)})"
        )
    idx = [head.index(c) for c in COLUMNS]
    data = np.empty((len(rows) - 1, len(COLUMNS)))
    for r, row in enumerate(rows[1:]):
        if len(row) != len(head):
            raise ValueError(f"{where}: row {r + 1} has {len(row)} values; the header has {len(head)}")
        for k, c in enumerate(idx):
            try:
                data[r, k] = float(row[c])
            except ValueError:
                raise ValueError(f"{where}: row {r + 1}, column {COLUMNS[k]}: {row[c]!r} is not a number") from None
    traj = check(data[:, 0], data[:, 1:4], data[:, 4:8], where, hashlib.sha256(raw).hexdigest())
    return Trajectory(traj.t, traj.p, traj.q, str(path), traj.sha256)


class Interpolant:
    """The quintic spline interpolant of a :class:`Trajectory` and its exact derivatives."""

    def __init__(self, traj: Trajectory):
        self.traj = traj
        self.pos = make_interp_spline(traj.t, traj.p, k=DEGREE)
        self.quat = make_interp_spline(traj.t, traj.q, k=DEGREE)
        self.vel, self.acc = self.pos.derivative(1), self.pos.derivative(2)
        self.dquat, self.ddquat = self.quat.derivative(1), self.quat.derivative(2)

    def __call__(self, t) -> dict[str, np.ndarray]:
        """At times ``t`` (s): position ``p``, world velocity ``v`` and acceleration ``a`` of the body
        origin; unit quaternion ``q``; body angular velocity ``w`` and its derivative ``dw``."""
        t = np.asarray(t, dtype=np.float64)
        s, s1, s2 = self.quat(t), self.dquat(t), self.ddquat(t)
        n = np.linalg.norm(s, axis=-1, keepdims=True)
        u = s / n
        n1 = np.sum(u * s1, axis=-1, keepdims=True)  # |s|'
        u1 = (s1 - u * n1) / n
        n2 = np.sum(u1 * s1 + u * s2, axis=-1, keepdims=True)  # |s|''
        u2 = (s2 - 2.0 * u1 * n1 - u * n2) / n
        uc = u * np.array([1.0, -1.0, -1.0, -1.0])
        w = 2.0 * quat_mul(uc, u1)[..., 1:]
        dw = 2.0 * quat_mul(uc, u2)[..., 1:]  # d/dt (q* q') = q*' q' + q* q'' and q*' q' = |q'|^2 is real
        return {"p": self.pos(t), "v": self.vel(t), "a": self.acc(t), "q": u, "w": w, "dw": dw}


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (scalar first), broadcast over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rig_spec(offset=(0.0, 0.0, 0.0)) -> mujoco.MjSpec:
    """The built-in rig: one body (1 kg, no contacts) on a free joint with an IMU (``imu`` site, gyro
    and accelerometer) at ``offset`` (m) from the body origin, whose pose the trajectory gives."""
    spec = mujoco.MjSpec()
    spec.modelname = "trajectory_rig"
    body = spec.worldbody.add_body(name="rig")
    body.add_freejoint(name="rig")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.01], mass=1.0, contype=0, conaffinity=0)
    body.add_site(name="imu", pos=list(offset))
    spec.add_sensor(name="imu_gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    spec.add_sensor(
        name="imu_accel", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu"
    )
    return spec


def samples_in(traj: Trajectory, freq: float) -> int:
    """How many IMU samples ``t0 + k / freq`` fall in the trajectory's span."""
    return int(np.floor(traj.span * freq * (1 + 1e-12))) + 1


def trajectory_signals(scene: Scene, traj: Trajectory, freq: float, n: int, progress: bool = False) -> TrueSignals:
    """The IMUs' true readings at ``t0 + k / freq``, ``k < n`` (``t0`` the first row's time), with
    the trajectory moving the body of the scene's first free joint (see the module docstring)."""
    model = scene.model
    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        raise ValueError(f"scene {scene.name!r}: a trajectory moves a free body; the model has no free joint")
    if n > samples_in(traj, freq):
        raise ValueError(
            f"trajectory {traj.source}: spans {traj.span:g} s, {samples_in(traj, freq)} samples at {freq:g} Hz; "
            f"{n} samples ({(n - 1) / freq:g} s) were asked for"
        )
    if scene.latency or scene.hold:
        raise ValueError(
            f"scene {scene.name!r}: latency and hold need the stepped physics' sensor history; a trajectory is kinematic"
        )
    j = free[0]
    qa, da = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
    data = start_state(scene)
    data.qvel[:] = 0.0
    ts = traj.t[0] + np.arange(n) / freq
    cols = imu_columns(scene)
    out = np.empty((len(scene.imus), n, len(CHANNELS)))
    interp = Interpolant(traj)
    block = 4096
    for a in tqdm(range(0, n, block), disable=not progress, desc=f"{scene.name} trajectory", unit="block"):
        ev = interp(ts[a : a + block])
        for i in range(ev["p"].shape[0]):
            data.qpos[qa : qa + 3], data.qpos[qa + 3 : qa + 7] = ev["p"][i], ev["q"][i]
            data.qvel[da : da + 3], data.qvel[da + 3 : da + 6] = ev["v"][i], ev["w"][i]
            data.qacc[:] = 0.0
            data.qacc[da : da + 3], data.qacc[da + 3 : da + 6] = ev["a"][i], ev["dw"][i]
            mujoco.mj_inverse(model, data)
            out[:, a + i] = data.sensordata[cols].reshape(len(scene.imus), len(CHANNELS))
    return TrueSignals(scene.name, tuple(i.name for i in scene.imus), float(freq), int(n), out, "trajectory", 1)
