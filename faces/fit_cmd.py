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
    p.add_argument("--ci", default=None, choices=["asymptotic", "bootstrap"],
                   help="95%% confidence intervals of every parameter: delta method or parametric bootstrap")
    p.add_argument("--B", type=int, default=None, help="bootstrap replications with --ci bootstrap (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap simulations (default 0)")
    p.add_argument("--chain", default=None, metavar="SPEC",
                   help="fit through the signal chain of the --column channel, from an IMU spec file, a library "
                        "grade or a dataset's truth.json (its filter and decimation; see sim/chain.py)")
    p.add_argument("--scales", default=None, metavar="JMIN:JMAX",
                   help="fit the levels JMIN..JMAX only (e.g. 3:18: drop the scales an output filter shapes)")
    p.set_defaults(func=run)


def add_intervals(obj: dict, intervals, extra: dict) -> dict:
    """Put ``"ci"`` (KF parameters) and ``"estimated_ci"`` beside each component's ``kf`` and
    ``estimated`` in the JSON object (``[lo, hi]``, or null for a component at its boundary)."""
    for comp, row in zip(obj["components"], intervals.table(), strict=True):
        comp["ci"] = {k: None if v is None else list(v) for k, v in row["kf"].items()}
        comp["estimated_ci"] = {k: None if v is None else list(v) for k, v in row["estimated"].items()}
    obj["inference"] = {"method": intervals.method, "level": intervals.level} | extra
    return obj


def _ci_text(ci) -> str:
    if ci is None:
        return "n/a (at boundary)"
    return f"[{ci[0]:.4e}, " + ("inf)" if ci[1] is None else f"{ci[1]:.4e}]")


def summary(result, unit: str, d: dict | None = None) -> str:
    """The application's Summary: estimated (discrete) parameters, then the KF table with units
    (with a 95% interval column when ``d``, the JSON object, carries intervals)."""
    from faces.report import table

    d = result.to_dict() if d is None else d
    has_ci = "inference" in d
    est_rows, kf_rows = [], []
    for c in d["components"]:
        note = " (at boundary: not supported by the data)" if c["at_boundary"] else ""
        for name, value in c["estimated"].items():
            ci = [_ci_text(c["estimated_ci"][name])] if has_ci else []
            est_rows.append([c["kind"], name, f"{value:.6e}" + note] + ci)
            note = ""
        for name, value in c["kf"].items():
            kf_rows.append([c["kind"], name, f"{value:.6e}"] + ([_ci_text(c["ci"][name])] if has_ci else [])
                           + [c["units"][name].replace("◇", unit)])
    pv = "n/a" if d["p_value"] is None else format(d["p_value"], ".4g")
    gof = (
        f"objective {d['objective']:.4f} on {d['dof']} degrees of freedom (J = {d['levels']}, "
        f"{d['weighting']} weighting), goodness-of-fit p-value {pv}; "
        f"{'converged' if d['converged'] else 'NOT converged'} in {d['num_steps']} steps"
    )
    ci_head, inf_line = "", ""
    if has_ci:
        inf = d["inference"]
        ci_head = f"{inf['level']:.0%} CI ({inf['method']})"
        if "B" in inf:
            inf_line = (f"parametric bootstrap: B = {inf['B']} replications ({inf['converged']:.0%} converged), "
                        f"bootstrap goodness-of-fit p-value {inf['bootstrap_p_value']:.4g}")
        else:
            inf_line = "intervals by the delta method from the GMWM sandwich covariance, on the log scale"
    return "\n".join(
        [
            f"GMWM fit of {d['model']} at {d['freq']:g} Hz, N = {d['n']}, {'robust' if d['robust'] else 'classic'} WV",
            "",
            "Estimated parameters",
            table(["term", "parameter", "value"] + ([ci_head] if has_ci else []), est_rows),
            "",
            "Kalman-filter parameters",
            table(["term", "parameter", "value"] + ([ci_head] if has_ci else []) + ["unit"], kf_rows),
            "",
            gof,
        ]
        + ([inf_line] if has_ci else [])
        + ([f"through the chain: decimation {d['chain']['decimation']}, filter {d['chain'].get('filter', {})}"]
           if "chain" in d else [])
        + ([f"scales: levels {d['scales'][0]}..{d['scales'][1]}"] if "scales" in d else [])
        + [f"note: {n.replace('◇', unit)}" for n in d.get("notes", [])]
    )


def run(args: argparse.Namespace) -> int:
    from faces.io import dumps, read_input, write_atomic

    if not args.freq > 0 or args.freq == float("inf"):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz, got {args.freq!r}")
    from sim.imu_models import parse_model

    parse_model(args.model)  # a bad model string fails before the file is read
    if args.B is not None and args.ci != "bootstrap":
        raise ValueError(f"--B {args.B} needs --ci bootstrap")
    n_boot = 100 if args.B is None else args.B
    if args.ci == "bootstrap" and n_boot < 2:
        raise ValueError(f"--B must be an integer >= 2 (bootstrap replications), got {n_boot}")
    chain = None
    if args.chain is not None or args.scales is not None:
        from estimator.chain import as_operator, load_chain

        if args.ci == "bootstrap":
            raise ValueError("--ci bootstrap is not available with --chain or --scales (use --ci asymptotic)")
        if args.chain is not None:
            chain = as_operator(load_chain(args.chain, args.column), args.freq)  # checked before the file is read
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
        **({} if chain is None and args.scales is None else {"chain": chain, "scales": args.scales}),
    )
    obj = result.to_dict() | {"file": str(args.file), "column": args.column}
    if chain is not None or args.scales is not None:
        j0 = int(round(float(jnp.log2(result.wv.scales[0]))))
        obj["scales"] = [j0, j0 + result.wv.levels - 1]
        if chain is not None:
            obj["chain"] = chain.describe() | {"spec": str(args.chain)}
    from estimator.chain import honest_notes, lag_one

    obj = honest_notes(obj, args.freq, lag_one(values) if len(values) >= 64 else None, len(values))
    if args.ci == "asymptotic":
        from estimator.inference import asymptotic_intervals

        layout = None
        if chain is not None or args.scales is not None:
            from estimator.chain import chain_layout

            layout = chain_layout(args.model, args.freq, chain, obj["scales"][0])
        obj = add_intervals(obj, asymptotic_intervals(result, layout=layout), {})
    elif args.ci == "bootstrap":
        from estimator.inference import bootstrap

        boot = bootstrap(result, args.seed, n_boot)
        obj = add_intervals(obj, boot.intervals, {"B": n_boot, "seed": args.seed,
                                                  "bootstrap_p_value": float(boot.p_value),
                                                  "converged": float(jnp.mean(boot.converged))})
    text = dumps(obj)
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
