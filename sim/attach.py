"""Bring your own model: MJCF files, ``MjSpec`` and ``MjModel`` objects made ready for IMU sampling.

What :func:`sim.scene.load_scene` needs from a user's model (a MuJoCo Menagerie robot, say):

- :func:`add_imus`: a gyro and an accelerometer attached through ``MjSpec`` at named sites (a
  Menagerie ``imu`` site usually carries no sensor); several sites give several IMUs.
- :func:`keyframe_id`: a keyframe by name, the error listing the model's keyframes.
- :func:`scene_name`: the ``<mujoco model=...>`` name, else the folder of a ``scene.xml``, else the
  file's stem (every Menagerie scene file is ``scene.xml``).
- :func:`model_sha256` and :func:`file_hashes`: what a dataset says made it. The model hash is the
  SHA-256 of the compiled model's MJB bytes (``mj_saveModel``): it covers every included file,
  mesh and texture as MuJoCo compiled them (and changes with the MuJoCo version, which truth.json
  records). The file hashes cover the MJCF and every file it depends on (``mju_getXMLDependencies``).
- :func:`take_cutoffs`: a sensor's ``cutoff`` removed from the model and returned as the IMU's
  saturation limits, so that saturation is applied to the measured output (true + noise), as a
  real sensor saturates, not to the true signal before the noise is added.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import mujoco
import numpy as np

DEFAULT_NAMES = ("", "MuJoCo Model")
"""Model names that say nothing (MuJoCo's default): the scene is named from its file instead."""


def site_names(spec: mujoco.MjSpec) -> list[str]:
    return [s.name for s in spec.sites if s.name]


def add_imus(spec: mujoco.MjSpec, sites: list[str] | tuple[str, ...], where: str) -> None:
    """Attach a gyro (``<site>_gyro``) and an accelerometer (``<site>_accel``) at each named site
    that lacks them. A site that does not exist is an error listing the model's sites."""
    known = site_names(spec)
    for site in sites:
        if site not in known:
            raise ValueError(f"scene {where}: no site {site!r} to attach an IMU to; its sites: {', '.join(known) or 'none'}")
    have = {(s.objname, s.type) for s in spec.sensors if s.objtype == mujoco.mjtObj.mjOBJ_SITE}
    names = {s.name for s in spec.sensors}
    for site in sites:
        for kind, suffix in ((mujoco.mjtSensor.mjSENS_GYRO, "gyro"), (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "accel")):
            if (site, kind) in have:
                continue
            name = f"{site}_{suffix}"
            while name in names:
                name += "_"
            names.add(name)
            spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=site)


def keyframe_names(model: mujoco.MjModel) -> list[str]:
    return [model.key(i).name for i in range(model.nkey)]


def keyframe_id(model: mujoco.MjModel, name: str, where: str) -> int:
    """The index of keyframe ``name``; an error listing the model's keyframes when it has none so named."""
    k = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, name)
    if k < 0:
        names = [n for n in keyframe_names(model) if n]
        raise ValueError(f"scene {where}: no keyframe {name!r}; its keyframes: {', '.join(names) or 'none'}")
    return k


def scene_name(modelname: str | None, path: Path | None) -> str:
    """The model's ``<mujoco model=...>`` name; else the folder of a file named ``scene.xml``; else
    the file's stem; else ``model``."""
    if modelname and modelname not in DEFAULT_NAMES:
        return modelname
    if path is not None:
        return path.parent.name if path.stem == "scene" and path.parent.name else path.stem
    return "model"


def model_sha256(model: mujoco.MjModel) -> str:
    """SHA-256 of the compiled model's MJB bytes (meshes, textures and included files as compiled)."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.sha256(buf.tobytes()).hexdigest()


def file_hashes(path: Path | None) -> dict[str, str]:
    """SHA-256 of the MJCF file and of every file it depends on (includes, meshes, textures),
    keyed by the path relative to the MJCF's folder."""
    if path is None:
        return {}
    try:
        deps = mujoco.mju_getXMLDependencies(str(path))
    except Exception:  # a file MuJoCo cannot parse was refused earlier; be safe
        deps = [str(path)]
    out = {}
    root = path.resolve().parent
    for dep in sorted(set(deps)):
        p = Path(dep).resolve()
        if p.is_file():
            try:
                key = str(p.relative_to(root))
            except ValueError:
                key = str(p)
            out[key] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def take_cutoffs(model: mujoco.MjModel) -> dict[int, float]:
    """Remove every sensor ``cutoff`` from ``model`` (in place) and return ``{sensor id: cutoff}``
    for those that had one: MuJoCo would clip the true signal, and the noise would then be added
    to a clipped value; the dataset clips the measured output instead."""
    out = {}
    for i in range(model.nsensor):
        c = float(model.sensor_cutoff[i])
        if c > 0:
            out[i] = c
            model.sensor_cutoff[i] = 0.0
    return out


def saturate(measured: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Clip each channel of ``measured`` (``(n, 6)``) to ``[-limit, limit]`` (``inf``: no limit), as
    a sensor saturates its output; returns the clipped array and the number of clipped samples
    per channel."""
    limits = np.asarray(limits, dtype=np.float64)
    counts = [int(np.count_nonzero(np.abs(measured[:, c]) > limits[c])) for c in range(measured.shape[1])]
    if not any(counts):
        return measured, counts
    return np.clip(measured, -limits, limits), counts
