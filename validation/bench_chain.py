"""Benchmark of the signal chain (issue 15): what a chain costs in simulation and in a fit.

    python -m validation.bench_chain [--hours 3] [--n-fit 1000000] [--repeat 3] [--skip-cli] [--skip-fit]
                                     [--out results/bench_chain.md]

1. Simulation through the API: the six channels of ``--hours`` at 100 Hz with the ``adis16405``
   grade's chain (800 Hz internal rate, 7-tap Bartlett filter, decimation 8, rounding, saturation),
   against the same grade without its chain (today's path, noise at 100 Hz). The first call
   (compile + run) and the best of ``--repeat`` warm calls are timed apart; the chain is drawn by
   ``sim.chain.draw_chain`` (block by block from its exact law, :mod:`sim.chain_draw`), and the
   sample-by-sample path at 800 Hz (``sim.chain.draw_channel_literal``, what the tree did before)
   is timed too, for the ratio of old to new.
2. The whole ``gmwm simulate --imu adis16405 --duration H`` command (a fresh process: import,
   compile, physics of the static bench, noise, files) against the same command with the grade's
   chain removed (a spec file written to a temporary folder).
3. Fit: WN+GM+RW on ``--n-fit`` samples of white noise + random walk drawn through the chain,
   today's fit against the chain-aware one (``fit(..., chain=...)``); compile (first call minus a
   warm one) and warm time apart.

Prints the times and the ratios (the targets of issue 15: at most 2x for simulation and fit).
Times taken on a shared machine are upper bounds: rerun on an idle one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from estimator.gmwm import fit
from sim.chain import apply_chain, draw_chain, draw_channel_literal, internal_samples
from sim.imu_models import NoiseModel
from sim.imu_spec import CHANNELS, load_spec
from sim.noise import draw_noise


def _first_and_best(fn, repeat: int) -> tuple[float, float]:
    t = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return first, min(times)


def _literal(spec, freq, n, key):
    """The six channels sample by sample at the internal rate (the tree's path before the block draw)."""
    base = jax.random.fold_in(key, 0)
    rows = []
    for c, name in enumerate(CHANNELS):
        ch = spec.channel(name)
        d = ch.chain.decimation(freq)
        rows.append(_literal_jit(ch.noise_model(ch.chain.internal_freq), ch.chain, jax.random.fold_in(base, c), n, d)[0])
    return jnp.stack(rows)


_literal_jit = jax.jit(draw_channel_literal, static_argnums=(1, 3, 4))


def _cli(args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "faces.cli", "simulate", *args], check=True, env=env, capture_output=True)
    return time.perf_counter() - t


def bench_cli(hours: float, repeat: int) -> tuple[float, float]:
    """Best wall time of ``gmwm simulate`` with the grade's chain and without it."""
    lib = Path(__file__).resolve().parent.parent / "sim" / "library" / "adis16405.json"
    raw = json.loads(lib.read_text())
    for group in ("gyro", "accel"):
        raw[group].pop("chain", None)
    with tempfile.TemporaryDirectory() as tmp:
        plain_spec = Path(tmp) / "adis16405_plain.json"
        plain_spec.write_text(json.dumps(raw))
        common = ["--duration", f"{hours * 3600:g}", "--format", "npz", "--force"]
        t_plain, t_chain = [], []
        for _ in range(repeat):
            t_plain.append(_cli(["--imu", str(plain_spec), "--out", f"{tmp}/p", *common]))
            t_chain.append(_cli(["--imu", "adis16405", "--out", f"{tmp}/c", *common]))
    return min(t_plain), min(t_chain)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--n-fit", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--skip-fit", action="store_true")
    ap.add_argument("--skip-literal", action="store_true", help="do not time the old sample-by-sample path")
    ap.add_argument("--out", help="also write the figures to this Markdown file")
    args = ap.parse_args(argv)
    lines = [f"machine: {os.cpu_count()} CPU cores, JAX {jax.__version__} on {jax.devices()[0].platform}"]

    def say(text=""):
        print(text, flush=True)
        lines.append(text)

    spec = load_spec("adis16405")
    plain = dataclasses.replace(spec, channels=tuple(dataclasses.replace(c, chain=None) for c in spec.channels))
    freq, n = 100.0, int(args.hours * 3600 * 100)
    key = jax.random.key(0)
    signal = jnp.zeros((1, 6))
    p1, pw = _first_and_best(lambda: draw_noise(plain, freq, n, key, signal=signal), args.repeat)
    c1, cw = _first_and_best(lambda: draw_chain(spec, freq, n, key, signal=signal)[0], args.repeat)
    say(f"simulation API, 6 channels x {n} samples at 100 Hz ({args.hours:g} h), first call (compile + run) / warm:")
    say(f"  without chain (noise at 100 Hz)            {p1:8.3f} s / {pw:8.3f} s")
    say(f"  with chain (800 Hz law, block draw)        {c1:8.3f} s / {cw:8.3f} s")
    say(f"  ratio with / without: first call {c1 / p1:.2f}x, warm {cw / pw:.2f}x (target <= 2x)")
    if not args.skip_literal:
        l1, lw = _first_and_best(lambda: _literal(spec, freq, n, key), max(1, args.repeat - 2))
        say(
            f"  old path, sample by sample at 800 Hz       {l1:8.3f} s / {lw:8.3f} s   ({lw / cw:.1f}x the block draw, warm)"
        )
    if not args.skip_cli:
        t_plain, t_chain = bench_cli(args.hours, max(1, args.repeat - 1))
        say(f"gmwm simulate --imu adis16405 --duration {args.hours * 3600:g} (whole command, fresh process):")
        say(f"  without chain {t_plain:8.3f} s, with chain {t_chain:8.3f} s   ratio {t_chain / t_plain:.2f}x (target <= 2x)")

    if not args.skip_fit:
        chain = spec.channel("gyro_x").chain
        d = chain.decimation(freq)
        model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-6}], chain.internal_freq)
        x = model.simulate(jax.random.key(1), internal_samples(chain, args.n_fit, d))
        y = apply_chain(chain, x, args.n_fit, d)[0]
        f1, fw = _first_and_best(lambda: fit(y, "WN+GM+RW", freq).objective, args.repeat)
        a1, aw = _first_and_best(lambda: fit(y, "WN+GM+RW", freq, chain=chain).objective, args.repeat)
        say(f"fit of WN+GM+RW, N = {args.n_fit}: compile (first call - warm) / warm:")
        say(f"  today's fit        {f1 - fw:8.3f} s / {fw:8.3f} s")
        say(f"  chain-aware fit    {a1 - aw:8.3f} s / {aw:8.3f} s")
        say(
            f"  ratio chain-aware / today's: compile {(a1 - aw) / (f1 - fw):.2f}x, warm {aw / fw:.2f}x, "
            f"first call {a1 / f1:.2f}x (target <= 2x)"
        )
    if args.out:
        Path(args.out).write_text("```\n" + "\n".join(lines) + "\n```\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
