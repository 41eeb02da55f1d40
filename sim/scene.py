"""Scenes: MJCF files carrying one or more IMUs, compiled for what sampling them needs.

An IMU is a site with a ``gyro`` and an ``accelerometer`` sensor on it (named ``<site>_gyro`` and
``<site>_accel`` by convention, but any names work). Each scene says, in a ``<custom>`` text
``gmwm_motion``, how its true signals are produced:

- ``static``: no degrees of freedom; one forward pass gives the constant signal.
- ``prescribed``: the joints move at the constant velocities of keyframe ``start`` (a rate
  table's servo); kinematics and sensors only (``mj_inverse`` with ``qacc = 0``), no dynamics.
- ``dynamic``: the physics is stepped (``mujoco.rollout``), driven by the scene's actuators with
  random inputs when it has any.

Loading strips every sensor that is not an IMU's (they would be computed at every step for
nothing) and disables the contact and constraint stages when the scene cannot use them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

SCENES_DIR = Path(__file__).resolve().parents[1] / "scenes"
"""The project's MJCF scenes (``scenes/`` at the top of the repository)."""

MOTIONS = ("static", "prescribed", "dynamic")
DEFAULT_SCENE = "static_bench"


@dataclass(frozen=True)
class IMU:
    """One IMU of a scene: its site and where its sensors sit in ``sensordata``."""

    name: str
    gyro: int
    """First index of the gyro's 3 values (rad/s, IMU frame) in the stripped model's sensordata."""
    accel: int
    """First index of the accelerometer's 3 values (specific force, m/s^2, IMU frame)."""


@dataclass(frozen=True, eq=False)
class Scene:
    """A compiled scene: ``model`` holds only the IMU sensors, unused stages disabled."""

    name: str
    path: Path | None
    model: mujoco.MjModel
    imus: tuple[IMU, ...]
    motion: str
    description: str
    numeric: dict[str, tuple[float, ...]] = field(default_factory=dict)
    disabled: tuple[str, ...] = ()
    """The pipeline stages disabled because the scene has nothing for them (``contact``, ``constraint``)."""
    latency: float = 0.0
    """IMU output delay (s), MuJoCo's sensor ``delay``: the reading at t is the state's at t - latency."""
    hold: float = 0.0
    """Sample-and-hold period (s), MuJoCo's sensor ``interval``: the IMU computes a reading every
    ``hold`` seconds and holds it in between (0: every physics step)."""
    instant: mujoco.MjModel | None = None
    """The same model without latency or hold (the instantaneous readings), when either is set."""
    keyframe: str | None = None
    """The keyframe the state starts from (``None``: the model's defaults, ``qpos0``)."""
    limits: tuple[tuple[float, ...], ...] = ()
    """Per IMU, the saturation limit of each channel (gyro x, y, z, accel x, y, z; ``inf``: none),
    from the sensors' ``cutoff``, which is removed from the model (see :mod:`sim.attach`)."""
    model_sha256: str = ""
    """SHA-256 of the compiled model's MJB bytes (:func:`sim.attach.model_sha256`)."""
    files: dict[str, str] = field(default_factory=dict)
    """SHA-256 of the MJCF and of every file it includes or loads (empty for an MjSpec or MjModel)."""
    source: str = "file"
    """What was loaded: ``file``, ``MjSpec`` or ``MjModel``."""

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def xml(self) -> str:
        return self.path.read_text() if self.path is not None else ""

    def imu(self, name: str | None = None) -> IMU:
        if name is None:
            return self.imus[0]
        for imu in self.imus:
            if imu.name == name:
                return imu
        raise ValueError(f"scene {self.name!r} has no IMU {name!r}; its IMUs: {', '.join(i.name for i in self.imus)}")

    def substeps(self, freq: float) -> int:
        """Physics steps per IMU sample, ``round(1 / (freq * timestep))``; the physics timestep must
        divide the IMU period (to 1e-9 relative), else the samples would not fall on physics steps."""
        freq = float(freq)
        if not freq > 0 or freq != freq or freq == float("inf"):
            raise ValueError(f"freq must be a positive, finite sampling frequency in Hz, got {freq!r}")
        if self.motion != "dynamic":
            return 1
        ratio = 1.0 / (freq * self.timestep)
        k = round(ratio)
        if k < 1 or abs(ratio - k) > 1e-9 * ratio:
            valid = sorted({1.0 / (self.timestep * m) for m in range(1, 41) if (1.0 / (self.timestep * m)).is_integer()})
            raise ValueError(
                f"scene {self.name!r}: the physics timestep {self.timestep:g} s does not divide the IMU period "
                f"1/{freq:g} Hz = {1.0 / freq:g} s ({ratio:.6g} steps per sample); pick a frequency such as "
                f"{', '.join(f'{v:g}' for v in valid[-6:][::-1])} Hz, or a scene timestep 1/(k * {freq:g}) s (--timestep)"
            )
        return k


