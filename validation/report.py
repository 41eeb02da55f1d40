"""Writing a study's results: data first (CSV), then a Markdown summary and figures.

``<out>/<name>/``: ``replications.csv`` (one row per frequency and replication: the KF estimates,
convergence, objective, boundary flags), ``summary.csv`` (one row per frequency and parameter),
``summary.md``, ``error_vs_freq.png``, ``boxplots.png`` and ``wv_fit.png`` (the wavelet variance of
one replication with its fit and components). Every file is written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sim.files import save_figure, write_atomic  # noqa: E402

from .study import StudyResult  # noqa: E402


def save_and_close(fig, path: Path) -> None:
    """Write a report figure (110 dpi) by the project's one atomic writer (:func:`sim.files.save_figure`),
    then free it."""
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)


def _csv(rows: list[list]) -> str:
    buf = io.StringIO()
    for r in rows:
        buf.write(",".join(f"{v:.17g}" if isinstance(v, float) else str(v) for v in r) + "\n")
    return buf.getvalue()


def replications_csv(res: StudyResult) -> str:
    params = res.study.parameters()
    comps = sorted({(i, label) for i, label, _, _ in params})
    header = ["freq", "n", "rep", "converged", "objective"] + [f"{label}.{name}" for _, label, name, _ in params]
    header += [f"{label}.at_boundary" for _, label in comps]
    rows = [header]
    for fr in res.freqs:
        for r in range(len(fr.converged)):
            rows.append(
                [fr.freq, fr.n, r, int(fr.converged[r]), fr.objective[r]]
                + [fr.estimates[p][r] for p in range(len(params))]
                + [int(fr.at_boundary[r][i]) for i, _ in comps]
            )
    return _csv(rows)


def summary_csv(res: StudyResult) -> str:
    rows = [
        [
            "freq",
            "n",
            "parameter",
            "truth",
            "bias",
            "bias_se",
            "rel_rmse",
            "rel_rmse_se",
            "median_rel_error",
            "boundary_share",
            "converged_share",
            "allowance",
            "passed",
            "identifiable",
            "reason",
            "coverage95",
            "coverage95_se",
            "interval_share",
            "crlb_rel_sd",
            "efficiency",
            "crlb_identifiable",
        ]
    ]
    for fr, sums in zip(res.freqs, res.summaries().values(), strict=True):
        for s in sums:
            rows.append(
                [
                    fr.freq,
                    fr.n,
                    f"{s.label}.{s.name}",
                    s.truth,
                    s.bias,
                    s.bias_se,
                    s.rmse,
                    s.rmse_se,
                    s.median,
                    s.boundary,
                    s.converged,
                    s.allowance,
                    int(s.passed),
                    int(s.identifiable),
                    f'"{s.reason}"' if s.reason else "",
                    s.coverage,
                    s.coverage_se,
                    s.interval_share,
                    s.crlb_rel_sd,
                    s.efficiency,
                    int(s.crlb_identifiable),
                ]
            )
    return _csv(rows)


def _recovered_line(res: StudyResult) -> str:
    ok, crlb_out, total = res.recovered()
    return (
        f"Recovered: {ok} of {total} parameters x frequencies; {crlb_out} not identifiable at their length by "
        f"the CRLB (no estimator could recover them), {total - ok - crlb_out} that the CRLB allows but GMWM did "
        "not recover."
    )


def summary_markdown(res: StudyResult, figures: bool = True) -> str:
    st = res.study
    length = f"{st.duration:g} s per recording" if st.duration is not None else f"N = {st.samples} samples per recording"
    lines = [
        f"# Recovery study `{st.name}`",
        "",
        st.description,
        "",
        f"Model {st.model} on {st.channel} of scene `{st.scene}`; {length}; {st.replications} replications per "
        f"frequency; seed {st.seed}; estimator settings {st.estimator or 'defaults'}. "
        f"Machine: {jax.devices()[0].device_kind}, {jax.local_device_count()} device(s), JAX {jax.__version__}.",
        "",
        "True KF parameters: " + ", ".join(f"{label}.{name} = {truth:.4g}" for _, label, name, truth in st.parameters()),
        "",
        "Relative errors `e = estimate / truth - 1`. Bias check: `|bias| <= 3 SE + RMSE^2/2`. "
        "Not identifiable: relative RMSE > 50%, at its boundary in > 10% of fits, or < 95% converged.",
        "",
        f"**Overall: {'PASS' if res.passed else 'FAIL'}** (every identifiable parameter unbiased at every "
        "frequency, and the frequencies agree).",
        "",
        _recovered_line(res),
        "",
        "CRLB: the Cramér-Rao bound's relative SD (Whittle information of the differences, QN as Gaussian; "
        "`estimator.crlb`); efficiency `CRLB^2 / MSE` (1: as good as any unbiased estimator). A parameter whose CRLB "
        'relative SD exceeds 50% cannot be recovered by anyone at that length ("not identifiable (CRLB)"); one that '
        'the CRLB allows but the study does not recover is "GMWM falls short of the CRLB".',
        "",
        "Coverage: share of the 95% asymptotic (delta-method) intervals that hold the truth, among the replications "
        "that have one (a component at its boundary has none; that share is in summary.csv).",
        "",
        "| freq [Hz] | N | parameter | bias ± SE | rel. RMSE ± SE | median error | at boundary | converged | "
        "95% coverage | CRLB rel. SD | efficiency | check |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for fr, sums in zip(res.freqs, res.summaries().values(), strict=True):
        for s in sums:
            check = ("pass" if s.passed else "**FAIL**") if s.identifiable else f"not identifiable ({s.reason})"
            if not s.crlb_identifiable:
                check += f"; not identifiable (CRLB rel. SD {s.crlb_rel_sd:.0%} > 50%)"
            elif not s.identifiable:
                check += "; GMWM falls short of the CRLB"
            cover = "n/a" if s.coverage != s.coverage else f"{s.coverage:.1%} ± {s.coverage_se:.1%}"
            lines.append(
                f"| {fr.freq:g} | {fr.n:,} | {s.label}.{s.name} | {s.bias:+.3f} ± {s.bias_se:.3f} | "
                f"{s.rmse:.3f} ± {s.rmse_se:.3f} | {s.median:+.3f} | {s.boundary:.0%} | {s.converged:.0%} | "
                f"{cover} | {s.crlb_rel_sd:.3f} | {s.efficiency:.2f} | {check} |"
            )
    lines += [
        "",
        "Agreement across frequencies (identifiable ones): largest pairwise z beyond the allowances.",
        "",
        "| parameter | agree | worst z |",
        "|---|---|---:|",
    ]
    for key, (ok, z) in res.agreement().items():
        lines.append(f"| {key} | {'yes' if ok else '**no**'} | {z:.2f} |")
    times = ", ".join(f"{fr.freq:g} Hz: {fr.fit_seconds / len(fr.converged) * 1e3:.1f} ms" for fr in res.freqs)
    lines += ["", f"Fit time per replication (vmapped batches, incl. compile of the first batch): {times}."]
    if figures:
        lines += [
            "",
            "![relative error against frequency](error_vs_freq.png)",
            "",
            "![boxplots](boxplots.png)",
            "",
            "![one replication's WV and fit](wv_fit.png)",
        ]
    return "\n".join(lines) + "\n"


def plot_error_vs_freq(res: StudyResult):
    params = res.study.parameters()
    sums = list(res.summaries().values())
    freqs = [fr.freq for fr in res.freqs]
    fig, axes = plt.subplots(1, len(params), figsize=(3.2 * len(params), 3.2), squeeze=False)
    for p, (ax, (_, label, name, _)) in enumerate(zip(axes[0], params, strict=True)):
        bias = [s[p].bias for s in sums]
        se = [2 * s[p].bias_se for s in sums]
        rmse = [s[p].rmse for s in sums]
        ax.errorbar(freqs, bias, yerr=se, fmt="o-", label="bias ± 2 SE", capsize=3)
        ax.plot(freqs, rmse, "s--", label="rel. RMSE")
        for f, s in zip(freqs, sums, strict=True):
            if not s[p].identifiable:
                ax.axvspan(f / 1.15, f * 1.15, color="0.85", zorder=0)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xscale("log")
        ax.set_xticks(freqs, [f"{f:g}" for f in freqs])
        ax.minorticks_off()
        ax.set_title(f"{label}.{name}")
        ax.set_xlabel("sampling frequency [Hz]")
    axes[0][0].set_ylabel("relative error")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{res.study.name}: relative error of the KF parameters (grey: not identifiable)")
    fig.tight_layout()
    return fig


def plot_boxplots(res: StudyResult):
    params = res.study.parameters()
    fig, axes = plt.subplots(1, len(params), figsize=(3.2 * len(params), 3.2), squeeze=False)
    for p, (ax, (_, label, name, truth)) in enumerate(zip(axes[0], params, strict=True)):
        data = [[v / truth - 1 for v in fr.estimates[p]] for fr in res.freqs]
        ax.boxplot(data, tick_labels=[f"{fr.freq:g}" for fr in res.freqs], showfliers=True, flierprops={"ms": 2})
        ax.axhline(0, color="k", lw=0.8)
        ax.set_title(f"{label}.{name}")
        ax.set_xlabel("Hz")
    axes[0][0].set_ylabel("relative error")
    fig.tight_layout()
    return fig


def plot_wv_fit(res: StudyResult):
    """Replication 0 at the middle frequency: empirical WV with its CI, the fit and its components."""
    from estimator import wavelet_variance
    from estimator.gmwm import fit

    from .study import simulate_batch

    st = res.study
    freq = st.freqs[len(st.freqs) // 2]
    n = st.n(freq)
    model = st.noise_model(freq)
    root = jax.random.fold_in(jax.random.key(st.seed), round(freq * 1000))
    x = simulate_batch(model, jax.random.fold_in(root, 0)[None], n, 0.0)[0]
    wv = wavelet_variance(x, **{k: v for k, v in st.estimator.items() if k in ("robust", "eff", "levels")})
    res1 = fit(wv, st.model, freq, **{k: v for k, v in st.estimator.items() if k not in ("robust", "eff", "levels")})
    tau = [float(t) / freq for t in wv.scales]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(tau, [float(v) for v in wv.ci_low], [float(v) for v in wv.ci_high], alpha=0.25, label="95% CI")
    ax.plot(tau, [float(v) for v in wv.nu2], "k.", label="empirical WV")
    ax.plot(tau, [float(v) for v in res1.theoretical_wv], "r-", label="GMWM fit")
    for kind, comp in zip(res1.kinds, res1.component_wv, strict=True):
        ax.plot(tau, [max(float(v), 1e-300) for v in comp], "--", lw=0.9, label=kind)
    ax.plot(tau, [float(v) for v in model.theoretical_wv(wv.scales)], ":", color="0.3", label="truth")
    ax.set_xscale("log")
    ax.set_yscale("log")
    lo = min(float(v) for v in wv.nu2)
    ax.set_ylim(lo / 30, None)
    ax.set_xlabel("scale tau [s]")
    ax.set_ylabel("wavelet variance")
    ax.set_title(f"{st.name}: one replication at {freq:g} Hz (N = {n:,})")
    ax.legend(fontsize=7)
    return fig


def write_report(res: StudyResult, out_dir: str | Path, *, figures: bool = True) -> Path:
    """Write the study's CSVs, summary and figures into ``out_dir/<name>/``; returns that folder."""
    folder = Path(out_dir) / res.study.name
    write_atomic(folder / "replications.csv", replications_csv(res))
    write_atomic(folder / "summary.csv", summary_csv(res))
    if figures:
        save_and_close(plot_error_vs_freq(res), folder / "error_vs_freq.png")
        save_and_close(plot_boxplots(res), folder / "boxplots.png")
        save_and_close(plot_wv_fit(res), folder / "wv_fit.png")
    write_atomic(folder / "summary.md", summary_markdown(res, figures))
    return folder
