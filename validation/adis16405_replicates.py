"""The three ADIS16405 runs (``../shared/data/adis16405``, 100 Hz, 1e6 samples each) fitted jointly,
channel by channel, with the replicate agreement diagnostics (:mod:`estimator.replicates`).

    python -m validation.adis16405_replicates [--data DIR] [--model WN+QN+GM+RW] [--channels gyro_x,...]
                                              [--out results/adis16405_replicates.md]

The recordings are read with the standard library (gzip + csv): the data stay outside the repository.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import time
from array import array
from pathlib import Path

import jax.numpy as jnp

from estimator.replicates import fit_replicates
from validation.files import emit

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "adis16405"
CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
UNITS = {"gyro": "deg/s", "accel": "g"}


def read_columns(path: Path) -> dict[str, array]:
    """Every column of one run, as compact float64 arrays (``array("d")``, 8 bytes a sample)."""
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        rows = csv.reader(fh)
        names = [c.strip() for c in next(rows)]
        cols = [array("d") for _ in names]
        for row in rows:
            for c, v in zip(cols, row, strict=True):
                c.append(float(v))
    return dict(zip(names, cols, strict=True))


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=str(DATA))
    p.add_argument("--model", default="WN+QN+GM+RW")
    p.add_argument("--channels", default=",".join(CHANNELS))
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    files = [Path(args.data) / f"adis16405_run{i}.csv.gz" for i in (1, 2, 3)]
    runs = [read_columns(f) for f in files]
    lines = [
        "# ADIS16405: runs 1-3 fitted jointly",
        "",
        f"`python -m validation.adis16405_replicates --model {args.model}`: {args.model} fitted jointly to the three "
        "static runs (100 Hz, 1e6 samples each; default J = 18 scales per run, diag weighting within a run, "
        "block-diagonal across runs), channel by channel. Per run: Q_r (its share of the agreement statistic, on the "
        "scales with eta_j >= 8: all but the 3 largest), h_r (its "
        "effective dof under the Gaussian linearisation), p_r, and the three scales with the largest standardised "
        "residual z (tau in s). Times on a shared CPU (upper bounds).",
        "",
    ]
    for ch in args.channels.split(","):
        t = time.perf_counter()
        res = fit_replicates(
            [jnp.asarray(memoryview(r[ch])) for r in runs], args.model, 100.0, names=[f.name for f in files]
        )
        d = res.to_dict([f.name for f in files])
        elapsed = time.perf_counter() - t
        unit = UNITS[ch.split("_")[0]]
        lines += [f"## {ch} ({unit})", ""]
        lines += [
            f"Joint objective {d['objective']:.1f} on {d['dof']} dof, goodness of fit p-value {d['p_value']:.3g}; "
            f"agreement statistic Q_S = {d['agreement']['objective']:.1f} (h = {d['agreement']['effective_dof']:.1f}), "
            f"joint agreement p-value {d['joint_p_value']:.3g}; "
            f"{'converged' if d['converged'] else 'NOT converged'}; {elapsed:.0f} s.",
            "",
            "| term | KF parameter | joint value | at boundary |",
            "|---|---|---:|---|",
        ]
        for c in d["components"]:
            for k, v in c["kf"].items():
                lines.append(f"| {c['kind']} | {k} [{c['units'][k].replace('◇', unit)}] | {v:.4e} | {c['at_boundary']} |")
        lines += ["", "| run | N | Q_r | h_r | p_r | worst scales: tau [s] (z) |", "|---|---:|---:|---:|---:|---|"]
        for r in d["replicates"]:
            worst = ", ".join(f"{w['tau']:.3g} ({w['z']:+.1f})" for w in r["worst_scales"])
            pv = "n/a" if r["p_value"] is None else f"{r['p_value']:.3g}"
            lines.append(f"| {r['file']} | {r['n']} | {r['objective']:.1f} | {r['effective_dof']:.1f} | {pv} | {worst} |")
        lines.append("")
        print("\n".join(lines[-12:]), flush=True)
    return emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
