"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import platform
import time

import jax


def best_warm_time(fn, repeat: int = 5) -> float:
    """Best wall time (s) of ``repeat`` calls of ``fn`` after one warm-up (compile) call, each
    waited for with ``jax.block_until_ready`` so asynchronous dispatch is not mistimed."""
    jax.block_until_ready(fn())
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t)
    return best


def machine() -> str:
    """``"<cpu arch>, <platform> (<device kind>), JAX <version>"``: the machine line of a benchmark report."""
    dev = jax.devices()[0]
    return f"{platform.machine()}, {dev.platform} ({dev.device_kind}), JAX {jax.__version__}"
