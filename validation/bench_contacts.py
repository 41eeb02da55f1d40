"""Benchmark: the stepped path on a contact-rich robot against ``mujoco.rollout`` on the same model.

The model is the test quadruped (``tests/sim/models/quadruped.xml``: a trunk with an inline mesh,
12 torque motors, four feet on a floor, contacts and joint limits on), with an IMU attached at its
bare ``imu`` site. Three ways to get the same physics:

1. ``hold``: :func:`sim.control.controlled_signals` (motors as PD servos in the model, inputs
   precomputed with a Gauss-Markov perturbation, chunked ``mujoco.rollout``, sample extraction).
2. ``mujoco.rollout`` alone over the same steps, same model and inputs, in one call with its
   outputs allocated beforehand (the floor: what the physics costs).
3. A plain Python loop of ``mj_step`` (what a user would otherwise write).

Then the closed-loop ``hover`` on the test quadrotor (a Python controller at its default 100 Hz, the
physics steps between updates in C; and at every physics step) against ``mj_step`` alone with the
keyframe's inputs. Target (issue 19): the stepped path within
1.5x of bare rollout.

    python -m validation.bench_contacts [--seconds 60] [--freq 100] [--out results/bench_contacts.md]
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import jax
import mujoco

from sim import control as C
from sim.backends import hold
from sim.scene import load_scene
from sim.signals import start_state
from validation.files import emit

MODELS = Path(__file__).resolve().parents[1] / "tests" / "sim" / "models"


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--freq", type=float, default=100.0)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    key = jax.random.key(0)
    freq, n = args.freq, round(args.seconds * args.freq)

    s = load_scene(MODELS / "quadruped.xml", imu_sites=["imu"], keyframe="home")
    k = s.substeps(freq)
    steps = n * k
    ctl = C.Control(kind="hold", perturb=0.02)
    C.controlled_signals(s, freq, min(n, 100), ctl, key)  # warm (jax draws)
    t_ours = _best(lambda: C.controlled_signals(s, freq, n, ctl, key), args.repeat)

    model, u0, _ = C.servo_model(s, ctl.kp, ctl.kd)
    bare, u = hold.bare_batch(s, freq, n, jax.random.fold_in(key, 0)[None], ctl)
    t_bare = _best(bare, args.repeat)

    def loop():
        dd = start_state(s)
        for i in range(steps):
            dd.ctrl[:] = u[0, i]
            mujoco.mj_step(model, dd)

    t_loop = _best(loop, 1)
    ncon = _contacts(model, s, u0)

    q = load_scene(MODELS / "quadrotor.xml", keyframe="hover")
    kq = q.substeps(freq)
    hov = C.Control(kind="hover")
    every = C.Control(kind="hover", rate=1.0 / q.timestep)  # the controller at every physics step
    C.controlled_signals(q, freq, n, hov, key)  # warm: the set point's draws compile once per length
    t_hover = _best(lambda: C.controlled_signals(q, freq, n, hov, key), args.repeat)
    t_every = _best(lambda: C.controlled_signals(q, freq, n, every, key), 1)

    def hover_bare():
        dd = start_state(q)
        for _ in range(n * kq):
            mujoco.mj_step(q.model, dd)

    t_hover_bare = _best(hover_bare, 1)

    rows = [
        ("quadruped hold: controlled_signals (chunked rollout)", steps, t_ours),
        ("quadruped: mujoco.rollout alone, same model and inputs", steps, t_bare),
        ("quadruped: Python loop of mj_step", steps, t_loop),
        (f"quadrotor hover: controller at {C.HOVER_RATE:g} Hz (default), C steps between updates", n * kq, t_hover),
        ("quadrotor hover: controller at every physics step (Python call per step)", n * kq, t_every),
        ("quadrotor: mj_step loop alone, keyframe inputs", n * kq, t_hover_bare),
    ]
    lines = [
        f"# Stepped physics with contacts: {args.seconds:g} s at {freq:g} Hz",
        "",
        f"Machine: {platform.processor() or platform.machine()}, MuJoCo {mujoco.__version__}, "
        f"best of {args.repeat} (loops: one run). Quadruped: {model.nu} actuators, {model.ngeom} geoms "
        f"(one mesh), timestep {s.timestep:g} s ({k} steps per sample), about {ncon} contacts standing.",
        "",
        "| what | physics steps | time [s] | steps/s |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {w} | {m:,} | {t:.3f} | {m / t:,.0f} |" for w, m, t in rows]
    lines += [
        "",
        f"Ratio hold / bare rollout: {t_ours / t_bare:.2f} (target <= 1.5); Python mj_step loop / bare rollout: "
        f"{t_loop / t_bare:.2f}; hover at {C.HOVER_RATE:g} Hz / mj_step alone: {t_hover / t_hover_bare:.2f} "
        f"(at every step: {t_every / t_hover_bare:.2f}).",
        "",
        "GPU path for batches of held worlds: `python -m validation.bench_hold_batch` (MJX beside the C engine).",
    ]
    return emit("\n".join(lines) + "\n", args.out)


def _contacts(model, scene, u0) -> int:
    d = start_state(scene)
    d.ctrl[:] = u0
    for _ in range(500):
        mujoco.mj_step(model, d)
    return int(d.ncon)


if __name__ == "__main__":
    main()
