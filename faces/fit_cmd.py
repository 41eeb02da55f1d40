"""``gmwm fit``: fit a noise model to one column of a recording and print the Summary tables."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from faces.io import add_input_arguments


def enable_compile_cache() -> None:
    """JAX's persistent compilation cache, so that a second ``gmwm`` call does not compile again
    (``$GMWM_CACHE_DIR``, default ``~/.cache/gmwm/jax``)."""
    import jax

    path = os.environ.get("GMWM_CACHE_DIR") or str(Path.home() / ".cache" / "gmwm" / "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def add_parser(sub) -> None:
    p = sub.add_parser("fit", help="GMWM fit of a noise model to one column of a CSV/text file")
    add_input_arguments(p)
    p.add_argument("--freq", type=float, required=True, help="sampling frequency in Hz")
    p.add_argument("--model", required=True, help="e.g. WN+GM+RW (terms WN, QN, GM, RW, DR; GM may repeat)")
    p.add_argument("--robust", action="store_true", help="robust (Tukey biweight) wavelet variance")
    p.add_argument("--eff", type=float, default=0.6, help="Gaussian efficiency of the robust estimator")
    p.add_argument("--weighting", default="diag", choices=["diag", "full"])
    p.add_argument("--levels", type=int, default=None, help="number of scales J (default floor(log2 N) - 1)")
    p.add_argument("--unit", default="◇", help="the signal's unit in the KF table, e.g. rad/s (default ◇)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON object to FILE (atomically)")
    p.add_argument("--plot", default=None, metavar="PNG", help="empirical WV with CI, the fit and each component")
    p.set_defaults(func=run)


def summary(result, unit: str) -> str:
    """The application's Summary: estimated (discrete) parameters, then the KF table with units."""
    from faces.report import table

    d = result.to_dict()
    est_rows, kf_rows = [], []
    for c in d["components"]:
        note = " (at boundary: not supported by the data)" if c["at_boundary"] else ""
        for name, value in c["estimated"].items():
            est_rows.append([c["kind"], name, f"{value:.6e}" + note])
            note = ""
        for name, value in c["kf"].items():
            kf_rows.append([c["kind"], name, f"{value:.6e}", c["units"][name].replace("◇", unit)])
    pv = "n/a" if d["p_value"] is None else format(d["p_value"], ".4g")
    gof = (
        f"objective {d['objective']:.4f} on {d['dof']} degrees of freedom (J = {d['levels']}, "
        f"{d['weighting']} weighting), goodness-of-fit p-value {pv}; "
        f"{'converged' if d['converged'] else 'NOT converged'} in {d['num_steps']} steps"
    )
    return "\n".join(
        [
            f"GMWM fit of {d['model']} at {d['freq']:g} Hz, N = {d['n']}, {'robust' if d['robust'] else 'classic'} WV",
            "",
            "Estimated parameters",
            table(["term", "parameter", "value"], est_rows),
            "",
            "Kalman-filter parameters",
            table(["term", "parameter", "value", "unit"], kf_rows),
            "",
            gof,
        ]
    )


def run(args: argparse.Namespace) -> int:
    from faces.io import dumps, read_input, write_atomic

    if not args.freq > 0 or args.freq == float("inf"):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz, got {args.freq!r}")
    from sim.imu_models import parse_model

    parse_model(args.model)  # a bad model string fails before the file is read
    values = read_input(args)

    enable_compile_cache()
    import jax.numpy as jnp

    from estimator.gmwm import fit

    result = fit(
        jnp.asarray(values),
        args.model,
        args.freq,
        robust=args.robust,
        eff=args.eff,
        weighting=args.weighting,
        levels=args.levels,
    )
    obj = result.to_dict() | {"file": str(args.file), "column": args.column}
    text = dumps(obj)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        print(summary(result, args.unit))
    if args.plot:
        from faces.plots import plot_fit

        plot_fit(result, args.plot, title=f"{args.file} [{args.column or 0}]: {obj['model']}")
    return 0
