"""Control that makes sense: actuator inputs that keep a robot standing or a multirotor hovering.

``control`` is one of

- ``random``: today's inputs, a first-order Gauss-Markov process per actuator
  (:func:`sim.signals.random_controls`), from the scene's ``gmwm_force_tau`` / ``gmwm_force_std``.
- ``hold``: a position servo on the keyframe's pose. Every ``motor``-like actuator on a hinge or
  slide joint (fixed gain, no bias, no activation) becomes a PD servo in a copy of the model,
  ``gear * force = kp (q* - q) - kd qdot + gear u0`` with the target ``q*`` the keyframe's joint
  position and ``u0`` the keyframe's ``ctrl`` as the feed-forward baseline; its ``ctrlrange`` becomes
  the servo's ``forcerange``. The servo is part of the model (MuJoCo's affine bias), so the physics
  stays in ``mujoco.rollout`` and the implicit integrators treat the damping implicitly.
  Actuators that are already position servos keep the keyframe's ``ctrl`` as target (or the joint's
  keyframe position when the keyframe has no ``ctrl``). A keyframe whose motor ``ctrl`` equals its
  joint positions (as some Menagerie keyframes do, for a position controller on top) gives targets,
  not torques: no feed-forward then. ``perturb`` adds a small Gauss-Markov
  perturbation to every input (a robot that stands still and vibrates).
- ``hover``: a multirotor's thrusters (site actuators) driven by a closed loop, evaluated at every
  physics step: a PD on the position of the free root body toward a set point that wanders by a
  Gauss-Markov process (``perturb`` metres, ``tau`` 2 s: small random manoeuvres, and the yaw by
  ``perturb`` rad), a geometric attitude controller (Lee et al. 2010:
  ``tau = J (-kR e_R - kw w) + w x J w``; natural frequencies 0.5 Hz position, 4 Hz roll and pitch,
  1 Hz yaw, all critically damped), and the thrust allocation ``u = B^+ w`` (least squares)
  clipped to ``ctrlrange``, where ``B`` (6 x nu) is each actuator's body-frame wrench per unit
  input from its site, gear and gain, and the weight ``m g`` (the root's subtree mass less gravity
  compensation); the yaw torque is scaled down as far as needed to keep the inputs in range
  (thrust, roll and pitch first). Thrusters whose yaw torque is tied to their roll or pitch torque
  (Menagerie's Skydio X2: :func:`yaw_free`) cannot hold a heading: the yaw is then left free (the
  desired heading is the airframe's own, the allocation serves thrust, roll and pitch), and
  ``truth.json`` says ``"yaw": "free"``. The keyframe's ``ctrl`` is not needed. The controller is a
  digital one, as a flight controller is: it runs every ``P`` physics steps (``rate``, default
  :data:`HOVER_RATE` = 100 Hz, rounded up to a whole number of steps, :func:`hover_period`) from
  the state at that step, and its inputs are held in between (a zero-order hold); MuJoCo steps the
  ``P`` steps in C. The physics (the airframe, thrusters, timestep, contacts) is the model's; only
  how often the inputs change is the controller's. ``rate`` at or above ``1 / timestep`` gives the
  controller at every physics step (the cost: a Python call per step, about 20x ``mj_step`` alone).
- a CSV file: recorded inputs, header ``t`` then one column per actuator (the actuators' names in
  any order, or exactly ``nu`` columns in the model's order); held from each row's ``t`` (s, from
  the start of the simulation, settling included) to the next (a zero-order hold, as a digital
  controller applies them), the last row to the end.
- ``none``: zero inputs.

``settle`` seconds are simulated first and discarded (the robot settles onto its feet, the servos
take up the load); the recording starts after them.
"""

from __future__ import annotations

import copy
import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from scipy.signal import lfilter

from .scene import Scene
from .signals import CHANNELS, CHUNK, TrueSignals, fill_history, full_state, imu_columns, start_state, true_signals

CONTROLS = ("random", "hold", "hover", "none")
"""Controller names; anything ending in ``.csv`` is a file of recorded inputs."""
HOLD_TAU = 0.05
"""Correlation time (s) of ``hold``'s input perturbation."""
HOVER_RATE = 100.0
"""Default update rate (Hz) of the ``hover`` controller: a flight controller's loop rate, 25x the
4 Hz attitude loop's natural frequency (``omega_n T = 0.25``: the hold's half-period delay costs 7
degrees of phase at the attitude loop's crossover)."""


