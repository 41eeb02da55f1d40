"""``gmwm wv``: the empirical wavelet variance of a recorded column, as a table, JSON or plot."""

from __future__ import annotations

import argparse

from faces.io import add_input_arguments


def add_parser(sub) -> None:
    p = sub.add_parser("wv", help="Haar wavelet variance of one column of a CSV/text file")
    add_input_arguments(p)
    p.add_argument("--freq", type=float, default=None, help="sampling frequency in Hz (scales in seconds)")
    p.add_argument("--robust", action="store_true", help="Tukey-biweight robust estimator")
    p.add_argument("--eff", type=float, default=0.6, help="Gaussian efficiency of the robust estimator")
    p.add_argument("--levels", type=int, default=None, help="number of scales J (default floor(log2 N) - 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", default=None, metavar="PNG", help="write a log-log plot with the CI band")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from faces.io import dumps, read_input_array

    if args.freq is not None and not args.freq > 0:
        raise ValueError(f"--freq must be > 0 Hz, got {args.freq!r}")
    values = read_input_array(args)  # float64 numpy: one copy into JAX, no Python list

    import jax.numpy as jnp

    from estimator import wavelet_variance

    wv = wavelet_variance(jnp.asarray(values), robust=args.robust, eff=args.eff, levels=args.levels)
    rows = []
    for tau, nu2, lo, hi, m in zip(wv.scales, wv.nu2, wv.ci_low, wv.ci_high, wv.n_coef, strict=True):
        row = {"tau": int(tau), "nu2": float(nu2), "ci_low": float(lo), "ci_high": float(hi), "n_coef": int(m)}
        if args.freq:
            row["tau_s"] = float(tau) / args.freq
        rows.append(row)
    if args.json:
        print(
            dumps(
                {
                    "file": str(args.file),
                    "column": args.column,
                    "n": wv.n,
                    "robust": wv.robust,
                    "eff": wv.eff,
                    "freq": args.freq,
                    "levels": rows,
                }
            )
        )
    else:
        from faces.report import table

        heads = ["tau"] + (["tau [s]"] if args.freq else []) + ["nu2", "95% CI low", "95% CI high", "M_j"]
        body = [
            [str(r["tau"])]
            + ([f"{r['tau_s']:.6g}"] if args.freq else [])
            + [f"{r['nu2']:.6e}", f"{r['ci_low']:.6e}", f"{r['ci_high']:.6e}", str(r["n_coef"])]
            for r in rows
        ]
        kind = f"robust (eff {wv.eff:.2f})" if wv.robust else "classic"
        print(f"Haar wavelet variance, {kind}, N = {wv.n}, J = {wv.levels}")
        print(table(heads, body))
    if args.plot:
        from faces.plots import plot_wv

        plot_wv(wv, args.plot, freq=args.freq, title=f"{args.file} [{args.column or 0}]")
    return 0