def list_scenes() -> list[str]:
    """The names of the shipped scenes."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.xml"))


def _custom(model: mujoco.MjModel) -> tuple[dict[str, str], dict[str, tuple[float, ...]]]:
    texts = {}
    for i in range(model.ntext):
        start, size = int(model.text_adr[i]), int(model.text_size[i])
        texts[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i)] = model.text_data[start : start + size - 1].decode()
    numeric = {}
    for i in range(model.nnumeric):
        start, size = int(model.numeric_adr[i]), int(model.numeric_size[i])
        numeric[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i)] = tuple(
            float(v) for v in model.numeric_data[start : start + size]
        )
    return texts, numeric


def _can_collide(model: mujoco.MjModel) -> bool:
    if model.npair:
        return True
    body = model.geom_bodyid
    for i in range(model.ngeom):
        for j in range(i + 1, model.ngeom):
            if body[i] == body[j]:
                continue
            if (model.geom_contype[i] & model.geom_conaffinity[j]) or (model.geom_contype[j] & model.geom_conaffinity[i]):
                return True
    return False


def _has_constraints(model: mujoco.MjModel) -> bool:
    return bool(
        model.neq
        or model.jnt_limited.any()
        or (model.ntendon and model.tendon_limited.any())
        or (model.nv and (model.dof_frictionloss > 0).any())
    )


def load_scene(
    name_or_path: str | Path | mujoco.MjSpec | mujoco.MjModel = DEFAULT_SCENE,
    *,
    imus: list[str] | None = None,
    latency: float = 0.0,
    hold: float = 0.0,
    imu_sites: list[str] | tuple[str, ...] | None = None,
    keyframe: str | None = None,
    timestep: float | None = None,
) -> Scene:
    """Load a scene by name (a file in ``scenes/``), MJCF path, ``mujoco.MjSpec`` (copied, never
    changed) or ``mujoco.MjModel`` (copied), keeping only the IMU sensors.

    ``imu_sites`` attaches a gyro and an accelerometer at each named site (through ``MjSpec``;
    see :func:`sim.attach.add_imus`); ``imus`` selects IMUs by site name (default: all of them,
    in the file's order). ``keyframe`` names the starting state (default ``start`` when the model
    has one, else the model's ``qpos0``); ``timestep`` (s) overrides the physics step. ``latency``
    and ``hold`` (seconds, multiples of the physics timestep) set MuJoCo's sensor ``delay`` and
    ``interval`` on the IMU sensors: output latency and sample-and-hold, computed by MuJoCo's
    sensor history during the stepped physics. Sensor ``cutoff`` values become the IMUs'
    saturation :attr:`Scene.limits` (applied to true + noise by :mod:`sim.dataset`).

    An ``MjModel`` cannot be edited: it takes no ``imu_sites``, ``latency`` or ``hold`` (pass its
    ``MjSpec`` or MJCF file for those), and keeps its other sensors.
    """
    from . import attach

    if timestep is not None and not (float(timestep) > 0 and float(timestep) != float("inf")):
        raise ValueError(f"timestep must be a finite number of seconds > 0, got {timestep!r}")
    if isinstance(name_or_path, mujoco.MjModel):
        return _from_model(name_or_path, imus, latency, hold, imu_sites, keyframe, timestep)
    if isinstance(name_or_path, mujoco.MjSpec):
        path, where, source = None, f"MjSpec {name_or_path.modelname!r}", "MjSpec"
        spec = name_or_path.copy()
    else:
        path = Path(name_or_path)
        if path.suffix != ".xml":
            path = SCENES_DIR / f"{name_or_path}.xml"
        if not path.is_file():
            raise ValueError(
                f"unknown scene {str(name_or_path)!r}: no file {path}; shipped scenes: {', '.join(list_scenes())}"
            )
        where, source = str(path), "file"
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as err:  # mujoco raises ValueError with the parser's message
            raise ValueError(f"scene {path}: MuJoCo could not load it: {err}") from err
    if imu_sites:
        attach.add_imus(spec, list(imu_sites), where)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    try:
        full = spec.compile()
    except Exception as err:
        raise ValueError(f"scene {where}: MuJoCo could not load it: {err}") from err
    texts, numeric = _custom(full)
    motion = texts.get("gmwm_motion", "dynamic" if full.nv else "static")
    if motion not in MOTIONS:
        raise ValueError(f"scene {where}: gmwm_motion is {motion!r}; expected one of {', '.join(MOTIONS)}")
    if motion == "static" and full.nv:
        raise ValueError(f"scene {where}: gmwm_motion is 'static' but the scene has {full.nv} degrees of freedom")
    key = _keyframe(full, keyframe, motion, where)

    # Pair gyros and accelerometers by site.
    sensors = list(spec.sensors)
    by_site: dict[str, dict[str, int]] = {}
    for i, s in enumerate(sensors):
        if s.objtype == mujoco.mjtObj.mjOBJ_SITE and s.type in (
            mujoco.mjtSensor.mjSENS_GYRO,
            mujoco.mjtSensor.mjSENS_ACCELEROMETER,
        ):
            kind = "gyro" if s.type == mujoco.mjtSensor.mjSENS_GYRO else "accel"
            by_site.setdefault(s.objname, {})[kind] = i
    sites = [site for site, pair in by_site.items() if len(pair) == 2]
    if not sites:
        raise ValueError(
            f"scene {where}: no IMU (a site with both a gyro and an accelerometer sensor); "
            f"attach one with imu_sites (--imu-site) at one of its sites: {', '.join(attach.site_names(spec)) or 'none'}"
        )
    if imus is not None:
        unknown = [i for i in imus if i not in sites]
        if unknown:
            raise ValueError(f"scene {where}: no IMU {unknown[0]!r}; its IMUs: {', '.join(sites)}")
        sites = list(imus)
    keep = {by_site[s][k] for s in sites for k in ("gyro", "accel")}
    cutoff: dict[tuple[str, str], float] = {}
    for i, s in enumerate(sensors):
        if i not in keep:
            spec.delete(s)
            continue
        kind = "gyro" if s.type == mujoco.mjtSensor.mjSENS_GYRO else "accel"
        if not s.name:  # unnamed sensors get the conventional names, to be found in the compiled model
            s.name = f"{s.objname}_{kind}"
        if s.cutoff > 0:  # saturation moves from the true signal to the measured output
            cutoff[s.objname, kind] = float(s.cutoff)
            s.cutoff = 0.0
    instant = spec.compile()
    dt = float(instant.opt.timestep)
    _check_delay(latency, hold, dt, motion, where)
    if latency or hold:
        for s in spec.sensors:
            s.delay = float(latency)
            s.nsample = round(latency / dt) + 2  # the history the delay and the hold read from
            s.interval = [float(hold), 0.0]
    model = spec.compile() if (latency or hold) else instant
    _disable_unused(model, instant)

    adr = {
        (model.site(int(model.sensor_objid[i])).name, int(model.sensor_type[i])): int(model.sensor_adr[i])
        for i in range(model.nsensor)
    }
    gyro, accel = int(mujoco.mjtSensor.mjSENS_GYRO), int(mujoco.mjtSensor.mjSENS_ACCELEROMETER)
    table = [IMU(site, gyro=adr[site, gyro], accel=adr[site, accel]) for site in sites]
    inf = float("inf")
    limits = tuple((cutoff.get((s, "gyro"), inf),) * 3 + (cutoff.get((s, "accel"), inf),) * 3 for s in sites)
    return Scene(
        name=attach.scene_name(spec.modelname, path),
        path=path,
        model=model,
        imus=tuple(table),
        motion=motion,
        description=texts.get("gmwm_description", ""),
        numeric=numeric,
        disabled=_disabled(model),
        latency=float(latency),
        hold=float(hold),
        instant=instant if (latency or hold) else None,
        keyframe=key,
        limits=limits,
        model_sha256=attach.model_sha256(instant),
        files=attach.file_hashes(path),
        source=source,
    )


def _keyframe(model: mujoco.MjModel, keyframe: str | None, motion: str, where: str) -> str | None:
    from . import attach

    if keyframe is not None:
        attach.keyframe_id(model, keyframe, where)
        key = keyframe
    else:
        key = "start" if any(model.key(i).name == "start" for i in range(model.nkey)) else None
    if motion == "prescribed" and key is None:
        raise ValueError(f"scene {where}: a prescribed motion needs a keyframe named 'start' with the joint velocities")
    return key


def _check_delay(latency: float, hold: float, dt: float, motion: str, where: str) -> None:
    for name, value in (("latency", latency), ("hold", hold)):
        value = float(value)
        if not (value >= 0 and value != float("inf")):
            raise ValueError(f"{name} must be a finite number of seconds >= 0, got {value!r}")
        if value and abs(value / dt - round(value / dt)) > 1e-9 * max(1.0, value / dt):
            raise ValueError(f"{name} {value:g} s is not a multiple of the scene's physics timestep {dt:g} s")
    if (latency or hold) and motion != "dynamic":
        raise ValueError(
            f"scene {where}: latency and hold apply to a dynamic scene (its signal is stepped); "
            f"the {motion} scene's readings do not change with them"
        )


def _disabled(model: mujoco.MjModel) -> tuple[str, ...]:
    flags = int(model.opt.disableflags)
    out = []
    if flags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        out.append("contact")
    if flags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT:
        out.append("constraint")
    return tuple(out)


def _disable_unused(model: mujoco.MjModel, instant: mujoco.MjModel) -> None:
    """Disable the contact stage when nothing can collide, and the constraint stage when moreover
    nothing constrains the motion, in both models."""
    disabled = []
    if not _can_collide(model):
        disabled.append("contact")
        if not _has_constraints(model):
            disabled.append("constraint")
    for m in {id(model): model, id(instant): instant}.values():
        if "contact" in disabled:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        if "constraint" in disabled:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT


def _from_model(model, imus, latency, hold, imu_sites, keyframe, timestep) -> Scene:
    """An ``MjModel`` as it is (copied): its IMU sensor pairs found in the compiled model."""
    from . import attach

    where = "MjModel"
    if imu_sites:
        raise ValueError("an MjModel cannot take new sensors (imu_sites); pass its MjSpec or MJCF file to attach IMUs")
    if latency or hold:
        raise ValueError("an MjModel cannot take latency or hold (they resize the sensor history); pass its MjSpec")
    model = copy.copy(model)
    if timestep is not None:
        model.opt.timestep = float(timestep)
    texts, numeric = _custom(model)
    motion = texts.get("gmwm_motion", "dynamic" if model.nv else "static")
    if motion not in MOTIONS:
        raise ValueError(f"scene {where}: gmwm_motion is {motion!r}; expected one of {', '.join(MOTIONS)}")
    key = _keyframe(model, keyframe, motion, where)
    gyro, accel = int(mujoco.mjtSensor.mjSENS_GYRO), int(mujoco.mjtSensor.mjSENS_ACCELEROMETER)
    by_site: dict[str, dict[int, int]] = {}
    for i in range(model.nsensor):
        if int(model.sensor_objtype[i]) == mujoco.mjtObj.mjOBJ_SITE and int(model.sensor_type[i]) in (gyro, accel):
            by_site.setdefault(model.site(int(model.sensor_objid[i])).name, {})[int(model.sensor_type[i])] = i
    sites = [s for s, pair in by_site.items() if len(pair) == 2]
    if not sites:
        raise ValueError(f"scene {where}: no IMU (a site with both a gyro and an accelerometer sensor)")
    if imus is not None:
        unknown = [i for i in imus if i not in sites]
        if unknown:
            raise ValueError(f"scene {where}: no IMU {unknown[0]!r}; its IMUs: {', '.join(sites)}")
        sites = list(imus)
    cut = attach.take_cutoffs(model)
    inf = float("inf")
    limits = tuple((cut.get(by_site[s][gyro], inf),) * 3 + (cut.get(by_site[s][accel], inf),) * 3 for s in sites)
    _disable_unused(model, model)
    table = [
        IMU(s, gyro=int(model.sensor_adr[by_site[s][gyro]]), accel=int(model.sensor_adr[by_site[s][accel]])) for s in sites
    ]
    return Scene(
        name=attach.scene_name(None, None),
        path=None,
        model=model,
        imus=tuple(table),
        motion=motion,
        description=texts.get("gmwm_description", ""),
        numeric=numeric,
        disabled=_disabled(model),
        keyframe=key,
        limits=limits,
        model_sha256=attach.model_sha256(model),
        source="MjModel",
    )
