"""``gmwm select``: rank candidate noise models of one column of a recording by the Wavelet
Information Criterion, and print each model's criterion, objective, p-value and KF table."""

from __future__ import annotations

import argparse

from faces.io import add_input_arguments


def add_parser(sub) -> None:
    p = sub.add_parser("select", help="choose a noise model by the Wavelet Information Criterion (WIC)")
    add_input_arguments(p)
    p.add_argument("--freq", type=float, required=True, help="sampling frequency in Hz")
    p.add_argument("--candidates", default=None,
                   help="comma-separated models, e.g. WN+RW,WN+GM+RW (default: every subset of "
                        "{WN, QN, RW, DR, up to --max-gm GM})")
    p.add_argument("--max-gm", type=int, default=3, help="most GM terms in the default candidate set (default 3)")
    p.add_argument("--criterion", default="asymptotic", choices=["asymptotic", "bootstrap"],
                   help="how the WIC's optimism is estimated (default asymptotic)")
    p.add_argument("--B", type=int, default=None, help="bootstrap replications with --criterion bootstrap (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap simulations (default 0)")
    p.add_argument("--robust", action="store_true", help="robust (Tukey biweight) wavelet variance")
    p.add_argument("--eff", type=float, default=0.6, help="Gaussian efficiency of the robust estimator")
    p.add_argument("--weighting", default="diag", choices=["diag", "full"])
    p.add_argument("--levels", type=int, default=None, help="number of scales J (default floor(log2 N) - 1)")
    p.add_argument("--top", type=int, default=5, help="print the KF tables of the best TOP models (default 5)")
    p.add_argument("--unit", default="◇", help="the signal's unit in the KF tables, e.g. rad/s (default ◇)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON object to FILE (atomically)")
    p.set_defaults(func=run)


def _ci_text(ci) -> str:
    if ci is None:
        return "n/a"
    return f"[{ci[0]:.4e}, " + ("inf)" if ci[1] is None else f"{ci[1]:.4e}]")


def _fmt(v, spec=".4g") -> str:
    return "n/a" if v is None else format(v, spec)


def report(sel, unit: str, top: int) -> str:
    """The ranking table, then the KF table (with 95% intervals) of the best ``top`` models."""
    from faces.report import table

    d = sel.to_dict()
    crit = "bootstrap" if d["criterion"] == "bootstrap" else "asymptotic"
    head = (f"Model selection at {d['freq']:g} Hz, N = {d['n']}, J = {d['levels']}, {d['weighting']} weighting, "
            f"{'robust' if d['robust'] else 'classic'} WV: {len(d['ranking'])} candidates fitted as sub-models of "
            f"{d['union']}; WIC = objective + optimism ({crit}" + (f", B = {d['B']}" if d["B"] else "") + ")")
    rows = []
    for r in d["ranking"]:
        note = "a component at its boundary" if r["degenerate"] else ""
        if r.get("white_in_disguise"):
            note = (note + "; " if note else "") + "GM tau < 2 dt: white noise in disguise, not eligible"
        rows.append([str(r["rank"]), r["model"], str(r["n_params"]), f"{r['wic']:.3f}", f"{r['objective']:.3f}",
                     f"{r['penalty']:.3f}", _fmt(r["p_value"]), note])
    lines = [head, "", table(["rank", "model", "p", "WIC", "objective", "penalty", "p-value", "note"], rows)]
    for r in d["ranking"][: max(top, 1)]:
        kf_rows = []
        for c in r["components"]:
            edge = " (at boundary)" if c["at_boundary"] else ""
            for name, value in c["kf"].items():
                ci = c["ci"][name]
                kf_rows.append([c["kind"] + edge, name, f"{value:.6e}", _ci_text(ci),
                                c["units"][name].replace("◇", unit)])
                edge = ""
        lines += ["", f"#{r['rank']} {r['model']}: WIC {r['wic']:.3f}, objective {r['objective']:.3f}, "
                      f"p-value {_fmt(r['p_value'])}",
                  table(["term", "KF", "value", "95% CI (asymptotic)", "unit"], kf_rows)]
    lines += ["", f"chosen model: {d['best']}"]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from faces.fit_cmd import enable_compile_cache
    from faces.io import dumps, read_input, write_atomic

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
    values = read_input(args)

    enable_compile_cache()
    import jax.numpy as jnp

    from estimator.selection import select

    sel = select(jnp.asarray(values), args.freq, cands, criterion=args.criterion, b=n_boot, key=args.seed,
                 max_gm=args.max_gm, robust=args.robust, eff=args.eff, weighting=args.weighting, levels=args.levels)
    obj = sel.to_dict() | {"file": str(args.file), "column": args.column}
    from estimator.chain import lag_one, output_filter_note

    note = output_filter_note(lag_one(values), len(values)) if len(values) >= 64 else None
    if note:
        obj["notes"] = [note]
    if args.criterion == "bootstrap":
        obj["seed"] = args.seed
    text = dumps(obj)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        print(report(sel, args.unit, args.top) + "".join(f"\nnote: {n}" for n in obj.get("notes", [])))
    return 0
