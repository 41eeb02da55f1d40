"""``gmwm select``: rank candidate noise models of one column of a recording by the Wavelet
Information Criterion, and print each model's criterion, objective, p-value and KF table."""

from __future__ import annotations

import argparse

from faces.chain_args import add_chain_arguments, checked_chain
from faces.io import add_input_arguments

CRITERIA = ("asymptotic", "bootstrap", "hq", "bic")
"""``estimator.criteria.CRITERIA`` (spelled out: ``gmwm --help`` must not import JAX; a test checks they agree)."""
DEFAULT_CRITERION = "hq"
"""``estimator.criteria.DEFAULT_CRITERION``."""


def add_parser(sub) -> None:
    p = sub.add_parser("select", help="choose a noise model by the Wavelet Information Criterion (WIC)")
    add_input_arguments(p, many=True)
    p.add_argument("--freq", type=float, required=True, help="sampling frequency in Hz")
    p.add_argument(
        "--candidates",
        default=None,
        help="comma-separated models, e.g. WN+RW,WN+GM+RW (default: every subset of the registered "
        "processes, {WN, QN, RW, DR, up to --max-gm GM})",
    )
    p.add_argument("--max-gm", type=int, default=3, help="most GM terms in the default candidate set (default 3)")
    p.add_argument(
        "--criterion",
        default=DEFAULT_CRITERION,
        choices=CRITERIA,
        help="hq: objective + 2 log log N x optimism / 2 (Hannan-Quinn, consistent; default); bic: log N instead "
        "(consistent, harsher); asymptotic: the WIC, objective + optimism (an AIC: adds spurious terms); bootstrap: "
        "the WIC with a bootstrap optimism",
    )
    p.add_argument("--B", type=int, default=None, help="bootstrap replications with --criterion bootstrap (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap simulations (default 0)")
    p.add_argument("--robust", action="store_true", help="robust (Tukey biweight) wavelet variance")
    p.add_argument("--eff", type=float, default=0.6, help="Gaussian efficiency of the robust estimator")
    p.add_argument("--weighting", default="diag", choices=["diag", "full"])
    p.add_argument("--levels", type=int, default=None, help="number of scales J (default floor(log2 N) - 1)")
    add_chain_arguments(p, "select")
    p.add_argument("--top", type=int, default=5, help="print the KF tables of the best TOP models (default 5)")
    p.add_argument("--unit", default="◇", help="the signal's unit in the KF tables, e.g. rad/s (default ◇)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON object to FILE (atomically)")
    p.set_defaults(func=run)


def report(sel, unit: str, top: int) -> str:
    """The ranking table, then the KF table (with 95% intervals) of the best ``top`` models; the
    rows are :mod:`estimator.report`'s."""
    from estimator import report as rep
    from faces.report import table

    d = sel.to_dict()
    lines = [rep.selection_header(d), "", table(*rep.ranking_table(d))]
    for r in d["ranking"][: max(top, 1)]:
        lines += ["", rep.ranked_model_line(r), table(*rep.selection_kf_table(r, unit))]
    lines += ["", f"chosen model: {d['best']}"]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from faces.fit_cmd import enable_compile_cache
    from faces.io import dumps, read_input_array, write_atomic

    if not args.freq > 0 or args.freq == float("inf"):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz, got {args.freq!r}")
    if args.B is not None and args.criterion != "bootstrap":
        raise ValueError(f"--B {args.B} needs --criterion bootstrap")
    n_boot = 100 if args.B is None else args.B
    if args.criterion == "bootstrap" and n_boot < 2:
        raise ValueError(f"--B must be an integer >= 2 (bootstrap replications), got {n_boot}")
    if not 0 <= args.max_gm <= 6:
        raise ValueError(f"--max-gm must be in 0..6, got {args.max_gm}")
    if args.top < 1:
        raise ValueError(f"--top must be >= 1, got {args.top}")
    cands = None
    if args.candidates is not None:
        from estimator.selection import parse_candidates

        cands = ["+".join(k) for k in parse_candidates(args.candidates)]  # bad terms fail before the file is read
    n_files = len(args.file) if isinstance(args.file, list) else 1
    boot = "--criterion bootstrap" if args.criterion == "bootstrap" else None
    chain = checked_chain(args, boot, "asymptotic", n_files)  # checked before the file is read
    if n_files > 1:  # replicates: every candidate fitted jointly to several recordings
        from faces.replicates_cmd import run_select_replicates

        return run_select_replicates(args, cands)
    if isinstance(args.file, list):
        args.file = args.file[0]
    from faces.progress import Stages

    bar = Stages("gmwm select", 4 + (args.criterion == "bootstrap"))
    bar.step(f"reading {args.file}")
    values = read_input_array(args)  # float64 numpy: one copy into JAX, no Python list
    if chain is not None:
        from faces.checks import check_chain_range

        check_chain_range(chain, values, args.column)

    enable_compile_cache()
    import jax.numpy as jnp

    from estimator.selection import select

    what = f"{len(cands)} candidates" if cands is not None else f"the default candidates (max {args.max_gm} GM)"
    bar.step(f"wavelet variance of {what}, N = {values.shape[0]}, {args.criterion} criterion")
    sel = select(
        jnp.asarray(values),
        args.freq,
        cands,
        criterion=args.criterion,
        b=n_boot,
        key=args.seed,
        max_gm=args.max_gm,
        robust=args.robust,
        eff=args.eff,
        weighting=args.weighting,
        levels=args.levels,
        chain=chain,
        scales=args.scales,
        progress=bar.step,
    )
    obj = sel.to_dict() | {"file": str(args.file), "column": args.column}
    if args.scales is not None or chain is not None:
        from estimator.chain import parse_scales

        j0 = 1 if args.scales is None else parse_scales(args.scales, 10**6)[0]
        obj["scales"] = [j0, j0 + sel.levels - 1]
    if chain is not None:
        obj["chain"] = chain.describe() | {"spec": str(args.chain)}
    from estimator.chain import lag_one, output_filter_note

    note = output_filter_note(lag_one(values), len(values), chained=chain is not None) if len(values) >= 64 else None
    if note:
        obj["notes"] = [note]
    if args.criterion == "bootstrap":
        obj["seed"] = args.seed
    bar.step("output")
    text = dumps(obj)
    bar.close()
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        print(report(sel, args.unit, args.top) + "".join(f"\nnote: {n}" for n in obj.get("notes", [])))
    return 0
