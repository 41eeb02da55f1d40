"""Figures (matplotlib, imported only when a plot is asked for)."""

from __future__ import annotations


def plot_wv(wv, path, *, freq=None, title="", fits=None):
    """Log-log wavelet variance with its 95% CI band, like the application's first tab.
    ``fits``: optional mapping label -> theoretical WV at ``wv.scales`` to overlay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from faces.io import save_figure_atomic

    x = [float(t) / freq for t in wv.scales] if freq else [float(t) for t in wv.scales]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.fill_between(x, [float(v) for v in wv.ci_low], [float(v) for v in wv.ci_high], alpha=0.25, label="95% CI")
    ax.loglog(x, [float(v) for v in wv.nu2], "o-", ms=3, label="robust WV" if wv.robust else "classic WV")
    for i, (label, theory) in enumerate((fits or {}).items()):
        ax.loglog(x, [float(v) for v in theory], "-" if i == 0 else ":", lw=2 if i == 0 else 1.2, label=label)
    lows = [float(v) for v in wv.ci_low if float(v) > 0]
    if fits and lows:  # component curves far below the data would squash the plot
        ax.set_ylim(bottom=min(lows) / 10)
    ax.set_xlabel("scale tau [s]" if freq else "scale tau [samples]")
    ax.set_ylabel("wavelet variance nu^2")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure_atomic(fig, path)
    plt.close(fig)


def plot_fit(result, path, *, title=""):
    """The empirical WV with its CI band, the fitted WV and each component's contribution."""
    fits = {f"fit {'+'.join(result.kinds)}": result.theoretical_wv}
    counts: dict[str, int] = {}
    for kind, comp in zip(result.kinds, result.component_wv, strict=True):
        counts[kind] = counts.get(kind, 0) + 1
        label = f"{kind}{counts[kind]}" if result.kinds.count(kind) > 1 else kind
        fits[label] = comp
    plot_wv(result.wv, path, freq=float(result.freq), title=title, fits=fits)
