"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import platform
import time

import jax


def cold_and_warm(fn, repeat: int = 5) -> tuple[float, float, object]:
    """``(cold, warm, out)``: the wall time (s) of the first call of ``fn`` (compilation included),
    the best of the ``repeat`` calls after it, and the last call's result; each call waited for with
    ``jax.block_until_ready`` so asynchronous dispatch is not mistimed."""
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    cold = time.perf_counter() - t
    warm = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        warm = min(warm, time.perf_counter() - t)
    return cold, warm, out


def best_warm_time(fn, repeat: int = 5) -> float:
    """Best wall time (s) of ``repeat`` calls of ``fn`` after one warm-up (compile) call
    (:func:`cold_and_warm`'s ``warm``)."""
    return cold_and_warm(fn, repeat)[1]


def machine() -> str:
    """``"<cpu arch>, <platform> (<device kind>), JAX <version>"``: the machine line of a benchmark report."""
    dev = jax.devices()[0]
    return f"{platform.machine()}, {dev.platform} ({dev.device_kind}), JAX {jax.__version__}"
