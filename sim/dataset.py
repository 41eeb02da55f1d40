"""Synthetic datasets: a scene's true IMU signals plus known noise, written with the truth beside them.

A dataset folder holds, per IMU of the scene, ``<imu>.csv`` (header
``t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z``, rad/s and m/s^2, ``%.17g`` so that the values
read back exactly) and/or ``<imu>.npz`` (arrays ``t``, ``data`` of shape ``(n, 6)``, ``channels``,
and ``clean`` when asked), and ``truth.json``: the continuous (KF) and discrete parameters of every
channel at the dataset's frequency, the scene and its SHA-256, the physics path, the seed and the
package versions. Every file is written atomically and ``truth.json`` last, so a folder with a
truth file is complete. The same arguments give the same files, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import platform
from importlib import metadata
from pathlib import Path

import jax
import numpy as np
from tqdm.auto import tqdm

from .attach import saturate
from .chain import draw_chain
from .conventions import CONVENTIONS
from .files import open_atomic, write_atomic
from .imu_spec import CHANNELS, IMUSpec, load_spec
from .noise import draw_noise
from .scene import DEFAULT_SCENE, Scene, load_scene
from .signals import TrueSignals, true_signals

FORMATS = ("csv", "npz")
CSV_ROWS = 1 << 16
"""Rows per block when writing a CSV (memory stays bounded, the progress bar moves)."""


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("gmwm-testbed", "jax", "jaxlib", "equinox", "mujoco", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def samples_for(freq: float, duration: float | None, n: int | None) -> int:
    """``n`` if given, else ``round(duration * freq)``; at least 2 samples."""
    if n is None:
        if duration is None:
            raise ValueError("give the recording length: a duration in seconds or a number of samples")
        if not duration > 0:
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        n = round(duration * freq)
    if n < 2:
        raise ValueError(f"a recording needs at least 2 samples, got {n} (duration {duration!r} s at {freq:g} Hz)")
    return int(n)


def _write_csv(path: Path, t: np.ndarray, data: np.ndarray, clean: np.ndarray | None, progress: bool) -> None:
    header = ["t", *CHANNELS] + ([f"{c}_true" for c in CHANNELS] if clean is not None else [])
    with open_atomic(path, "w") as fh:
        fh.write(",".join(header) + "\n")
        n = t.shape[0]
        with tqdm(total=n, disable=not progress, desc=f"write {path.name}", unit="row") as bar:
            for a in range(0, n, CSV_ROWS):
                b = min(n, a + CSV_ROWS)
                cols = [t[a:b, None], data[a:b]] + ([clean[a:b]] if clean is not None else [])
                np.savetxt(fh, np.hstack(cols), fmt="%.17g", delimiter=",")
                bar.update(b - a)


def _write_npz(path: Path, t: np.ndarray, data: np.ndarray, clean: np.ndarray | None) -> None:
    arrays = {"t": t, "data": data, "channels": np.array(CHANNELS)}
    if clean is not None:
        arrays["clean"] = np.ascontiguousarray(clean)
    with open_atomic(path, "wb") as fh:
        np.savez(fh, **arrays)


def check_chains(spec: IMUSpec, freq: float, signals) -> bool:
    """Whether any channel has a signal chain; checks each chain's decimation at ``freq`` and its
    range against the true signal's largest value, before any noise is drawn."""
    chained = False
    for c, ch in enumerate(CHANNELS):
        chain = spec.channel(ch).chain
        if chain is None:
            continue
        chained = True
        chain.decimation(freq)
        scale = float(np.max(np.abs(np.asarray(signals.values)[..., c])))
        chain.check_signal(scale, f"IMU {spec.name!r} {ch}")
    return chained