@dataclass(frozen=True)
class Control:
    """A controller and its settings (see the module docstring)."""

    kind: str = "random"
    file: Path | None = None
    perturb: float | None = None
    """Perturbation std: ``hold`` in the actuators' input units (rad for converted servos, default
    0); ``hover`` in m and rad for the set point (default 0.05)."""
    tau: float = 2.0
    """Correlation time (s) of the perturbation (``hover``'s set point; ``hold`` uses 0.05 s)."""
    rate: float = HOVER_RATE
    """``hover``: the controller's update rate (Hz), at least this (see :func:`hover_period`)."""
    settle: float = 0.0
    kp: float = 100.0
    """``hold``: servo stiffness per joint (N m/rad on hinges, N/m on slides). 100 keeps the 11 kg
    test quadruped's trunk within 1 cm of its keyframe height (a Go2-class robot)."""
    kd: float = 2.0
    """``hold``: servo damping per joint (N m s/rad, N s/m)."""
    table: tuple[np.ndarray, np.ndarray] | None = field(default=None, compare=False, repr=False)


def parse(value: str, **settings) -> Control:
    """``value`` is a controller name or a ``.csv`` file; errors list the valid options."""
    if str(value).lower().endswith(".csv"):
        path = Path(value)
        if not path.is_file():
            raise ValueError(f"control file {path} does not exist")
        return Control(kind="file", file=path, **settings)
    if value not in CONTROLS:
        raise ValueError(f"unknown control {value!r}; expected one of {', '.join(CONTROLS)} or a FILE.csv of inputs")
    return Control(kind=value, **settings)


def check(scene: Scene, control: Control) -> Control:
    """Check ``control`` against ``scene`` before anything runs; returns it with a file read."""
    if control.settle < 0 or not np.isfinite(control.settle):
        raise ValueError(f"settle must be a finite number of seconds >= 0, got {control.settle!r}")
    if control.perturb is not None and not (control.perturb >= 0 and np.isfinite(control.perturb)):
        raise ValueError(f"perturb must be a finite number >= 0, got {control.perturb!r}")
    if control.kind != "random" or control.settle:
        if scene.motion != "dynamic":
            raise ValueError(f"scene {scene.name!r} is {scene.motion}: control applies to a dynamic (stepped) scene")
    if control.kind == "hover":
        hover_period(scene.timestep, control.rate)
        _root(scene.model, scene.name)
        hover_allocation(scene.model, start_state(scene), scene.name)
    if control.kind == "file":
        return replace(control, table=read_controls(control.file, scene.model))
    return control


