"""``gmwm scenes``, ``gmwm simulate`` and ``gmwm datasets``: scenes to datasets."""

from __future__ import annotations

import argparse
from pathlib import Path

AUTO_CSV_ROWS = 2_000_000
"""``--format auto`` writes CSV up to this many samples and NPZ beyond (a 6-hour kHz CSV is gigabytes)."""


def _formats(value: str, n: int) -> tuple[str, ...]:
    from sim.dataset import FORMATS

    if value == "auto":
        return ("csv",) if n <= AUTO_CSV_ROWS else ("npz",)
    out = tuple(f.strip() for f in value.split(",") if f.strip())
    bad = [f for f in out if f not in FORMATS]
    if bad or not out:
        raise ValueError(
            f"--format: unknown format {bad[0] if bad else value!r}; expected auto or some of {', '.join(FORMATS)}"
        )
    return out


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (value > 0 and value != float("inf")):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def add_parsers(sub) -> None:
    p = sub.add_parser("scenes", help="list the MuJoCo scenes and their IMUs")
    p.set_defaults(func=run_scenes)

    p = sub.add_parser("simulate", help="simulate a scene's IMU with known noise and write a dataset")
    p.add_argument(
        "--scene", default=None, help="scene name (gmwm scenes) or an MJCF path (default static_bench; --trajectory: a rig)"
    )
    p.add_argument(
        "--imu",
        default=None,
        metavar="SPEC",
        help="IMU noise: a .json/.yaml specification, a library grade (gmwm datasets list; the default is the "
        "industrial-mems grade) or 'default', the embedded default IMU of gmwm run (200 Hz)",
    )
    p.add_argument("--freq", type=float, default=None, help="IMU sampling frequency in Hz (default: the spec's)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--duration", type=float, default=None, help="seconds (default: the spec's)")
    length.add_argument("--n", type=int, default=None, help="number of samples instead of a duration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder (created)")
    p.add_argument("--format", default="auto", help="csv, npz or csv,npz (auto: csv up to 2e6 samples, else npz)")
    p.add_argument("--clean", action="store_true", help="also write the noise-free signal")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing dataset in --out whole (its files are removed; the folder is swapped "
        "in one step once the new dataset is complete)",
    )
    p.add_argument("--latency", type=float, default=0.0, help="IMU output delay in s (MuJoCo sensor delay; dynamic scenes)")
    p.add_argument(
        "--hold", type=float, default=0.0, help="sample-and-hold period in s (MuJoCo sensor interval; dynamic scenes)"
    )
    add_model_arguments(p)
    p.set_defaults(func=run_simulate)

    p = sub.add_parser("datasets", help="the synthetic library datasets (IMU grades)")
    dsub = p.add_subparsers(dest="datasets_command", metavar="ACTION", required=True)
    d = dsub.add_parser("list", help="the library's IMU grades")
    d.set_defaults(func=run_datasets_list)
    d = dsub.add_parser("generate", help="generate a grade's dataset on the static bench")
    d.add_argument("name", help="grade name (gmwm datasets list)")
    d.add_argument("--out", default=None, metavar="DIR", help="default datasets/NAME")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--duration", type=float, default=None, help="override the grade's duration (s)")
    d.add_argument("--format", default="auto", help="csv, npz or csv,npz (auto: csv up to 2e6 samples, else npz)")
    d.add_argument("--force", action="store_true", help="replace an existing dataset in --out whole")
    d.set_defaults(func=run_datasets_generate)


def add_model_arguments(p) -> None:
    """Bring your own model (issue 19): IMUs at sites, keyframe, timestep, control, trajectory."""
    p.add_argument(
        "--imu-site", action="append", default=None, metavar="SITE", help="attach a gyro + accelerometer at SITE (repeat)"
    )
    p.add_argument("--keyframe", default=None, metavar="NAME", help="start from keyframe NAME (default 'start' if any)")
    p.add_argument("--timestep", type=float, default=None, metavar="S", help="override the physics timestep (s)")
    p.add_argument(
        "--control", default=None, metavar="CTRL", help="random (default), hold, hover, none, or FILE.csv of actuator inputs"
    )
    p.add_argument("--settle", type=float, default=0.0, metavar="S", help="seconds simulated first and discarded")
    p.add_argument("--perturb", type=float, default=None, help="hold: input perturbation std; hover: set-point std (m, rad)")
    p.add_argument("--kp", type=float, default=None, help="hold: servo stiffness (N m/rad; default 100)")
    p.add_argument("--kd", type=float, default=None, help="hold: servo damping (N m s/rad; default 2)")
    p.add_argument(
        "--trajectory", default=None, metavar="TRAJ.csv", help="move the IMU along a pose track (t,x,y,z,qw,qx,qy,qz)"
    )


