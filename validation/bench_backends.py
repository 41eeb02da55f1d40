"""Benchmark: the batched physics backends, worlds x samples per second over B randomized worlds.

For each scene (the multirotor, shaken by random inputs; the pendulum, from randomized initial
angles) and each number of worlds B, the clean IMU signals of B worlds of ``n`` samples are produced
by every installed backend of :mod:`sim.backends`: the C API (``mujoco.rollout``, B worlds over
the machine's cores, and on one thread; beside it ``mujoco.rollout`` alone over the same steps, the
floor), MJX (jit + vmap, on JAX's default device) and MuJoCo Warp
(on warp's default device: the GPU where there is one). Each figure is the best warm run of
``--repeat`` (the first call, which compiles, is reported apart); the largest difference of each
backend's signals from the C API's is printed beside it (float64 MJX ~1e-14, float32 Warp ~1e-5).

    python -m validation.bench_backends [--worlds 8,64] [--n 200] [--scenes multirotor,pendulum] [--out FILE]

On a GPU machine (CUDA jaxlib and warp): ``python3 -m validation.bench_backends --out FILE`` picks
larger batches by default (``--worlds 64,1024,4096 --n 500``); ``--scenes multirotor`` halves the run.
"""

from __future__ import annotations

import os

# JAX would otherwise take 75% of a GPU's memory at start, leaving MuJoCo Warp too little.
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import argparse  # noqa: E402
import platform  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from sim import backends  # noqa: E402
from sim.backends import capi  # noqa: E402
from sim.scene import load_scene  # noqa: E402
from validation.files import emit  # noqa: E402
from validation.timing import cold_and_warm  # noqa: E402

FREQ = {"multirotor": 400.0, "pendulum": 400.0}
SPREAD = {"multirotor": (0.0, 0.0), "pendulum": (0.3, 0.0)}
"""Initial-state spreads (qpos_std, qvel_std) of each scene's worlds: the multirotor's worlds differ
through their inputs, the pendulum's (no inputs) through their release angle."""


def _gpu() -> bool:
    if jax.default_backend() == "gpu":
        return True
    if backends.available("warp"):
        import warp

        return warp.get_device().is_cuda
    return False


def _machine() -> str:
    cpu = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    parts = [cpu, f"JAX {jax.__version__} on {jax.devices()[0].device_kind}"]
    if backends.available("warp"):
        import mujoco_warp
        import warp

        parts.append(f"mujoco_warp {mujoco_warp.__version__} / warp {warp.__version__} on {warp.get_device().alias}")
    if backends.available("mjx"):
        from importlib.metadata import version

        parts.append(f"mujoco-mjx {version('mujoco-mjx')}")
    return "; ".join(parts)


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--worlds", default=None, help="comma-separated B values (default 8,64 on a CPU, 64,1024,4096 on a GPU)")
    p.add_argument("--n", type=int, default=None, help="IMU samples per world (default 200 on a CPU, 500 on a GPU)")
    p.add_argument("--scenes", default="multirotor,pendulum")
    p.add_argument("--backends", default=",".join(backends.BACKENDS), help="those not installed are skipped")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    gpu = _gpu()
    worlds = [int(b) for b in (args.worlds or ("64,1024,4096" if gpu else "8,64")).split(",")]
    n = args.n or (500 if gpu else 200)
    wanted = args.backends.split(",")
    skipped = [b for b in wanted if not backends.available(b)]
    names = [b for b in wanted if b not in skipped]
    lines = [
        f"# Batched backends: worlds x samples per second, n = {n} samples per world",
        "",
        f"Machine: {_machine()}. float64 except Warp (float32). Best of {args.repeat} warm runs; "
        "'first' is the first call (compilation included). Ratios are to the C API on all cores.",
        "",
    ]
    if skipped:
        lines += [f"Not installed here (skipped): {', '.join(skipped)}.", ""]
    lines += [
        "| scene | B | backend | first [s] | warm [s] | worlds x samples / s | ratio to C API | max diff to C API |",
        "|---|---:|---|---:|---:|---:|---:|---|",
    ]
    for name in args.scenes.split(","):
        scene = load_scene(name)
        freq = FREQ.get(name, 400.0)
        for b in worlds:
            keys = jax.random.split(jax.random.key(0), b)
            q_std, v_std = SPREAD.get(name, (0.0, 0.0))
            init = backends.random_init(scene, keys, qpos_std=q_std, qvel_std=v_std)
            runs = []  # (label, rollout_batch, extra keyword arguments)
            if "capi" in names:
                runs += [("C API rollout, all cores", capi.rollout_batch, {})]
                if b == worlds[0]:  # one thread's throughput does not depend on B: measured once
                    runs += [("C API rollout, 1 thread", capi.rollout_batch, {"threads": 1})]
            runs += [(backend, backends.get(backend), {}) for backend in ("mjx", "warp") if backend in names]
            if "capi" in names:  # the floor: mujoco.rollout alone, inputs and outputs allocated beforehand
                bare = capi.bare_rollout_batch(scene, freq, n, keys, init=init)
                first, warm, _ = cold_and_warm(bare, args.repeat)
                lines.append(
                    f"| {name} ({freq:g} Hz, {scene.substeps(freq)} steps/sample) | {b} | bare mujoco.rollout, all cores "
                    f"(floor) | {first:.3f} | {warm:.3f} | {b * n / warm:,.0f} | - | - |"
                )
                print(lines[-1], flush=True)
            ref = t_ref = None
            for label, fn, kw in runs:
                first, warm, y = cold_and_warm(lambda fn=fn, kw=kw: fn(scene, freq, n, keys, init=init, **kw), args.repeat)  # noqa: B023
                y = jnp.asarray(y)
                if ref is None:
                    ref, t_ref = y, warm
                diff = float(jnp.max(jnp.abs(y - ref)))
                lines.append(
                    f"| {name} ({freq:g} Hz, {scene.substeps(freq)} steps/sample) | {b} | {label} | {first:.3f} | "
                    f"{warm:.3f} | {b * n / warm:,.0f} | {t_ref / warm:.2f} | {diff:.1e} |"
                )
                print(lines[-1], flush=True)
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