def read_controls(path: Path, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """A control file's ``(t, u)``: ``t`` increasing (s), ``u`` of shape ``(rows, nu)`` in the
    model's actuator order."""
    names = [model.actuator(i).name for i in range(model.nu)]
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ValueError(f"control file {path}: expected a header (t, then the actuators) and at least one row")
    head = [h.strip() for h in rows[0]]
    if head[0] != "t":
        raise ValueError(f"control file {path}: the first column must be 't' (s), got {head[0]!r}")
    cols = head[1:]
    if len(cols) != model.nu:
        raise ValueError(
            f"control file {path}: {len(cols)} input columns after t, but the model has {model.nu} actuators "
            f"({', '.join(n or f'#{i}' for i, n in enumerate(names)) or 'none'})"
        )
    if set(cols) == set(names) and all(names):
        order = [cols.index(n) for n in names]
    else:
        order = list(range(model.nu))
    try:
        table = np.array([[float(c) for c in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as err:
        raise ValueError(f"control file {path}: a value is not a number ({err})") from err
    if table.shape[1] != model.nu + 1:
        raise ValueError(f"control file {path}: every row needs {model.nu + 1} values, got rows of {table.shape[1]}")
    if not np.isfinite(table).all():
        r = int(np.argwhere(~np.isfinite(table))[0, 0])
        raise ValueError(f"control file {path}: row {r + 2} holds a NaN or infinite value")
    t = table[:, 0]
    if np.any(np.diff(t) <= 0):
        r = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"control file {path}: t must increase, row {r + 3} has t = {t[r + 1]:g} after {t[r]:g}")
    return t, table[:, 1:][:, order]


# ---------------------------------------------------------------------------------------------- hold


def servo_model(scene: Scene, kp: float, kd: float) -> tuple[mujoco.MjModel, np.ndarray, int]:
    """The model with its joint motors turned into PD servos on the keyframe's pose, the baseline
    inputs ``u0`` (the servo targets and other actuators' keyframe ``ctrl``), and the number of
    motors converted."""
    model = copy.copy(scene.model)
    data = start_state(scene)
    key_ctrl = data.ctrl.copy()
    has_ctrl = bool(np.any(key_ctrl))
    u0 = key_ctrl.copy()
    converted = 0
    feed = key_ctrl.copy()
    # Some models' keyframes hold the joint angles in ctrl even for torque motors (meant for a
    # position controller on top): that ctrl is a pose, not a feed-forward torque.
    motor_q = _motor_joints(model, data)
    if motor_q and has_ctrl and all(abs(key_ctrl[i] - q) <= 1e-9 * max(1.0, abs(q)) for i, q in motor_q.items()):
        feed[list(motor_q)] = 0.0
    for i, j in _joint_actuators(model):
        q_key = float(data.qpos[model.jnt_qposadr[j]])
        gear = float(model.actuator_gear[i, 0]) or 1.0
        bias = int(model.actuator_biastype[i])
        servo = bias == mujoco.mjtBias.mjBIAS_AFFINE and model.actuator_biasprm[i, 1] < 0 < model.actuator_gainprm[i, 0]
        motor = _is_motor(model, i)
        if servo:  # its ctrl is a target actuator length, gear * q
            u0[i] = key_ctrl[i] if has_ctrl else gear * q_key
        elif motor:
            g0 = float(model.actuator_gainprm[i, 0])
            if model.actuator_ctrllimited[i]:
                lo, hi = sorted(g0 * model.actuator_ctrlrange[i])
                if model.actuator_forcelimited[i]:
                    lo, hi = max(lo, model.actuator_forcerange[i, 0]), min(hi, model.actuator_forcerange[i, 1])
                model.actuator_forcelimited[i] = 1
                model.actuator_forcerange[i] = (lo, hi)
            model.actuator_ctrllimited[i] = 0
            model.actuator_gainprm[i, :] = 0.0
            model.actuator_gainprm[i, 0] = kp / gear
            model.actuator_biastype[i] = mujoco.mjtBias.mjBIAS_AFFINE
            model.actuator_biasprm[i, :] = 0.0
            # MuJoCo's affine bias reads the actuator's length and velocity, gear * q and gear * qdot.
            model.actuator_biasprm[i, :3] = (g0 * feed[i], -kp / gear**2, -kd / gear**2)
            u0[i] = q_key
            converted += 1
    return model, u0, converted


def _joint_actuators(model: mujoco.MjModel):
    """``(actuator, joint)`` of every actuator that drives one hinge or slide joint (the ones a
    servo on the keyframe's pose can hold)."""
    for i in range(model.nu):
        if int(model.actuator_trntype[i]) != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        j = int(model.actuator_trnid[i, 0])
        if int(model.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            yield i, j


def _is_motor(model: mujoco.MjModel, i: int) -> bool:
    """Whether actuator ``i`` is a plain torque motor: fixed gain, no bias, no activation dynamics."""
    return (
        int(model.actuator_gaintype[i]) == mujoco.mjtGain.mjGAIN_FIXED
        and int(model.actuator_biastype[i]) == mujoco.mjtBias.mjBIAS_NONE
        and int(model.actuator_dyntype[i]) == mujoco.mjtDyn.mjDYN_NONE
    )


def _motor_joints(model: mujoco.MjModel, data: mujoco.MjData) -> dict[int, float]:
    """``{actuator: keyframe joint position}`` of the torque motors on hinge and slide joints."""
    return {i: float(data.qpos[model.jnt_qposadr[j]]) for i, j in _joint_actuators(model) if _is_motor(model, i)}


# --------------------------------------------------------------------------------------------- hover


def _root(model: mujoco.MjModel, where: str) -> int:
    """The first free joint (a multirotor's airframe)."""
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_FREE:
            return j
    raise ValueError(f"scene {where!r}: hover needs a free-flying body (a free joint); the model has none")


def hover_allocation(model: mujoco.MjModel, data: mujoco.MjData, where: str) -> tuple[np.ndarray, float]:
    """``B`` (6 x nu): the body-frame force and torque (about the body origin) per unit input of
    each site actuator, and the weight to carry, ``sum_b m_b (1 - gravcomp_b) |g|`` over the
    root's subtree."""
    j = _root(model, where)
    body = int(model.jnt_bodyid[j])
    mujoco.mj_forward(model, data)
    rb, pb = data.xmat[body].reshape(3, 3), data.xpos[body]
    sites = []
    b = np.zeros((6, model.nu))
    for i in range(model.nu):
        if int(model.actuator_trntype[i]) != mujoco.mjtTrn.mjTRN_SITE:
            continue
        s = int(model.actuator_trnid[i, 0])
        if int(model.actuator_gaintype[i]) != mujoco.mjtGain.mjGAIN_FIXED or int(model.actuator_dyntype[i]):
            continue
        gain = float(model.actuator_gainprm[i, 0])
        rs = data.site_xmat[s].reshape(3, 3)
        f = rs @ model.actuator_gear[i, :3] * gain
        t = rs @ model.actuator_gear[i, 3:] * gain + np.cross(data.site_xpos[s] - pb, f)
        b[:3, i], b[3:, i] = rb.T @ f, rb.T @ t
        sites.append(i)
    if np.linalg.matrix_rank(b[[2, 3, 4]]) < 3:
        raise ValueError(
            f"scene {where!r}: hover needs thrusters (site actuators) that give a vertical force and torques about "
            f"the roll and pitch axes; the model's {len(sites)} site actuators do not"
        )
    subtree = [k for k in range(model.nbody) if _descends(model, k, body)]
    weight = float(sum(model.body_mass[k] * (1.0 - model.body_gravcomp[k]) for k in subtree)) * float(
        np.linalg.norm(model.opt.gravity)
    )
    return b, weight


def yaw_free(b: np.ndarray) -> bool:
    """Whether the thrusters' yaw torque is not independent of their thrust, roll and pitch torques
    (``B``'s yaw row in the span of the other three): the yaw cannot be controlled and is left free.
    Menagerie's Skydio X2 is such a model: each side's two rotors have the same reaction-torque
    sign, so the yaw torque is a fixed multiple of the roll torque."""
    return bool(np.linalg.matrix_rank(b[[2, 3, 4, 5]]) < 4)


def _descends(model: mujoco.MjModel, k: int, root: int) -> bool:
    while k > 0:
        if k == root:
            return True
        k = int(model.body_parentid[k])
    return k == root


class Hover:
    """The closed-loop hover controller (see the module docstring); ``__call__(data, step)`` sets
    ``data.ctrl``. Gains: position natural frequency 0.5 Hz, roll and pitch 4 Hz, yaw 1 Hz, all
    critically damped. A multirotor's yaw authority (the rotors' reaction torque) is small: the
    yaw torque is scaled down as far as needed to keep every input inside its ``ctrlrange``, so
    that thrust, roll and pitch keep priority."""

    def __init__(self, model, data, where, setpoint: np.ndarray, pos_hz=0.5, att_hz=4.0, yaw_hz=1.0):
        self.model = model
        j = _root(model, where)
        self.body, self.dof = int(model.jnt_bodyid[j]), int(model.jnt_dofadr[j])
        self.b, weight = hover_allocation(model, data, where)
        self.free_yaw = yaw_free(self.b)
        if self.free_yaw:  # allocate thrust, roll and pitch only; the heading follows the airframe's
            self.b = self.b.copy()
            self.b[5] = 0.0
            yaw_hz = 0.0
        self.pinv = np.linalg.pinv(self.b)
        m = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, m)
        self.mass = float(m[self.dof, self.dof])
        self.up = weight / self.mass * (-np.asarray(model.opt.gravity) / (np.linalg.norm(model.opt.gravity) or 1.0))
        self.inertia = m[self.dof + 3 : self.dof + 6, self.dof + 3 : self.dof + 6].copy()
        wp, wa, wy = 2 * np.pi * pos_hz, 2 * np.pi * att_hz, 2 * np.pi * yaw_hz
        self.kp, self.kv = wp**2, 2 * wp
        self.kr, self.kw = np.array([wa**2, wa**2, wy**2]), np.array([2 * wa, 2 * wa, 2 * wy])
        self.p0 = data.xpos[self.body].copy()
        r0 = data.xmat[self.body].reshape(3, 3)
        self.yaw0 = float(np.arctan2(r0[1, 0], r0[0, 0]))
        self.setpoint = setpoint  # (steps, 4): x, y, z offsets (m) and yaw offset (rad)
        lim = model.actuator_ctrlrange
        self.lo = np.where(model.actuator_ctrllimited, lim[:, 0], -np.inf)
        self.hi = np.where(model.actuator_ctrllimited, lim[:, 1], np.inf)
        self._pinv, self._lo, self._hi = self.pinv.tolist(), self.lo.tolist(), self.hi.tolist()
        # Plain floats, once: at 3-vectors, numpy's per-call overhead is most of the controller's cost.
        self._sp = self.setpoint.tolist()
        self._up, self._p0 = self.up.tolist(), self.p0.tolist()
        self._kr, self._kw, self._j = self.kr.tolist(), self.kw.tolist(), self.inertia.tolist()

    def __call__(self, data: mujoco.MjData, step: int) -> None:
        sx, sy, sz, syaw = self._sp[min(step, len(self._sp) - 1)]
        px, py, pz = data.xpos[self.body].tolist()
        q = data.qvel.tolist()
        vx, vy, vz, wx, wy, wz = q[self.dof : self.dof + 6]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = data.xmat[self.body].tolist()
        ux, uy, uz = self._up
        p0x, p0y, p0z = self._p0
        kp, kv, m = self.kp, self.kv, self.mass
        fx = m * (ux - kp * (px - p0x - sx) - kv * vx)
        fy = m * (uy - kp * (py - p0y - sy) - kv * vy)
        fz = m * (uz - kp * (pz - p0z - sz) - kv * vz)
        nf = math.sqrt(fx * fx + fy * fy + fz * fz)
        if nf > 1e-9 * m:
            b3x, b3y, b3z = fx / nf, fy / nf, fz / nf
        else:  # no weight to carry (gravity compensation) and on the set point: keep level
            b3x, b3y, b3z = 0.0, 0.0, 1.0
        yaw = math.atan2(r10, r00) if self.free_yaw else self.yaw0 + syaw
        cx, cy = math.cos(yaw), math.sin(yaw)
        b2x, b2y, b2z = -b3z * cy, b3z * cx, b3x * cy - b3y * cx  # b3 x (cx, cy, 0)
        nb = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / nb, b2y / nb, b2z / nb
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
        # E = Rd^T R with R's columns c_i = (r0i, r1i, r2i) and Rd's (b1, b2, b3); e_R = vee(E - E^T) / 2
        ex = 0.5 * ((b3x * r01 + b3y * r11 + b3z * r21) - (b2x * r02 + b2y * r12 + b2z * r22))
        ey = 0.5 * ((b1x * r02 + b1y * r12 + b1z * r22) - (b3x * r00 + b3y * r10 + b3z * r20))
        ez = 0.5 * ((b2x * r00 + b2y * r10 + b2z * r20) - (b1x * r01 + b1y * r11 + b1z * r21))
        (kr0, kr1, kr2), (kw0, kw1, kw2) = self._kr, self._kw
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = self._j
        ax, ay, az = -kr0 * ex - kw0 * wx, -kr1 * ey - kw1 * wy, -kr2 * ez - kw2 * wz
        jw0, jw1, jw2 = j00 * wx + j01 * wy + j02 * wz, j10 * wx + j11 * wy + j12 * wz, j20 * wx + j21 * wy + j22 * wz
        t0 = j00 * ax + j01 * ay + j02 * az + wy * jw2 - wz * jw1
        t1 = j10 * ax + j11 * ay + j12 * az + wz * jw0 - wx * jw2
        t2 = j20 * ax + j21 * ay + j22 * az + wx * jw1 - wy * jw0
        # The body-frame wrench (R^T f, tau_x, tau_y), then u = B^+ w, the yaw column apart.
        w0, w1, w2 = r00 * fx + r10 * fy + r20 * fz, r01 * fx + r11 * fy + r21 * fz, r02 * fx + r12 * fy + r22 * fz
        main = [p0 * w0 + p1 * w1 + p2 * w2 + p3 * t0 + p4 * t1 for p0, p1, p2, p3, p4, _ in self._pinv]
        yaw_u = [row[5] * t2 for row in self._pinv]
        scale = 1.0
        for mi, yi, lo, hi in zip(main, yaw_u, self._lo, self._hi, strict=True):
            if yi > 0 and hi < math.inf:
                scale = min(scale, max(0.0, (hi - mi) / yi))
            elif yi < 0 and lo > -math.inf:
                scale = min(scale, max(0.0, (lo - mi) / yi))
        data.ctrl[:] = [
            min(hi, max(lo, mi + scale * yi)) for mi, yi, lo, hi in zip(main, yaw_u, self._lo, self._hi, strict=True)
        ]


# -------------------------------------------------------------------------------------------- runner


def gauss_markov(key: jax.Array, steps: int, dim: int, std: float, tau: float, dt: float, x0=None) -> np.ndarray:
    """A stationary first-order Gauss-Markov process, ``(steps, dim)``: ``x_{k+1} = phi x_k +
    sqrt(1 - phi^2) std z_k``, ``phi = exp(-dt / tau)``, ``x_0 ~ N(0, std^2)``; the draws from
    ``key``, the recursion by ``scipy.signal.lfilter`` (no compilation per length). With ``x0``
    (the last value of a previous block) the process continues from it: ``x_0 = phi x0 + ...``."""
    if std == 0 or steps == 0:
        return np.zeros((steps, dim))
    phi = float(np.exp(-dt / tau))
    sd = std * float(np.sqrt(-np.expm1(-2.0 * dt / tau)))
    k0, k1 = jax.random.split(key)
    z = np.array(jax.random.normal(k1, (steps, dim)))
    if x0 is None:
        x0 = std * np.asarray(jax.random.normal(k0, (dim,)))
        z[0] = 0.0  # x_0 itself is the first value
        decay = phi ** np.arange(steps, dtype=np.float64)
    else:
        decay = phi ** np.arange(1, steps + 1, dtype=np.float64)
    return lfilter([sd], [1.0, -phi], z, axis=0) + decay[:, None] * x0[None]


def controlled_signals(
    scene: Scene, freq: float, n: int, control: Control, key: jax.Array, progress: bool = False
) -> tuple[TrueSignals, dict]:
    """Sample every IMU of ``scene`` ``n`` times at ``freq`` Hz under ``control`` (checked here
    first), after ``control.settle`` seconds that are simulated and dropped; returns the signals
    and the controller's description for truth.json."""
    control = check(scene, control)
    k = scene.substeps(freq)
    ns = round(control.settle * freq)
    total = n + ns
    info = {"kind": control.kind, "settle": ns / freq}
    if control.kind == "random":
        sig = true_signals(scene, freq, total, key=key, progress=progress)
        return replace(sig, n=n, values=sig.values[:, ns:]), info
    model = scene.model
    if control.kind == "hold":
        model, u0, converted = servo_model(scene, control.kp, control.kd)
        perturb = control.perturb or 0.0
        info |= {"kp": control.kp, "kd": control.kd, "perturb": perturb, "servos": converted}

        last = [None]  # the perturbation continues across rollout chunks

        def inputs(start, m):
            u = np.broadcast_to(u0, (m, model.nu)).copy()
            if perturb:
                x = gauss_markov(jax.random.fold_in(key, start), m, model.nu, perturb, HOLD_TAU, scene.timestep, last[0])
                last[0] = x[-1]
                u += x
            return u
    elif control.kind == "file":
        t_rows, u_rows = control.table

        def inputs(start, m):
            t = (start + np.arange(m)) * scene.timestep
            idx = np.clip(np.searchsorted(t_rows, t + 1e-12 * scene.timestep, side="right") - 1, 0, len(t_rows) - 1)
            return u_rows[idx]

        info |= {"file": str(control.file), "sha256": _sha256(control.file), "rows": len(t_rows)}
    elif control.kind == "none":

        def inputs(start, m):
            return np.zeros((m, model.nu))
    else:  # hover: closed loop
        perturb = 0.05 if control.perturb is None else control.perturb
        period = hover_period(scene.timestep, control.rate)
        b, _ = hover_allocation(scene.model, start_state(scene), scene.name)
        info |= {
            "perturb": perturb,
            "tau": control.tau,
            "rate": 1.0 / (period * scene.timestep),
            "yaw": "free" if yaw_free(b) else "held",
        }
        values = _hover(scene, freq, total, k, perturb, control.tau, key, rate=control.rate)
        return _signals(scene, freq, n, values[:, ns:], k), info
    values = _open_loop(scene, model, total, k, inputs, progress)
    return _signals(scene, freq, n, values[:, ns:], k), info


def _signals(scene, freq, n, values, k) -> TrueSignals:
    return TrueSignals(scene.name, tuple(i.name for i in scene.imus), float(freq), int(n), values, "stepped", k)


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _open_loop(scene: Scene, model, total: int, k: int, inputs, progress: bool) -> np.ndarray:
    """``mujoco.rollout`` in chunks with precomputed inputs ``inputs(first_step, steps)``."""
    data = start_state(scene)
    if scene.latency:
        fill_history(scene, data)
    state = full_state(model, data)
    cols, nimu = imu_columns(scene), len(scene.imus)
    out = np.empty((nimu, total, len(CHANNELS)))
    for start in range(0, total, CHUNK):
        m = min(CHUNK, total - start)
        control = inputs(start * k, m * k)[None] if model.nu else None
        states, sensordata = mj_rollout.rollout(model, data, state[None], control, nstep=m * k)
        out[:, start : start + m] = sensordata[0, ::k][:, cols].reshape(m, nimu, len(CHANNELS)).transpose(1, 0, 2)
        state = states[0, -1]
    return out


def _hover(
    scene: Scene, freq: float, total: int, k: int, perturb: float, tau: float, key, track: bool = False, rate=HOVER_RATE
):
    model = scene.model
    data = start_state(scene)
    if scene.latency:
        fill_history(scene, data)
    steps = total * k
    sp = gauss_markov(key, steps, 4, perturb, tau, scene.timestep)
    ctl = Hover(model, data, scene.name, sp)
    mujoco.mj_forward(model, data)
    cols, nimu = imu_columns(scene), len(scene.imus)
    out = np.empty((nimu, total, len(CHANNELS)))
    pos = np.empty((total, 3)) if track else None
    period = hover_period(scene.timestep, rate)
    # Events: a controller update every `period` steps, a sensor reading at each sample's first step
    # (mj_step evaluates the sensors before integrating); MuJoCo steps in C from one event to the next.
    step = 0
    for s in range(total):
        if track:
            pos[s] = data.xpos[ctl.body]
        end = step + k
        if step % period == 0:
            ctl(data, step)
        mujoco.mj_step(model, data)
        out[:, s] = data.sensordata[cols].reshape(nimu, len(CHANNELS))
        step += 1
        while step < end:
            if step % period == 0:
                ctl(data, step)
            nxt = min(end, (step // period + 1) * period)
            mujoco.mj_step(model, data, nxt - step)
            step = nxt
    return (out, pos) if track else out


def hover_period(timestep: float, rate: float) -> int:
    """Physics steps between two updates of the hover controller: ``floor(1 / (rate * timestep))``
    (at least 1), so that the controller runs at ``rate`` Hz or faster (1e-9 relative slack, so
    that 100 Hz at a 0.002 s step is 5 steps, not 4)."""
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"hover rate must be a finite number of Hz > 0, got {rate!r}")
    return max(1, math.floor(1.0 / (rate * timestep) * (1 + 1e-9)))


def hover_track(scene: Scene, freq: float, n: int, control: Control, key: jax.Array) -> np.ndarray:
    """The root body's position at each IMU sample under ``hover`` with the inputs of
    :func:`controlled_signals` (same key and settings), ``(n, 3)`` after the settling time."""
    control = check(scene, control)
    k = scene.substeps(freq)
    ns = round(control.settle * freq)
    perturb = 0.05 if control.perturb is None else control.perturb
    return _hover(scene, freq, n + ns, k, perturb, control.tau, key, track=True, rate=control.rate)[1][ns:]