def generate(
    out_dir: str | Path,
    *,
    scene: str | Path | Scene = DEFAULT_SCENE,
    imu: str | Path | IMUSpec | None = None,
    freq: float | None = None,
    duration: float | None = None,
    n: int | None = None,
    seed: int = 0,
    formats: tuple[str, ...] = ("csv",),
    clean: bool = False,
    progress: bool = False,
    signals: TrueSignals | None = None,
    provenance: dict | None = None,
) -> dict:
    """Simulate ``scene`` with the noise of ``imu`` (a spec, a file or a library grade; default
    the industrial-MEMS grade) at ``freq`` Hz for ``duration`` s (or ``n`` samples; both default
    to the spec's), seeded by ``seed``; write the dataset into ``out_dir`` and return the truth.

    ``signals`` gives the true signals when the caller made them (a controller, a trajectory:
    :mod:`sim.control`, :mod:`sim.trajectory`); ``provenance`` adds keys to truth.json's ``scene``
    (keyframe, controller, trajectory). Saturation: each channel's measured output (true + noise)
    is clipped to the scene's limit (a sensor's ``cutoff``) and to the spec's ``range``, whichever
    is smaller, as a real sensor saturates its output; the clipped samples are counted per
    channel in truth.json's ``saturation``."""
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ValueError(f"unknown output format {bad[0] if bad else formats!r}; expected some of {', '.join(FORMATS)}")
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    spec = imu if isinstance(imu, IMUSpec) else load_spec(imu)
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    freq = spec.freq if freq is None else freq
    if freq is None:
        raise ValueError(f"IMU {spec.name!r} gives no sampling frequency: give freq (Hz)")
    if not float(freq) > 0 or not np.isfinite(float(freq)):
        raise ValueError(f"freq must be a positive, finite sampling frequency in Hz, got {freq!r}")
    freq = float(freq)
    n = samples_for(freq, spec.duration if duration is None and n is None else duration, n)
    out_dir = Path(out_dir)

    key = jax.random.key(seed)
    if signals is None:
        signals = true_signals(scene, freq, n, key=jax.random.fold_in(key, 1_000_003), progress=progress)
    elif signals.n != n or signals.freq != freq:
        raise ValueError(f"signals hold {signals.n} samples at {signals.freq:g} Hz; the dataset needs {n} at {freq:g} Hz")
    limits = saturation_limits(scene, spec, len(signals.imus))
    saturation = {}
    t = np.arange(n, dtype=np.float64) / freq
    chained = check_chains(spec, freq, signals)
    clipped = {}
    files = []
    for i, name in enumerate(signals.imus):
        true = signals.of(i)
        if chained:
            out, clipped[name] = draw_chain(spec, freq, n, key, imu=i, signal=signals.values[i])
            data = np.asarray(out).T
        else:
            data = np.asarray(draw_noise(spec, freq, n, key, imu=i, signal=signals.values[i])).T
        data, counts = saturate(data, limits[i])
        saturation[name] = {
            c: {"limit": float(limits[i][j]), "count": counts[j]}
            for j, c in enumerate(CHANNELS)
            if np.isfinite(limits[i][j])
        }
        keep = true if clean else None
        if "csv" in formats:
            _write_csv(out_dir / f"{name}.csv", t, data, keep, progress)
            files.append(f"{name}.csv")
        if "npz" in formats:
            _write_npz(out_dir / f"{name}.npz", t, data, keep)
            files.append(f"{name}.npz")

    truth = {
        "scene": {
            "name": scene.name,
            "file": scene.path.name if scene.path is not None else "",
            "sha256": hashlib.sha256(scene.path.read_bytes()).hexdigest() if scene.path is not None else "",
            "source": scene.source,
            "model_sha256": scene.model_sha256,
            "files": scene.files,
            "keyframe": scene.keyframe,
            "motion": scene.motion,
            "path": signals.path,
            "timestep": scene.timestep,
            "substeps": signals.substeps,
            "latency": scene.latency,
            "hold": scene.hold,
            "imus": list(signals.imus),
            **(provenance or _default_provenance(scene)),
        },
        "saturation": saturation,
        "imu": {"name": spec.name, "title": spec.title, "origin": spec.origin, "sources": spec.sources},
        "freq": freq,
        "n": n,
        "duration": n / freq,
        "seed": seed,
        "rng": "jax.random.key(seed) (threefry2x32); IMU i channel c: fold_in(fold_in(key, i), c)",
        "channels": spec.truth(freq),
        "conventions": CONVENTIONS,
        "files": files,
        "versions": versions(),
    }
    for c, ch in enumerate(CHANNELS):
        if chained and spec.channel(ch).chain is not None:
            truth["channels"][ch]["chain"]["clipped"] = {imu_name: clipped[imu_name][c] for imu_name in signals.imus}
    write_atomic(out_dir / "truth.json", json.dumps(truth, indent=2) + "\n")
    return truth


def saturation_limits(scene: Scene, spec: IMUSpec, nimu: int) -> list[np.ndarray]:
    """Per IMU, each channel's output limit: the smaller of the scene's (sensor ``cutoff``) and
    the spec's ``range`` (``inf`` where neither gives one)."""
    rng = np.array([getattr(spec, "range", {}).get(c.split("_")[0], np.inf) for c in CHANNELS], dtype=np.float64)
    out = []
    for i in range(nimu):
        own = np.asarray(scene.limits[i], dtype=np.float64) if i < len(scene.limits) else np.full(len(CHANNELS), np.inf)
        out.append(np.minimum(own, rng))
    return out


def _default_provenance(scene: Scene) -> dict:
    """What drove a dataset made without a controller: the random inputs of an actuated dynamic scene."""
    if scene.motion == "dynamic" and scene.model.nu:
        return {"control": {"kind": "random", "settle": 0.0}}
    return {}
