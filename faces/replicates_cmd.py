"""``gmwm fit FILE1 FILE2 ...``: one noise model fitted jointly to several recordings of one sensor
(:mod:`estimator.replicates`), with the per-run agreement diagnostics.

Everything that can be checked is checked before the fit, and every error names the file: a file
that is missing or fails to parse, files whose headers (column names) differ, files whose time
column (``t``, when the files have one: the testbed's datasets) gives another sampling frequency
than ``--freq``, and a recording too short for the scales asked (``--levels``)."""

from __future__ import annotations

import argparse
import gzip
import math
from pathlib import Path

FREQ_RTOL = 1e-6
"""Relative tolerance between ``--freq`` and a file's sampling frequency from its time column."""


def _header(path: Path, sep: str | None, header: bool) -> list[str] | None:
    """The file's column names (None without a header row); ``.npz`` datasets: their ``channels``."""
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if not header:
        return None
    if path.suffix == ".npz":
        import numpy as np

        try:
            with np.load(path, allow_pickle=False) as z:
                return [str(c) for c in z["channels"]]
        except (KeyError, ValueError, OSError) as err:
            raise ValueError(f"{path}: not a dataset .npz with arrays 'data' and 'channels' ({err})") from None
    import csv

    try:
        fh = gzip.open(path, "rt", encoding="utf-8") if path.suffix == ".gz" else open(path, encoding="utf-8")
        with fh:
            for line in fh:
                if line.strip():
                    cells = line.split() if sep is None else next(csv.reader([line], delimiter=sep))
                    return [c.strip() for c in cells]
    except (OSError, UnicodeDecodeError, EOFError) as err:
        raise ValueError(f"{path}: cannot be read as text ({err})") from None
    raise ValueError(f"{path}: no data rows")


def _file_freq(path: Path, names: list[str] | None, sep: str | None, header: bool) -> float | None:
    """The sampling frequency from the file's time column ``t`` (1 / median step), or None."""
    import numpy as np

    from faces.io import read_column

    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            if "t" not in z:
                return None
            t = np.asarray(z["t"], dtype=float)
    elif names is not None and "t" in names:
        t = np.asarray(read_column(path, "t", sep=sep, header=header))
    else:
        return None
    if t.size < 2:
        return None
    step = float(np.median(np.diff(t)))
    return 1.0 / step if step > 0 else None


def read_replicates(args: argparse.Namespace) -> list:
    """The chosen column of every file, after the checks of the module docstring."""
    import numpy as np

    from estimator.wavelet_variance import check_levels
    from faces.io import SEPARATORS, read_column

    sep, header = SEPARATORS[args.sep], not args.no_header
    paths = [Path(f) for f in args.file]
    headers = [_header(p, sep, header) for p in paths]
    for p, h in zip(paths[1:], headers[1:], strict=True):
        if h != headers[0]:
            raise ValueError(
                f"{p}: its columns {h} differ from those of {paths[0]} {headers[0]}: replicates must be recordings "
                "of the same channels"
            )
    for p, h in zip(paths, headers, strict=True):
        f = _file_freq(p, h, sep, header)
        if f is not None and not math.isclose(f, args.freq, rel_tol=FREQ_RTOL):
            raise ValueError(
                f"{p}: its time column 't' gives a sampling frequency of {f:.6g} Hz, not --freq {args.freq:g} Hz"
            )
    out = []
    for p in paths:
        x = np.asarray(read_column(p, args.column, sep=sep, header=header), dtype=float)
        try:
            check_levels(x.size, args.levels)
        except ValueError as err:
            raise ValueError(f"{p}: {err}") from None
        out.append(x)
    return out


def _text(res, d: dict, unit: str) -> str:
    from faces.fit_cmd import summary

    head = summary(res, unit, d).replace(
        f"GMWM fit of {d['model']}", f"Joint GMWM fit of {d['model']} to {len(d['replicates'])} recordings", 1
    )
    return "\n".join([head, "", agreement_text(d, d["model"])])


def replicate_rows(d: dict) -> tuple[list[str], list[list[str]]]:
    """The per-run table of a joint fit's object ``d``: file, N, J, Q_r, h_r, p_r, worst scales (z)."""
    rows = []
    for rep in d["replicates"]:
        worst = ", ".join(f"{w['tau']:.3g} s ({w['z']:+.1f})" for w in rep["worst_scales"])
        pv = "n/a" if rep["p_value"] is None else format(rep["p_value"], ".3g")
        rows.append(
            [
                rep["file"],
                str(rep["n"]),
                str(rep["levels"]),
                f"{rep['objective']:.2f}",
                f"{rep['effective_dof']:.1f}",
                pv,
                worst,
            ]
        )
    return ["file", "N", "J", "Q_r", "h_r", "p_value", "worst scales (z)"], rows


def verdict(d: dict, model: str) -> str:
    """What the agreement test says about the runs of ``d`` under ``model``, in one line."""
    jp = d["joint_p_value"]
    if jp is None:
        return "agreement test: n/a"
    if jp >= 0.05:
        return f"agreement test: joint p-value {jp:.3g}: the runs are consistent with one {model} model (at the 5% level)"
    worst = min(d["replicates"], key=lambda r: r["p_value"] if r["p_value"] is not None else 1.0)
    small = [r["file"] for r in d["replicates"] if r["p_value"] is not None and r["p_value"] < 0.05]
    return (
        f"agreement test: joint p-value {jp:.3g}: the runs depart from one {model} model more than noise "
        f"explains; {len(small)} of {len(d['replicates'])} runs have p < 0.05, the smallest {worst['file']}"
        + (
            " (all runs alike: more likely a model wrong for the sensor than one bad run)"
            if len(small) == len(d["replicates"]) > 1
            else ""
        )
    )


