"""Benchmark of the signal chain (issue 15): what a chain costs in simulation and in a fit.

    python -m validation.bench_chain [--hours 3] [--n-fit 1000000] [--repeat 3]

1. Simulation: the six channels of ``--hours`` at 100 Hz with the ``adis16405`` grade's chain
   (noise drawn at 800 Hz, Bartlett filter, decimation 8, rounding, saturation) against the same
   grade without its chain (noise drawn at 100 Hz, today's path). Both compiled once first; the
   best of ``--repeat`` runs is kept.
2. Fit: WN+GM+RW on ``--n-fit`` samples of filtered white noise + random walk, today's fit against
   the chain-aware one (``fit(..., chain=...)``), compile time apart.

Prints the times and their ratios (the target of issue 15: at most 2x for both). Times taken on a
shared machine are upper bounds: rerun on an idle one.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp

from estimator.gmwm import fit
from sim.chain import apply_chain, draw_chain, internal_samples
from sim.imu_models import NoiseModel
from sim.imu_spec import load_spec
from sim.noise import draw_noise


def _best(fn, repeat: int) -> float:
    jax.block_until_ready(fn())  # compile
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0)
    ap.add_argument("--n-fit", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    spec = load_spec("adis16405")
    plain = dataclasses.replace(spec, channels=tuple(dataclasses.replace(c, chain=None) for c in spec.channels))
    freq, n = 100.0, int(args.hours * 3600 * 100)
    key = jax.random.key(0)
    signal = jnp.zeros((1, 6))
    t_plain = _best(lambda: draw_noise(plain, freq, n, key, signal=signal), args.repeat)
    t_chain = _best(lambda: draw_chain(spec, freq, n, key, signal=signal)[0], args.repeat)
    print(f"simulation, 6 channels x {n} samples at 100 Hz ({args.hours:g} h):")
    print(f"  without chain (noise at 100 Hz)          {t_plain:8.3f} s")
    print(f"  with chain (noise at 800 Hz, filter, ...) {t_chain:8.3f} s   ratio {t_chain / t_plain:.2f}x (target <= 2x)")

    chain = spec.channel("gyro_x").chain
    d = chain.decimation(freq)
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-6}], chain.internal_freq)
    x = model.simulate(jax.random.key(1), internal_samples(chain, args.n_fit, d))
    y = apply_chain(chain, x, args.n_fit, d)[0]
    t_fit = _best(lambda: fit(y, "WN+GM+RW", freq).objective, args.repeat)
    t_aware = _best(lambda: fit(y, "WN+GM+RW", freq, chain=chain).objective, args.repeat)
    print(f"fit of WN+GM+RW, N = {args.n_fit}:")
    print(f"  today's fit        {t_fit:8.3f} s")
    print(f"  chain-aware fit    {t_aware:8.3f} s   ratio {t_aware / t_fit:.2f}x (target <= 2x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
