"""``gmwm fit``: fit a noise model to one column of a recording and print the Summary tables."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from faces.chain_args import add_chain_arguments, checked_chain
from faces.io import add_input_arguments


def enable_compile_cache() -> None:
    """JAX's persistent compilation cache, so that a second ``gmwm`` call does not compile again
    (``$GMWM_CACHE_DIR``, default ``~/.cache/gmwm/jax``). Every program is kept, however quick its
    compile (minimum compile time 0 s): a one-shot process runs a dozen small eager programs (the
    KF table of ``to_dict``, the checks), each compiled in 10-20 ms and loaded in a few; with
    JAX's default threshold they cost ``gmwm fit`` about 0.2-1 s of every run."""
    import jax

    path = os.environ.get("GMWM_CACHE_DIR") or str(Path.home() / ".cache" / "gmwm" / "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def add_parser(sub) -> None:
    p = sub.add_parser("fit", help="GMWM fit of a noise model to one column of a CSV/text file (or of several, jointly)")
    add_input_arguments(p, many=True)
    p.add_argument("--freq", type=float, required=True, help="sampling frequency in Hz")
    p.add_argument(
        "--model",
        required=True,
        help="e.g. WN+GM+RW (the registered processes: WN, QN, GM, RW, DR, ...; GM may repeat; a bad term lists them all)",
    )
    p.add_argument("--robust", action="store_true", help="robust (Tukey biweight) wavelet variance")
    p.add_argument("--eff", type=float, default=0.6, help="Gaussian efficiency of the robust estimator")
    p.add_argument("--weighting", default="diag", choices=["diag", "full"])
    p.add_argument("--levels", type=int, default=None, help="number of scales J (default floor(log2 N) - 1)")
    p.add_argument("--unit", default="◇", help="the signal's unit in the KF table, e.g. rad/s (default ◇)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON object to FILE (atomically)")
    p.add_argument("--plot", default=None, metavar="PNG", help="empirical WV with CI, the fit and each component")
    p.add_argument(
        "--ci",
        default=None,
        choices=["asymptotic", "bootstrap"],
        help="95%% confidence intervals of every parameter: delta method or parametric bootstrap",
    )
    p.add_argument("--B", type=int, default=None, help="bootstrap replications with --ci bootstrap (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap simulations (default 0)")
    p.add_argument(
        "--method",
        default="gmwm",
        choices=["gmwm", "mle"],
        help="gmwm (default) or mle: Whittle maximum likelihood of the differences, started from GMWM",
    )
    add_chain_arguments(p, "fit")
    p.set_defaults(func=run)


def add_intervals(obj: dict, intervals, extra: dict) -> dict:
    """``estimator.report.add_intervals`` (kept here for callers of the earlier name)."""
    from estimator.report import add_intervals as add

    return add(obj, intervals, extra)


def summary(result, unit: str, d: dict | None = None) -> str:
    """The application's Summary: estimated (discrete) parameters, then the KF table with units
    (with a 95% interval column when ``d``, the JSON object, carries intervals); the rows are
    :mod:`estimator.report`'s."""
    from estimator import report
    from faces.report import table

    d = result.to_dict() if d is None else d
    inf_line = report.inference_text(d)
    return "\n".join(
        [
            report.fit_header(d),
            "",
            "Estimated parameters",
            table(*report.estimated_table(d)),
            "",
            "Kalman-filter parameters",
            table(*report.kf_table(d, unit)),
            "",
            report.gof_text(d),
        ]
        + ([inf_line] if inf_line else [])
        + (
            [f"through the chain: decimation {d['chain']['decimation']}, filter {d['chain'].get('filter', {})}"]
            if "chain" in d
            else []
        )
        + ([f"scales: levels {d['scales'][0]}..{d['scales'][1]}"] if "scales" in d else [])
        + [f"note: {n.replace('◇', unit)}" for n in d.get("notes", [])]
    )


def not_converged_reason(obj: dict, max_steps: int = 64) -> str:
    """Why a fit (its JSON object) is not declared converged, for a line on stderr."""
    steps = obj["num_steps"]
    why = (
        f"Levenberg-Marquardt reached its step limit ({steps} of {max_steps})"
        if steps >= max_steps
        else f"Levenberg-Marquardt stopped after {steps} steps without meeting its tolerance, and a Gauss-Newton "
        "step would still lower the objective by more than 1e-8 of it"
    )
    return (
        f"the {obj['model']} fit did not converge: {why}; its estimates are the best point reached. "
        "Fewer GM terms (or a longer recording) usually converge; compare with `gmwm select`."
    )


def run(args: argparse.Namespace) -> int:
    from faces.io import dumps, read_input_array, write_atomic

    if not args.freq > 0 or args.freq == float("inf"):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz, got {args.freq!r}")
    from faces import oneshot

    if oneshot.plain(args):  # the plain fit: from its stored executable without importing JAX when there is one
        return oneshot.run_plain(args)
    from sim.imu_models import parse_model

    parse_model(args.model)  # a bad model string fails before the file is read
    if args.B is not None and args.ci != "bootstrap":
        raise ValueError(f"--B {args.B} needs --ci bootstrap")
    n_boot = 100 if args.B is None else args.B
    if getattr(args, "method", "gmwm") == "mle" and (args.ci or args.robust or args.plot):
        raise ValueError("--method mle takes none of --ci, --robust, --plot (they apply to the GMWM fit)")
    if args.ci == "bootstrap" and n_boot < 2:
        raise ValueError(f"--B must be an integer >= 2 (bootstrap replications), got {n_boot}")
    n_files = len(args.file) if isinstance(args.file, list) else 1
    boot = "--ci bootstrap" if args.ci == "bootstrap" else None
    chain = checked_chain(args, boot, "--ci asymptotic", n_files)  # checked before the file is read
    if n_files > 1:  # replicates: one model for several recordings
        from faces.replicates_cmd import run_replicates

        return run_replicates(args)
    if isinstance(args.file, list):
        args.file = args.file[0]
    from faces.progress import Stages

    bar = Stages("gmwm fit", 3 + (args.ci is not None))
    bar.step(f"reading {args.file}")
    values = read_input_array(args)
    if chain is not None:
        from faces.checks import check_chain_range

        check_chain_range(chain, values, args.column)

    enable_compile_cache()
    from estimator.report import fit_with_intervals

    if getattr(args, "method", "gmwm") == "mle":
        import jax.numpy as jnp

        from estimator.gmwm import fit

        start = fit(
            jnp.asarray(values),
            args.model,
            args.freq,
            robust=args.robust,
            eff=args.eff,
            weighting=args.weighting,
            levels=args.levels,
        )
        bar.close()
        return _run_mle(args, values, start)
    from faces.programs import fit

    bar.step(f"fitting {args.model} to N = {values.shape[0]} (all {2 ** len(parse_model(args.model)) - 1} sub-models)")
    lag_one_of = None
    if chain is None and args.scales is None and args.ci is None:
        # the plain fit: fit, KF table and lag-one diagnostic from one stored program (no eager JAX work)
        from estimator.report import fit_object
        from faces.programs import fit_report

        options = dict(robust=args.robust, eff=args.eff, weighting=args.weighting, levels=args.levels)
        result, kf, lag_one_of = fit_report(values, args.model, args.freq, **options)
        obj = fit_object(result, str(args.file), args.column, kf=kf)
    elif chain is None and args.scales is None:
        result, obj = fit_with_intervals(
            values,
            args.model,
            args.freq,
            robust=args.robust,
            eff=args.eff,
            weighting=args.weighting,
            levels=args.levels,
            ci=args.ci,
            b=n_boot,
            seed=args.seed,
            file=str(args.file),
            column=args.column,
            progress=bar.step,
            fit=fit,
        )
    else:
        result, obj = _fit_through_chain(args, values, chain)
    from estimator.chain import honest_notes, lag_one

    if lag_one_of is None and len(values) >= 64:
        lag_one_of = lag_one(values)
    obj = honest_notes(obj, args.freq, lag_one_of, len(values))
    bar.step("output")
    text = dumps(obj)
    bar.close()
    if not obj["converged"]:
        print(f"gmwm: warning: {not_converged_reason(obj)}", file=sys.stderr)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        print(summary(result, args.unit, obj))
    if args.plot:
        from faces.plots import plot_fit

        plot_fit(result, args.plot, title=f"{args.file} [{args.column or 0}]: {obj['model']}")
    return 0


def _fit_through_chain(args, values, chain):
    """The fit through a declared signal chain and/or over the levels ``--scales``
    (:func:`estimator.report.fit_through_chain`), with its asymptotic intervals when asked."""
    from estimator.report import fit_through_chain

    return fit_through_chain(
        values,
        args.model,
        args.freq,
        chain=chain,
        scales=args.scales,
        spec=args.chain,
        ci=args.ci,
        robust=args.robust,
        eff=args.eff,
        weighting=args.weighting,
        levels=args.levels,
        file=str(args.file),
        column=args.column,
    )


def _run_mle(args, values, start) -> int:
    """``--method mle``: the Whittle ML fit from the GMWM fit ``start``; the JSON object has the GMWM
    object's keys that apply (its ``components`` alike) and ``"method": "mle"``."""
    import jax.numpy as jnp

    from estimator.layout import layout_of
    from estimator.mle import mle_core
    from faces.io import dumps, write_atomic
    from faces.report import table

    result = mle_core(jnp.asarray(values, jnp.float64), start.u, layout_of(args.model), args.freq)
    obj = result.to_dict() | {"file": str(args.file), "column": args.column}
    text = dumps(obj)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
        return 0
    rows = []
    for c in obj["components"]:
        note = " (at boundary: not supported by the data)" if c["at_boundary"] else ""
        for name, value in c["kf"].items():
            rows.append([c["kind"], name, f"{value:.6e}" + note, c["units"][name].replace("◇", args.unit)])
            note = ""
    print(
        "\n".join(
            [
                f"Whittle ML fit of {obj['model']} at {obj['freq']:g} Hz, N = {obj['n']} (started from GMWM)",
                "",
                "Kalman-filter parameters",
                table(["term", "parameter", "value", "unit"], rows),
                "",
                f"objective {obj['objective']:.6f} per sample; {'converged' if obj['converged'] else 'NOT converged'} "
                f"in {obj['num_steps']} steps",
            ]
        )
    )
    return 0