def agreement_text(d: dict, model: str) -> str:
    """The per-run table (Q_r, h_r, p_r, worst scales) and the agreement test's verdict for ``model``."""
    from faces.report import table

    return "\n".join(
        [
            "Replicates (Q_r: the run's share of the objective, h_r its effective dof; worst scales: standardised "
            "residual z)",
            table(*replicate_rows(d)),
            "",
            verdict(d, model),
        ]
    )


def plot_replicates(res, names, path, title="") -> None:
    """Each run's empirical WV (points) over the joint model's WV (line, on the longest run's scales)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from faces.io import save_figure_atomic

    fig, ax = plt.subplots(figsize=(7, 4.5))
    freq = float(res.freq)
    for name, wv in zip(names, res.wvs, strict=True):
        ax.loglog(
            [float(t) / freq for t in wv.scales],
            [float(v) for v in wv.nu2],
            "o-",
            ms=3,
            lw=0.8,
            label=f"{Path(name).name} (N = {wv.n})",
        )
    longest = max(res.wvs, key=lambda w: w.levels)
    ax.loglog(
        [float(t) / freq for t in longest.scales],
        [float(v) for v in res.model.theoretical_wv(longest.scales)],
        "k-",
        lw=2,
        label=f"joint {'+'.join(res.kinds)}",
    )
    ax.set_xlabel("scale tau [s]")
    ax.set_ylabel("wavelet variance nu^2")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure_atomic(fig, path)
    plt.close(fig)


def joint_fit_object(
    xs,
    names: list[str],
    column,
    model: str,
    freq: float,
    *,
    robust: bool = False,
    eff: float = 0.6,
    weighting: str = "diag",
    levels: int | None = None,
    ci: str | None = None,
    n_boot: int = 100,
    seed: int = 0,
):
    """``(JointFit, its JSON object)``: the joint fit of the series ``xs`` (named ``names``), with the
    asymptotic or bootstrap intervals when ``ci``: the object of ``gmwm fit FILE1 FILE2 ... --json``
    and of the app's joint fit."""
    from estimator.replicates import fit_replicates
    from faces.fit_cmd import add_intervals

    res = fit_replicates(xs, model, freq, robust=robust, eff=eff, weighting=weighting, levels=levels, names=names)
    obj = res.to_dict(names) | {"file": names, "column": column}
    if ci == "asymptotic":
        from estimator.replicates import joint_asymptotic_intervals

        obj = add_intervals(obj, joint_asymptotic_intervals(res), {})
    elif ci == "bootstrap":
        import jax.numpy as jnp

        from estimator.replicates import joint_bootstrap

        boot = joint_bootstrap(res, seed, n_boot)
        obj = add_intervals(
            obj,
            boot.intervals,
            {
                "B": n_boot,
                "seed": seed,
                "bootstrap_p_value": float(boot.p_value),
                "converged": float(jnp.mean(boot.converged)),
                "bootstrap_agreement_p_value": float(boot.agreement_p_value),
            },
        )
        for rep, pb in zip(obj["replicates"], boot.run_p_value.tolist(), strict=True):
            rep["bootstrap_p_value"] = pb
    return res, obj


def run_replicates(args: argparse.Namespace) -> int:
    """``gmwm fit`` with several files (the single-file path is :func:`faces.fit_cmd.run`)."""
    from faces.fit_cmd import enable_compile_cache
    from faces.io import dumps, write_atomic

    xs = read_replicates(args)
    names = [str(f) for f in args.file]

    enable_compile_cache()
    res, obj = joint_fit_object(
        xs,
        names,
        args.column,
        args.model,
        args.freq,
        robust=args.robust,
        eff=args.eff,
        weighting=args.weighting,
        levels=args.levels,
        ci=args.ci,
        n_boot=100 if args.B is None else args.B,
        seed=args.seed,
    )
    text = dumps(obj)
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        print(_text(res, obj, args.unit))
    if args.plot:
        plot_replicates(res, names, args.plot, title=f"{len(names)} recordings [{args.column or 0}]: {obj['model']}")
    return 0


def run_select_replicates(args: argparse.Namespace, cands: list[str] | None) -> int:
    """``gmwm select`` with several files: every candidate fitted jointly
    (:func:`estimator.replicates_select.select_replicates`), ranked by ``--criterion``, and the chosen
    model's agreement test. The files are checked as for ``gmwm fit FILE1 FILE2 ...``."""
    from faces.fit_cmd import enable_compile_cache
    from faces.io import dumps, write_atomic
    from faces.progress import Stages
    from faces.select_cmd import report

    if args.criterion == "bootstrap":
        raise ValueError("--criterion bootstrap is not available with several files (use hq, bic or asymptotic)")
    bar = Stages("gmwm select", 5)
    bar.step(f"reading {len(args.file)} files")
    xs = read_replicates(args)
    names = [str(f) for f in args.file]
    enable_compile_cache()
    from estimator.replicates_select import select_replicates

    bar.step("wavelet variances of the runs")
    res = select_replicates(
        xs,
        args.freq,
        cands,
        criterion=args.criterion,
        max_gm=args.max_gm,
        robust=args.robust,
        eff=args.eff,
        weighting=args.weighting,
        levels=args.levels,
        names=names,
        progress=bar.step,
    )
    obj = res.to_dict(names) | {"file": names, "column": args.column}
    text = dumps(obj)
    bar.close()
    if args.out:
        write_atomic(args.out, text + "\n")
    if args.json:
        print(text)
    else:
        head = report(res.selection, args.unit, args.top).replace(
            "\n", f" (joint fit of {len(names)} recordings, N = total samples)\n", 1
        )
        print(head + "\n\n" + f"The chosen {res.best}, fitted jointly:\n" + agreement_text(obj, res.best))
    return 0
