"""Benchmark: the study harness's replications per second over 1, 2, 4, 8... devices, and over one
process per device through ``jax.distributed``, with the estimates compared across device counts.

    python -m validation.bench_multi_gpu [--devices 1,2,4,8] [--processes 2,4,8] [--per-device 256]
                                         [--rounds 2] [--n 262144] [--out results/bench_multi_gpu.md]

What is timed is :func:`validation.study.run_frequency`, the inner loop of ``gmwm validate STUDY --shard``
(simulate + wavelet variance + GMWM fit + asymptotic intervals of each replication, WN+GM+RW: the shipped
``quick`` study's truth at 100 Hz, here at ``--n`` samples), on a mesh of the first ``k`` devices. Weak
scaling: each device gets ``--per-device`` replications per batch, so ``k`` devices run batches of
``k x per-device`` rows; the throughput is measured on a second, identical call (the first compiles), and the
efficiency is ``rate(k) / (k rate(1))``. Replication ``r`` always draws from ``fold_in(root, r)``, so the
first ``per-device x rounds`` replications are the same in every configuration: their estimates are compared
with the one-device run (the largest relative difference is reported; the harness promises agreement to the
solver's tolerance).

Multi-process rows start ``P`` copies of this module (``--worker``), one device each (``CUDA_VISIBLE_DEVICES``
on a GPU host, one host device each on the CPU), joined by ``jax.distributed`` on a local port, exactly as
``gmwm validate STUDY --coordinator HOST:PORT --num-processes P --process-id I`` does. Rows that need more
devices than the host has are skipped and listed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time


def _study(n: int, replications: int):
    from validation.study import load_study

    return dataclasses.replace(load_study("quick"), samples=n, replications=replications, freqs=(100.0,))


def _measure(n: int, per_device: int, rounds: int, mesh) -> dict:
    """Compile once, then time one identical run; return the timings and the estimates."""
    import jax

    from validation.study import run_frequency

    k = 1 if mesh is None else mesh.size
    batch = per_device * k
    study = _study(n, batch * rounds)
    t = time.perf_counter()
    run_frequency(study, 100.0, mesh=mesh, batch_elements=batch * n)
    t_first = time.perf_counter() - t
    t = time.perf_counter()
    res = run_frequency(study, 100.0, mesh=mesh, batch_elements=batch * n)
    t_warm = time.perf_counter() - t
    dev = jax.devices()[0]
    return {
        "devices": k,
        "processes": jax.process_count(),
        "batch": batch,
        "replications": study.replications,
        "first_s": t_first,
        "warm_s": t_warm,
        "rate": study.replications / t_warm,
        "converged": sum(res.converged) / len(res.converged),
        "estimates": [row[: per_device * rounds] for row in res.estimates],
        "kind": dev.device_kind,
        "platform": dev.platform,
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(args) -> None:
    from validation.distributed import initialize

    initialize(args.coordinator, args.num_processes, args.process_id)
    from validation.distributed import replication_mesh

    row = _measure(args.n, args.per_device, args.rounds, replication_mesh())
    if args.process_id == 0:
        with open(args.result, "w") as fh:
            json.dump(row, fh)


def _multi_process(p: int, args, platform_name: str) -> dict:
    """Start ``p`` workers, one device each, and return process 0's row."""
    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        result = os.path.join(tmp, "row.json")
        procs = []
        for i in range(p):
            env = dict(os.environ)
            env.pop("XLA_FLAGS", None)
            if platform_name == "gpu":
                env["CUDA_VISIBLE_DEVICES"] = str(i)
            else:
                env["JAX_PLATFORMS"] = "cpu"
            cmd = [
                sys.executable,
                "-m",
                "validation.bench_multi_gpu",
                "--worker",
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                str(p),
                "--process-id",
                str(i),
                "--n",
                str(args.n),
                "--per-device",
                str(args.per_device),
                "--rounds",
                str(args.rounds),
                "--result",
                result,
            ]
            procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        outs = [q.communicate(timeout=args.timeout)[0] for q in procs]
        for q, out in zip(procs, outs, strict=True):
            if q.returncode != 0:
                raise RuntimeError(f"worker exited {q.returncode}:\n{out[-3000:]}")
        with open(result) as fh:
            return json.load(fh)


