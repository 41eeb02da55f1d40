"""Benchmark: batches of controlled, contact-rich worlds (``--control hold``), MJX beside the C engine.

The model is the test quadruped (``tests/sim/models/quadruped.xml``: a trunk with inline meshes,
12 torque motors turned into PD servos on the ``home`` keyframe, four feet on a floor, contacts,
joint limits and friction loss on) with an IMU at its bare ``imu`` site. B worlds stand under
``hold`` with their own Gauss-Markov input perturbation (0.02 rad, from each world's key) and their
own initial state (``random_init``: 0.01 rad / 0.05 rad/s spreads), for ``--seconds`` at 100 Hz
(5 physics steps per sample). For each B:

- ``C batch``: :func:`sim.backends.hold.capi_batch` (``mujoco.rollout`` over the machine's cores,
  inputs drawn per world, sample extraction), and ``mujoco.rollout`` alone over the same steps and
  inputs (the CPU floor);
- ``MJX``: :func:`sim.backends.hold.mjx_batch` (jit + vmap + scan on JAX's default device, the GPU
  where there is one; the servo and the perturbation run inside the compiled step loop).

Figures are world-steps per second (worlds x physics steps / wall time), best of ``--repeat`` warm
runs; the first call (compilation) is reported apart, and the largest difference between the MJX
and C signals of the same worlds (float64 both; 1e-4 allowed, see tests/sim/test_hold_batch.py).

    python -m validation.bench_hold_batch [--batch 1,64,1024,4096] [--cpu-batch 1,64,1024] [--seconds 2] \
        [--chunk 100] [--warp 1024,4096] [--out results/bench_hold_batch.md]

``--warp B,...`` adds MuJoCo Warp rows (float32; its 'max diff' is against float64, 1e-2 allowed).
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import argparse  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402

from sim import backends  # noqa: E402
from sim import control as C  # noqa: E402
from sim.backends import hold  # noqa: E402
from sim.scene import load_scene  # noqa: E402
from validation.files import emit  # noqa: E402
from validation.timing import cold_and_warm  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "tests" / "sim" / "models"
FREQ = 100.0
PERTURB = 0.02


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", default="1,64,1024,4096", help="worlds B for MJX")
    p.add_argument("--cpu-batch", default="1,64,1024", help="worlds B for the C engine")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--chunk", type=int, default=100, help="samples per chunk (MJX holds a chunk's inputs)")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--no-mjx", action="store_true")
    p.add_argument("--warp", default="", help="worlds B for MuJoCo Warp (float32; needs the warp extra)")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    scene = load_scene(MODELS / "quadruped.xml", imu_sites=["imu"], keyframe="home")
    n = round(args.seconds * FREQ)
    k = scene.substeps(FREQ)
    steps = n * k
    ctl = C.Control(kind="hold", perturb=PERTURB)
    mjx_on = backends.available("mjx") and not args.no_mjx
    cpu_b = [int(x) for x in args.cpu_batch.split(",") if x]
    mjx_b = [int(x) for x in args.batch.split(",") if x] if mjx_on else []
    warp_b = [int(x) for x in args.warp.split(",") if x] if backends.available("warp") else []
    rows, ref = [], {}
    for b in sorted(set(cpu_b) | set(mjx_b) | set(warp_b)):
        keys = jax.random.split(jax.random.key(b), b)
        init = backends.random_init(scene, keys, qpos_std=0.01, qvel_std=0.05)
        if b in cpu_b:
            first, best, y = cold_and_warm(
                lambda keys=keys, init=init: hold.capi_batch(scene, FREQ, n, keys, ctl, init=init, chunk=args.chunk),
                args.repeat,
            )
            ref[b] = y
            rows.append((b, "C batch (hold.capi_batch, all cores)", first, best, "-"))
            bare, _ = hold.bare_batch(scene, FREQ, n, keys, ctl, init=init)
            f2, b2, _ = cold_and_warm(bare, args.repeat)
            rows.append((b, "mujoco.rollout alone, all cores (floor)", f2, b2, "-"))
        if b in mjx_b:
            first, best, y = cold_and_warm(
                lambda keys=keys, init=init: hold.mjx_batch(scene, FREQ, n, keys, ctl, init=init, chunk=args.chunk),
                args.repeat,
            )
            diff = f"{float(jnp.abs(jnp.asarray(y) - ref[b]).max()):.1e}" if b in ref else "-"
            rows.append((b, f"MJX ({jax.default_backend()})", first, best, diff))
        if b in warp_b:
            first, best, y = cold_and_warm(
                lambda keys=keys, init=init: hold.warp_batch(scene, FREQ, n, keys, ctl, init=init, chunk=args.chunk),
                args.repeat,
            )
            diff = f"{float(jnp.abs(jnp.asarray(y) - ref[b]).max()):.1e}" if b in ref else "-"
            rows.append((b, "MuJoCo Warp (float32)", first, best, diff))
        print(rows[-1], flush=True)
    dev = jax.devices()[0]
    lines = [
        f"# Held quadruped worlds in batches: {args.seconds:g} s at {FREQ:g} Hz ({steps} physics steps a world)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; JAX {jax.__version__} on "
        f"{dev.platform} ({getattr(dev, 'device_kind', '')}); MuJoCo {mujoco.__version__}"
        + (f", mujoco-mjx {_mjx_version()}" if mjx_on else ", mujoco-mjx not installed")
        + f". Chunk {args.chunk} samples. float64 (Warp float32). Best of {args.repeat} warm runs; 'first' includes "
        "compilation. 'max diff' is MJX against the C batch on the same worlds (rad/s, m/s^2).",
        "",
        "| B | what | first [s] | warm [s] | world-steps/s | max diff |",
        "|---:|---|---:|---:|---:|---|",
    ]
    lines += [f"| {b} | {w} | {f:.2f} | {t:.3f} | {b * steps / t:,.0f} | {d} |" for b, w, f, t, d in rows]
    return emit("\n".join(lines) + "\n", args.out)


def _mjx_version() -> str:
    from importlib.metadata import version

    return version("mujoco-mjx")


if __name__ == "__main__":
    main()
