"""The fit table of ``gmwm run``: each KF parameter's truth, estimate, error, 95% interval and
whether the default recording can identify it at all (issue 17).

A parameter whose Cramér-Rao relative SD at the recording's length exceeds
:data:`estimator.crlb.NOT_IDENTIFIABLE_REL_SD` (50%) cannot be recovered by any estimator from that
recording; its error (often -100%: a term driven to its boundary) is marked so, instead of reading as
a failure of the estimator. The bound is that of the true model (``gmwm run`` knows the truth), the
interval the fit's asymptotic one (``[0, upper]`` for a term at its boundary, :mod:`estimator.boundary`).
"""

from __future__ import annotations

NOT_IDENTIFIABLE = "not identifiable at this length"
HEADERS = ["term", "KF", "true", "estimated", "error", "95% CI", "CRLB rel. SD", "note", "unit"]


def fit_rows(res, model, freq: float, n: int, unit: str) -> tuple[list[list[str]], list[str]]:
    """Rows of the fit table and the notes printed under it (``res`` the GMWM fit of ``model``'s
    series of ``n`` samples at ``freq`` Hz)."""
    from estimator.crlb import NOT_IDENTIFIABLE_REL_SD, crlb, kf_names
    from estimator.inference import asymptotic_intervals
    from estimator.layout import layout_of
    from estimator.report import interval_text

    bound = crlb(model, freq, n)
    rel = {key: float(v) for key, v in zip(kf_names(layout_of(model.kinds)), bound.kf_rel_sd.tolist(), strict=True)}
    ci = asymptotic_intervals(res).table()
    rows, flagged = [], []
    truth = model.to_continuous(freq)
    for i, (comp, true_kf, est_kf) in enumerate(zip(res.model.components, truth, res.kf(), strict=True)):
        for key, value in true_kf.items():
            est = float(est_kf[key])
            r = rel[(i, key)]
            note = ""
            if r > NOT_IDENTIFIABLE_REL_SD:
                note = NOT_IDENTIFIABLE
                flagged.append(f"{comp.kind}.{key}")
            elif bool(res.at_boundary[i]):
                note = "at boundary"
            rows.append(
                [
                    comp.kind,
                    key,
                    f"{float(value):.5g}",
                    f"{est:.5g}",
                    f"{est / float(value) - 1:+.1%}",
                    interval_text(ci[i]["kf"][key], "n/a"),
                    f"{r:.1%}",
                    note,
                    comp.kf_units[key].replace("◇", unit),
                ]
            )
    notes = []
    if flagged:
        notes.append(
            f"{', '.join(flagged)}: {NOT_IDENTIFIABLE} (N = {n} at {freq:g} Hz): a Cramér-Rao relative SD above "
            f"{NOT_IDENTIFIABLE_REL_SD:.0%}, so no estimator can recover it from this recording; an error near -100% "
            "there is the term driven to its boundary, not a failure of the fit ('gmwm plan' gives the length needed)."
        )
    if any(bool(b) for b in res.at_boundary):
        notes.append("at boundary: the data do not support the term; its 95% CI is one-sided, [0, upper].")
    return rows, notes
