"""The real ADIS16405 recording, chain-aware: fits of run 1's channels, a chain-aware model selection
on the gyros, and the library grades' simulated WV over the real one (issue 15, parts 4 and 5).

    python -m validation.study_adis16405 [--data ../shared/data/adis16405/adis16405_run1.csv.gz]
        [--grade adis16405-run1] [--channels gyro_x,...] [--model WN+GM+RW] [--wv-only] [--select]
        [--figure results/figures/adis16405_wv.png] [--out FILE.md]

For each channel: the chain-aware GMWM fit (the grade's filter and decimation, declared) with 95%
asymptotic intervals, the angle / velocity random walk and the bias instability in the data sheet's
units beside its typical values, the goodness of fit; then the grade simulated with its chain and
with the same KF table without it (the processes sampled at the output rate, no filter, no rounding)
at the real run's length, with the real channel's mean as the true signal; and, for comparison, the
data-sheet-typical grade ``adis16405`` with its chain. For each: the share of the scales where the
simulated empirical WV lies in the real WV's 95% chi-square interval, and whether the first three
scales do. ``--select`` ranks candidate models chain-aware on the gyros (:func:`chain_select`).
``--figure`` draws the simulated WVs over the real one and its 95% band, one panel per channel.

The data are read, never copied. Pure JAX + the standard library (no numpy) except the figure
(matplotlib, imported only for ``--figure``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gzip
import math
from pathlib import Path

import jax
import jax.numpy as jnp

from estimator.chain import ChainOperator, chain_layout, lag_one, white_equivalent
from estimator.gmwm import fit
from estimator.inference import asymptotic_intervals
from estimator.selection import select
from estimator.wavelet_variance import wavelet_variance
from sim.chain import draw_chain
from sim.imu_spec import CHANNELS, load_spec
from sim.noise import draw_noise

DEG = math.pi / 180.0
G0 = 9.80665
DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "adis16405" / "adis16405_run1.csv.gz"
GM_PEAK = 0.6173642831  # max ADEV of a GM / its stationary sd (sim/library/README.md)
TYPICAL = "adis16405"
SELECT_CANDIDATES = (
    "WN+RW",
    "WN+GM",
    "WN+GM+RW",
    "WN+GM+GM",
    "WN+GM+GM+RW",
    "GM+GM",
    "GM+GM+RW",
    "WN+QN+GM+RW",
)
"""The ``--select`` candidates: the white-plus-bias models a navigation engineer would consider and
the WN-free ones the naive ``gmwm select`` chose on this recording (results/selection.md)."""


def read_run(path: Path) -> dict[str, list[float]]:
    with gzip.open(path, "rt") as fh:
        rows = csv.reader(fh)
        head = next(rows)
        cols = {h: [] for h in head}
        for r in rows:
            for h, v in zip(head, r, strict=True):
                cols[h].append(float(v))
    return cols


def to_si(channel: str) -> float:
    return DEG if channel.startswith("gyro") else G0


def unchained(spec):
    """The same IMU without its chains: the KF tables sampled at the output rate."""
    return dataclasses.replace(spec, channels=tuple(dataclasses.replace(c, chain=None) for c in spec.channels))


def chain_select(x, freq: float, op: ChainOperator, candidates=SELECT_CANDIDATES):
    """``gmwm select`` through the declared chain: the WIC ranking of ``candidates`` with every
    candidate's theoretical WV (and the weighting's covariance) taken through ``op``."""
    return select(x, freq, list(candidates), chain=op)


def shares(sim_row, wv_real, scale: float) -> tuple[float, str, jax.Array]:
    wv_sim = wavelet_variance(sim_row / scale, levels=wv_real.levels)
    inside = (wv_sim.nu2 >= wv_real.ci_low) & (wv_sim.nu2 <= wv_real.ci_high)
    return float(jnp.mean(inside)), "".join("y" if b else "n" for b in inside[:3].tolist()), wv_sim.nu2


def fit_row(x, c: str, model: str, freq: float, op: ChainOperator) -> tuple[str, dict]:
    res = fit(x, model, freq, chain=op)
    ci = asymptotic_intervals(res, layout=chain_layout(model, freq, op)).table()
    kf, kinds = res.kf(), res.kinds
    wn = kinds.index("WN")
    sq = float(kf[wn]["sqrt_q"])
    lo, hi = ci[wn]["kf"]["sqrt_q"] or (float("nan"), float("nan"))
    edge = " (boundary)" if bool(res.at_boundary[wn]) else ""
    if c.startswith("gyro"):
        rw_text = f"ARW {sq * 60:.3f} deg/√h [{lo * 60:.3f}, {hi * 60:.3f}]{edge}"
        dens = f"{sq:.4g} deg/s/√Hz"
        sheet = "ARW 2 deg/√h; density 0.05 deg/s/√Hz (3 deg/√h)"
        bunit, bscale, bsheet = "deg/s", 1.0, "0.007 deg/s"
    else:
        rw_text = f"VRW {sq * G0 * 60:.4f} m/s/√h [{lo * G0 * 60:.4f}, {hi * G0 * 60:.4f}]{edge}"
        dens = f"{sq * 1e3:.4g} mg/√Hz"
        sheet = "0.5 mg/√Hz (0.294 m/s/√h)"
        bunit, bscale, bsheet = "mg", 1e3, "0.2 mg"
    gm_text, bias_text = [], "-"
    slow = []
    for k, kind in enumerate(kinds):
        if kind == "OS":  # the resonance: its frequency, decay time and sd in the data's unit
            os_kf = {k2: float(v) for k2, v in kf[k].items()}
            gm_text.append(f"OS {os_kf['f0']:.3g} Hz, tau {os_kf['tau']:.3g} s, sd {os_kf['sigma'] * bscale:.3g} {bunit}")
        if kind != "GM":
            continue
        tau = float(kf[k]["tau"])
        flag = " (boundary)" if bool(res.at_boundary[k]) else ""
        if white_equivalent({k2: float(v) for k2, v in kf[k].items()}, freq) is not None and not flag:
            flag = " (white in disguise)"
        gm_text.append(f"{tau:.3g}{flag}")
        if not res.at_boundary[k] and tau >= 100.0 / freq:  # a bias term: >= 100 samples (sim/library tests)
            slow.append((tau, float(kf[k]["sqrt_q"]) * math.sqrt(tau / 2.0)))
    if slow:
        tau, sigma_b = max(slow)
        bias_text = f"{GM_PEAK * sigma_b * bscale:.3g} {bunit} (hump at {1.89 * tau:.0f} s; sheet {bsheet})"
    extra = {"kf": [{k: float(v) for k, v in d.items()} for d in kf], "kinds": kinds, "ci": ci}
    row = (
        f"| {c} | {lag_one(x):.3f} | {dens} | {rw_text} | {sheet} | {', '.join(gm_text) or '-'} | {bias_text} "
        f"| {float(res.objective):.1f} | {float(res.p_value):.2g} |"
    )
    return row, extra


def figure(path: Path, chans, real, sims, labels) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.files import save_figure

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    for ax, c in zip(axes.ravel(), chans, strict=False):
        wv = real[c]
        tau = [float(t) / 100.0 for t in wv.scales.tolist()]
        ax.fill_between(tau, wv.ci_low.tolist(), wv.ci_high.tolist(), color="0.8", label="run 1, 95% band")
        ax.plot(tau, wv.nu2.tolist(), "k.-", lw=1, ms=3, label="run 1")
        for nu2, lab in zip(sims[c].values(), labels, strict=True):
            ax.plot(tau, nu2.tolist(), lw=1, label=lab)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(c, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in axes[1]:
        ax.set_xlabel("scale [s]", fontsize=8)
    axes[0, 0].set_ylabel("Haar WV [(deg/s)²]", fontsize=8)
    axes[1, 0].set_ylabel("Haar WV [g²]", fontsize=8)
    axes[0, 0].legend(fontsize=6)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--grade", default="adis16405-run1")
    ap.add_argument("--channels", default=",".join(CHANNELS))
    ap.add_argument(
        "--model",
        default="WN+GM+RW",
        help="the model of every channel, then CHANNEL=MODEL overrides, e.g. WN+GM+RW,gyro_z=WN+GM+OS+RW",
    )
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wv-only", action="store_true", help="only the simulated-vs-real WV shares (no fits)")
    ap.add_argument("--select", action="store_true", help="chain-aware model selection on the gyro channels")
    ap.add_argument("--figure", default=None, help="PNG of the simulated WVs over the real 95%% band")
    args = ap.parse_args(argv)
    path = Path(args.data)
    if not path.is_file():
        print(f"study_adis16405: no data at {path} (the real recording stays outside the repository)")
        return 2
    run = read_run(path)
    freq = 100.0
    chans = args.channels.split(",")
    default_model, *overrides = args.model.split(",")
    models = {c: default_model for c in CHANNELS} | dict(o.split("=", 1) for o in overrides)
    n = len(run[chans[0]])
    spec = load_spec(args.grade)
    typical = load_spec(TYPICAL)
    means = jnp.asarray([[sum(run[c]) / n * to_si(c) if c in run else 0.0 for c in CHANNELS]])
    key = jax.random.key(args.seed)
    sims = {
        "chain": draw_chain(spec, freq, n, key, signal=means)[0],
        "plain": draw_noise(unchained(spec), freq, n, key, signal=means),
        "typical": draw_chain(typical, freq, n, key, signal=means)[0],
    }
    labels = [f"{args.grade} with chain", f"{args.grade} without chain", f"{TYPICAL} (typical) with chain"]
    out = [
        f"`python -m validation.study_adis16405 --grade {args.grade} --seed {args.seed}"
        + (" --wv-only" if args.wv_only else f" --model {args.model}")
        + (" --select" if args.select else "")
        + "`",
        "",
        f"Run 1 (`{path.name}`, {n} samples at 100 Hz). Simulated WV in run 1's 95% interval: share of the "
        "scales, then the first three scales (y = inside):",
        "",
        f"| channel | {labels[0]} | {labels[1]} | {labels[2]} |",
        "| --- | --- | --- | --- |",
    ]
    real, sim_wv = {}, {}
    for c in chans:
        x = jnp.asarray(run[c])
        real[c] = wavelet_variance(x)
        idx = CHANNELS.index(c)
        cells, sim_wv[c] = [], {}
        for name, sim in sims.items():
            share, first, nu2 = shares(sim[idx], real[c], to_si(c))
            cells.append(f"{share:.0%} ({first})")
            sim_wv[c][name] = nu2
        out.append(f"| {c} | " + " | ".join(cells) + " |")
        print(out[-1], flush=True)
    if args.figure:
        figure(Path(args.figure), chans, real, sim_wv, labels)
    if not args.wv_only:
        out += [
            "",
            f"Chain-aware fits, model {args.model}, chain of `{args.grade}`; 95% asymptotic intervals:",
            "",
            "| channel | lag-one | WN density | ARW / VRW [95% CI] | datasheet (typical) | GM tau [s] / OS | "
            "bias instability | objective | GOF p |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for c in chans:
            op = ChainOperator.from_chain(spec.channel(c).chain, freq)
            row, extra = fit_row(jnp.asarray(run[c]), c, models[c], freq, op)
            out.append(row)
            print(row, extra["kf"], flush=True)
    if args.select:
        out += [
            "",
            f"Chain-aware selection (chain of `{args.grade}`), candidates {', '.join(SELECT_CANDIDATES)}:",
            "",
            "| channel | chosen | its GM tau [s] | 2nd | 3rd | WN-free candidates' rank |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for c in [c for c in chans if c.startswith("gyro")]:
            op = ChainOperator.from_chain(spec.channel(c).chain, freq)
            sel = chain_select(jnp.asarray(run[c]), freq, op)
            best = sel.order[0]
            taus = [f"{comp['kf']['tau']:.3g}" for comp in sel.components[best] if comp["kind"] == "GM"]
            names = [sel.candidates[i] for i in sel.order]
            no_wn = [str(r + 1) for r, nm in enumerate(names) if "WN" not in nm.split("+")]
            out.append(f"| {c} | {names[0]} | {', '.join(taus) or '-'} | {names[1]} | {names[2]} | {', '.join(no_wn)} |")
            print(out[-1], flush=True)
    text = "\n".join(out) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
