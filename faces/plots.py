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
    ax.fill_between(x, [float(v) for v in wv.ci_low], [float(v) for v in wv.ci_high], alpha=0.25,
                    label="95% CI")
    ax.loglog(x, [float(v) for v in wv.nu2], "o-", ms=3, label="robust WV" if wv.robust else "classic WV")
    for label, theory in (fits or {}).items():
        ax.loglog(x, [float(v) for v in theory], "--", label=label)
    ax.set_xlabel("scale tau [s]" if freq else "scale tau [samples]")
    ax.set_ylabel("wavelet variance nu^2")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure_atomic(fig, path)
    plt.close(fig)