def run_scenes(args: argparse.Namespace) -> int:
    from faces.report import table
    from sim.scene import list_scenes, load_scene

    rows = []
    for name in list_scenes():
        s = load_scene(name)
        rows.append([name, s.motion, ", ".join(i.name for i in s.imus), f"{s.timestep:g}", s.description])
    print(table(["scene", "motion", "IMUs", "timestep [s]", "what it is"], rows))
    return 0


def _simulate(
    out: Path,
    scene,
    imu,
    freq,
    duration,
    n,
    seed: int,
    fmt: str,
    clean: bool,
    latency: float = 0.0,
    hold: float = 0.0,
    scene_opts: dict | None = None,
    drive=None,
    force: bool = False,
) -> int:
    from sim.dataset import generate, samples_for
    from sim.imu_spec import load_spec
    from sim.scene import load_scene

    _positive("--freq", freq)
    _positive("--duration", duration)
    if n is not None and n < 2:
        raise ValueError(f"--n must be at least 2 samples, got {n}")
    if seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {seed}")
    spec = load_spec(imu)
    freq = spec.freq if freq is None else freq
    if freq is None:
        raise ValueError(f"IMU {spec.name!r} gives no sampling frequency: pass --freq")
    if drive is not None and duration is None and n is None and drive.default_n(freq) is not None:
        n = drive.default_n(freq)  # a trajectory's span
    n = samples_for(freq, spec.duration if duration is None and n is None else duration, n)
    formats = _formats(fmt, n)
    loaded = load_scene(scene, latency=latency, hold=hold, **(scene_opts or {}))
    if drive is None or drive.trajectory is None:
        loaded.substeps(freq)  # a timestep that does not divide the IMU period fails before anything runs
    signals = provenance = None
    if drive is not None:
        drive.check(loaded)
        signals, provenance = drive.make(loaded, freq, n, seed, progress=n >= 200_000)
    from sim.files import staged_dir

    with staged_dir(out, replace=force) as tmp:  # the folder is the old dataset or the new one, never a mix
        truth = generate(
            tmp,
            scene=loaded,
            imu=spec,
            freq=freq,
            n=n,
            seed=seed,
            formats=formats,
            clean=clean,
            progress=n >= 200_000,
            signals=signals,
            provenance=provenance,
        )
    sc = truth["scene"]
    print(
        f"{sc['name']} ({sc['motion']}, {sc['path']} path) with IMU {spec.name!r}: {n} samples at {freq:g} Hz "
        f"({n / freq:g} s), seed {seed}"
    )
    for f in [*truth["files"], "truth.json"]:
        print(f"  wrote {out / f}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    from sim.sources import prepare

    drive = prepare(args.control, args.trajectory, settle=args.settle, perturb=args.perturb, kp=args.kp, kd=args.kd)
    scene = args.scene
    if scene is None:
        from sim.trajectory import rig_spec

        scene = rig_spec() if args.trajectory else "static_bench"
    if args.trajectory and (args.latency or args.hold):
        raise ValueError("--latency and --hold apply to a stepped simulation, not to --trajectory (kinematic)")
    opts = {"imu_sites": args.imu_site, "keyframe": args.keyframe, "timestep": args.timestep}
    return _simulate(
        Path(args.out),
        scene,
        args.imu,
        args.freq,
        args.duration,
        args.n,
        args.seed,
        args.format,
        args.clean,
        args.latency,
        args.hold,
        scene_opts=opts,
        drive=drive,
        force=args.force,
    )


def run_datasets_list(args: argparse.Namespace) -> int:
    from faces.report import table
    from sim.imu_spec import library_grades, load_spec

    rows = []
    for name in library_grades():
        s = load_spec(name)
        rows.append(
            [name, s.title, f"{s.freq:g}", f"{s.duration / 3600:g}", s.channel("gyro_x").model, s.channel("accel_x").model]
        )
    print(table(["name", "what", "freq [Hz]", "hours", "gyro model", "accel model"], rows))
    return 0


def run_datasets_generate(args: argparse.Namespace) -> int:
    from sim.imu_spec import library_grades

    if args.name not in library_grades():
        raise ValueError(f"unknown dataset {args.name!r}; the library has {', '.join(library_grades())}")
    out = Path(args.out) if args.out else Path("datasets") / args.name
    return _simulate(
        out, "static_bench", args.name, None, args.duration, None, args.seed, args.format, False, force=args.force
    )