def _max_rel(a: list[list[float]], b: list[list[float]]) -> float:
    worst = 0.0
    for ra, rb in zip(a, b, strict=True):
        for x, y in zip(ra, rb, strict=True):
            worst = max(worst, abs(x - y) / max(abs(y), 1e-300))
    return worst


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--devices", default="1,2,4,8", help="device counts for --shard in one process")
    p.add_argument("--processes", default="2,4,8", help="process counts, one device each (empty: none)")
    p.add_argument("--per-device", type=int, default=256, help="replications per device per batch")
    p.add_argument("--rounds", type=int, default=2, help="batches per timed run")
    p.add_argument("--n", type=int, default=1 << 18, help="samples per replication")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds allowed to a multi-process row")
    p.add_argument("--out", default=None)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--coordinator", help=argparse.SUPPRESS)
    p.add_argument("--num-processes", type=int, help=argparse.SUPPRESS)
    p.add_argument("--process-id", type=int, help=argparse.SUPPRESS)
    p.add_argument("--result", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        _worker(args)
        return ""

    import jax
    from jax.sharding import Mesh

    from validation.files import emit

    available = jax.device_count()
    plat = jax.devices()[0].platform
    kind = jax.devices()[0].device_kind
    counts = [int(c) for c in args.devices.split(",") if c]
    procs = [int(c) for c in args.processes.split(",") if c]
    rows, skipped = [], []
    for k in counts:
        if k > available:
            skipped.append(f"--shard over {k} devices ({available} available)")
            continue
        mesh = None if k == 1 else Mesh(jax.devices()[:k], ("rep",))
        rows.append(("shard", _measure(args.n, args.per_device, args.rounds, mesh)))
        print(f"shard k={k}: {rows[-1][1]['rate']:.1f} rep/s", flush=True)
    for q in procs:
        if q > available:
            skipped.append(f"{q} processes x 1 device ({available} devices available)")
            continue
        rows.append(("processes", _multi_process(q, args, plat)))
        print(f"processes p={q}: {rows[-1][1]['rate']:.1f} rep/s", flush=True)
    base = next((r for m, r in rows if r["devices"] == 1 and r["processes"] == 1), None)
    lines = [
        f"# Sharded Monte Carlo: replications per second over devices and processes ({kind}, {plat})",
        "",
        f"`python -m validation.bench_multi_gpu {' '.join(argv or sys.argv[1:])}`: the harness's `run_frequency` "
        f"(simulate + WV + GMWM fit + asymptotic intervals), WN+GM+RW of the shipped `quick` study at 100 Hz, "
        f"N = {args.n:,}; {args.per_device} replications per device per batch, {args.rounds} batches per timed run "
        "(weak scaling); the warm run is timed after an identical compiling run.",
        "",
        f"Host: {platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, load average "
        f"{os.getloadavg()[0]:.1f} at the end; JAX {jax.__version__}; {available} x {kind} ({plat}) visible; float64.",
        "",
        "| mode | devices | processes | batch | replications | first run [s] | warm run [s] | replications/s "
        "| efficiency vs 1 device | max rel. diff of estimates vs 1 device | converged |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for mode, r in rows:
        eff = "" if base is None else f"{r['rate'] / (r['devices'] * base['rate']):.0%}"
        diff = "" if base is None else f"{_max_rel(r['estimates'], base['estimates']):.1e}"
        lines.append(
            f"| {mode} | {r['devices']} | {r['processes']} | {r['batch']} | {r['replications']} | {r['first_s']:.2f} "
            f"| {r['warm_s']:.3f} | {r['rate']:.1f} | {eff} | {diff} | {r['converged']:.0%} |"
        )
    if skipped:
        lines += ["", "Not run on this host: " + "; ".join(skipped) + "."]
    return emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
