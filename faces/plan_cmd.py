"""``gmwm plan``: how long to record so that every Kalman-filter parameter reaches a target precision.

Given the noise model (an IMU specification's channel, or the JSON object of ``gmwm fit``), a sampling
frequency and a target relative precision (the relative SD, e.g. 0.1 for 10%), the length at which
each KF parameter reaches it by the Cramér-Rao bound (:func:`estimator.crlb.length_for_precision`);
the proposed recording is the longest of them. A quick Monte Carlo at the proposed length (``--reps``
recordings simulated from the model, fitted by GMWM and by the Whittle maximum-likelihood estimator,
:mod:`estimator.mle`) checks the bound and measures GMWM's efficiency ``e = CRLB^2 / MSE`` there; GMWM
needs about ``N / e`` samples for the same precision (its variance, like the bound, falls like 1/N).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

SAMPLES_PER_BATCH = 1 << 23


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="recording length for a target precision of every KF parameter (CRLB)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--imu", default=None, metavar="SPEC", help="IMU specification (file or library grade)")
    src.add_argument("--fit", default=None, metavar="JSON", help="the JSON object of gmwm fit --json")
    p.add_argument("--channel", default="gyro_x", help="channel of the IMU specification (default gyro_x)")
    p.add_argument("--freq", type=float, default=None, help="sampling frequency in Hz (default: the spec's or fit's)")
    p.add_argument("--target", type=float, default=0.1, help="target relative SD of every parameter (default 0.1)")
    p.add_argument("--reps", type=int, default=100, help="Monte Carlo recordings at the proposed length (0: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-log2", type=int, default=24, help="largest length 2^k where the bound is evaluated")
    p.add_argument("--plot", default=None, metavar="PNG", help="relative SD against length, per parameter")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run)


def _model_terms(args) -> tuple[str, list[dict], float | None, str]:
    """(model string, KF table, default frequency, unit) from --imu or --fit."""
    if args.fit is not None:
        path = Path(args.fit)
        if not path.is_file():
            raise FileNotFoundError(f"fit file {path} does not exist")
        try:
            d = json.loads(path.read_text())
            comps = d["components"]
            return d["model"], [dict(c["kf"]) for c in comps], d.get("freq"), "◇"
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            raise ValueError(f"--fit {path}: not the JSON object of gmwm fit --json ({err})") from None
    from sim.imu_spec import load_spec

    spec = load_spec(args.imu)
    ch = spec.channel(args.channel)
    active = ch.active_terms()
    if not active:
        raise ValueError(f"channel {args.channel!r} of {spec.origin} has no noise terms to plan for")
    return "+".join(k for k, _ in active), [dict(p) for _, p in active], spec.freq, ch.unit


def monte_carlo(model, spec: str, freq: float, n: int, reps: int, seed: int):
    """Relative errors of the KF parameters of ``reps`` recordings of length ``n``: (GMWM, ML)."""
    import jax
    import jax.numpy as jnp

    from estimator.gmwm import fit_many
    from estimator.layout import layout_of
    from estimator.mle import mle_core

    layout = layout_of(spec)
    truth = jnp.stack([jnp.abs(v) for d in model.to_continuous(freq) for v in d.values()])
    batch = max(1, min(reps, SAMPLES_PER_BATCH // n))
    errs_g, errs_m = [], []
    root = jax.random.key(seed)
    simulate = jax.jit(jax.vmap(lambda k: model.simulate(k, n)))
    mle = jax.jit(jax.vmap(lambda x, u0: mle_core(x, u0, layout, freq)))
    for start in range(0, reps, batch):
        keys = jax.vmap(lambda r: jax.random.fold_in(root, r))(jnp.arange(start, min(reps, start + batch)))
        xs = simulate(keys)
        g = fit_many(xs, spec, freq)
        m = mle(xs, g.u)
        for fits, errs in ((g, errs_g), (m, errs_m)):
            vals = jnp.stack([jnp.abs(v) for d in fits.kf() for v in d.values()], axis=1)
            errs.append(vals / truth - 1.0)
    return jnp.concatenate(errs_g), jnp.concatenate(errs_m)


def plan(model, spec: str, freq: float, target: float, reps: int, seed: int, max_log2: int) -> dict:
    """The plan as a JSON-ready dict (see the module docstring)."""
    import jax.numpy as jnp

    from estimator.crlb import crlb, kf_names, length_for_precision
    from estimator.layout import layout_of

    lengths, extrapolated, grid, rel = length_for_precision(model, freq, target, max_log2=max_log2)
    names = kf_names(layout_of(spec))
    kinds = layout_of(spec).kinds
    proposed = max(lengths)
    params = [
        {"term": kinds[i], "index": i, "parameter": name, "n": n, "duration_s": n / freq, "extrapolated": ex}
        for (i, name), n, ex in zip(names, lengths, extrapolated, strict=True)
    ]
    out = {
        "model": spec,
        "freq": freq,
        "target": target,
        "proposed_n": proposed,
        "proposed_duration_s": proposed / freq,
        "parameters": params,
        "grid": {"n": grid, "rel_sd": rel},
    }
    if reps >= 2:
        bound = crlb(model, freq, proposed).kf_rel_sd
        e_g, e_m = monte_carlo(model, spec, freq, proposed, reps, seed)
        mse_g, mse_m = jnp.mean(e_g**2, axis=0), jnp.mean(e_m**2, axis=0)
        for j, p in enumerate(params):
            eff = float(bound[j] ** 2 / mse_g[j])
            p["check"] = {
                "crlb_rel_sd": float(bound[j]),
                "mle_rel_sd": float(jnp.std(e_m[:, j])),
                "mle_rel_rmse": float(jnp.sqrt(mse_m[j])),
                "gmwm_rel_sd": float(jnp.std(e_g[:, j])),
                "gmwm_rel_rmse": float(jnp.sqrt(mse_g[j])),
                "se_rel": 1.0 / math.sqrt(2.0 * reps),
                "gmwm_efficiency": eff,
                "gmwm_n": math.ceil(p["n"] / eff) if eff > 0 else None,
            }
        out["check"] = {"reps": reps, "seed": seed, "n": proposed}
    return out


def text(d: dict, unit: str) -> str:
    from faces.report import table

    rows = []
    for p in d["parameters"]:
        c = p.get("check")
        row = [
            p["term"],
            p["parameter"],
            f"{p['n']:,}" + (" (extrapolated)" if p["extrapolated"] else ""),
            f"{p['duration_s']:.4g}",
        ]
        if c:
            row += [
                f"{c['crlb_rel_sd']:.3f}",
                f"{c['mle_rel_sd']:.3f}",
                f"{c['gmwm_rel_rmse']:.3f}",
                f"{c['gmwm_efficiency']:.2f}",
                "n/a" if c["gmwm_n"] is None else f"{c['gmwm_n']:,}",
            ]
        rows.append(row)
    head = ["term", "parameter", "N (CRLB)", "duration [s]"]
    if "check" in d:
        head += ["CRLB rel. SD at proposed N", "ML rel. SD (MC)", "GMWM rel. RMSE (MC)", "GMWM efficiency", "N (GMWM)"]
    lines = [
        f"Plan for {d['model']} at {d['freq']:g} Hz, target relative SD {d['target']:g} (unit {unit})",
        "",
        table(head, rows),
        "",
        f"Proposed recording: N = {d['proposed_n']:,} samples ({d['proposed_duration_s']:.4g} s), the longest "
        "of the lengths at which each parameter's Cramér-Rao bound reaches the target.",
    ]
    if "check" in d:
        se = d["parameters"][0]["check"]["se_rel"]
        lines.append(
            f"Monte Carlo check at N = {d['proposed_n']:,}: {d['check']['reps']} recordings (relative SE of "
            f"each SD about {se:.1%}); GMWM efficiency = CRLB^2 / MSE, N (GMWM) = N (CRLB) / efficiency."
        )
    return "\n".join(lines)


def plot(d: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from faces.io import save_figure_atomic

    fig, ax = plt.subplots(figsize=(7, 4.5))
    secs = [n / d["freq"] for n in d["grid"]["n"]]
    for j, p in enumerate(d["parameters"]):
        ax.loglog(secs, [row[j] for row in d["grid"]["rel_sd"]], label=f"{p['term']}{p['index']}.{p['parameter']}")
    ax.axhline(d["target"], color="k", ls=":", label="target")
    ax.axvline(d["proposed_duration_s"], color="0.4", ls="--", label="proposed")
    ax.set_xlabel("recording length [s]")
    ax.set_ylabel("CRLB relative SD")
    ax.set_title(f"{d['model']} at {d['freq']:g} Hz")
    ax.legend(fontsize=7)
    save_figure_atomic(fig, path)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    if not (0.0 < args.target < math.inf):
        raise ValueError(f"--target must be a relative SD > 0 (e.g. 0.1 for 10%), got {args.target!r}")
    if args.reps < 0 or args.reps == 1:
        raise ValueError(f"--reps must be 0 (no check) or an integer >= 2, got {args.reps}")
    if not 10 <= args.max_log2 <= 30:
        raise ValueError(f"--max-log2 must be an integer in 10..30, got {args.max_log2}")
    spec, kf, default_freq, unit = _model_terms(args)
    freq = args.freq if args.freq is not None else default_freq
    if freq is None or not (0 < freq < math.inf):
        raise ValueError(f"--freq must be a finite frequency > 0 Hz (the input gives none), got {freq!r}")
    from faces.fit_cmd import enable_compile_cache
    from faces.io import dumps
    from sim.imu_models import PROCESSES, NoiseModel

    # canonical order (the registry's), GM terms by increasing correlation time (as the estimators report them)
    order = list(PROCESSES)
    terms = sorted(
        zip(spec.split("+"), kf, strict=True), key=lambda t: (order.index(t[0].strip().upper()), t[1].get("tau", 0.0))
    )
    model = NoiseModel.from_continuous("+".join(k for k, _ in terms), [p for _, p in terms], freq)
    spec = model.spec
    enable_compile_cache()
    d = plan(model, spec, freq, args.target, args.reps, args.seed, args.max_log2)
    if args.plot:
        plot(d, args.plot)
    print(dumps(d) if args.json else text(d, unit))
    return 0
