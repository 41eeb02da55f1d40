"""One report layer: fits, intervals and selections as JSON objects and as table rows.

``gmwm fit`` / ``gmwm select`` (faces/), the web app (app/) and the validation reports all build
what they show from here, so that a number, an interval or a note reads the same everywhere:

- :func:`fit_object`: the JSON object of ``gmwm fit --json`` (:meth:`GMWMFit.to_dict`, the input's
  ``file`` and ``column``, then :func:`add_intervals`: ``"ci"`` / ``"estimated_ci"`` beside each
  component's ``kf`` / ``estimated`` and an ``"inference"`` block);
- :func:`fit_with_intervals`: the fit, its intervals (``asymptotic`` or ``bootstrap``) and that object;
- :func:`estimated_table`, :func:`kf_table`: the Summary tables (values as ``%.6e``, units with the
  signal's unit for ``◇``, boundary notes, intervals);
- :func:`ranking_table`, :func:`selection_kf_table`: the rows of ``gmwm select``;
- :func:`interval_text`: ``[lo, hi]``, ``[0, hi]`` (the one-sided interval of a term at its boundary,
  :mod:`estimator.boundary`), or ``[lo, inf)`` for an interval unbounded above (its upper bound beyond
  float64 is ``null`` in the JSON), or the text where there is none.

Pure Python on the JSON objects (plus the estimator's own calls in :func:`fit_with_intervals`):
no numpy, no web framework, no terminal.
"""

from __future__ import annotations

from collections.abc import Callable

from .criteria import price

BOUNDARY_NOTE = "at boundary: not supported by the data"
"""What a component at its boundary is called: the data cannot tell it from an absent one."""
AT_BOUNDARY = "n/a (at boundary)"
"""The interval text of a component at its boundary (it has no interval)."""
CI_METHODS = ("asymptotic", "bootstrap")


# ---------------------------------------------------------------------------------------------
# JSON objects


def add_intervals(obj: dict, intervals, extra: dict) -> dict:
    """Put ``"ci"`` (KF parameters) and ``"estimated_ci"`` beside each component's ``kf`` and
    ``estimated`` in the JSON object (``[lo, hi]``, ``[lo, null]`` when unbounded above, or null for
    a component at its boundary), and ``"inference": {"method", "level", **extra}``."""
    for comp, row in zip(obj["components"], intervals.table(), strict=True):
        comp["ci"] = {k: None if v is None else list(v) for k, v in row["kf"].items()}
        comp["estimated_ci"] = {k: None if v is None else list(v) for k, v in row["estimated"].items()}
    obj["inference"] = {"method": intervals.method, "level": intervals.level} | extra
    return obj


def fit_object(result, file: str = "", column=None, intervals=None, extra: dict | None = None, kf=None) -> dict:
    """The JSON object of ``gmwm fit --json``: the fit's, the input's ``file`` and ``column``, and
    the intervals when given (with ``extra`` in its ``"inference"`` block); ``kf``: the fit's KF
    table when already computed (see :meth:`estimator.gmwm.GMWMFit.to_dict`)."""
    obj = (result.to_dict() if kf is None else result.to_dict(kf=kf)) | {"file": file, "column": column}
    if intervals is not None:
        obj = add_intervals(obj, intervals, {} if extra is None else extra)
    return obj


def fit_with_intervals(
    values,
    model: str,
    freq: float,
    *,
    robust: bool = False,
    eff: float = 0.6,
    weighting: str = "diag",
    levels: int | None = None,
    ci: str | None = None,
    b: int = 100,
    seed: int = 0,
    file: str = "",
    column=None,
    progress: Callable[[str], None] = lambda s: None,
    fit=None,
):
    """The GMWM fit of ``values`` and its JSON object (:func:`fit_object`), with asymptotic or
    parametric-bootstrap (``b`` replications, ``seed``) intervals when ``ci`` asks for them.
    ``progress`` hears each stage. ``fit`` replaces :func:`estimator.gmwm.fit` (same arguments
    and result: the CLI passes its stored, pre-traced programs, ``faces.programs.fit``).
    Returns ``(result, obj)``."""
    if ci is not None and ci not in CI_METHODS:
        raise ValueError(f"intervals must be one of {CI_METHODS} or None, got {ci!r}")
    import jax.numpy as jnp

    if fit is None:
        from estimator.gmwm import fit

    result = fit(jnp.asarray(values), model, freq, robust=robust, eff=eff, weighting=weighting, levels=levels)
    if ci == "asymptotic":
        progress("delta-method intervals")
        from estimator.inference import asymptotic_intervals

        return result, fit_object(result, file, column, asymptotic_intervals(result))
    if ci == "bootstrap":
        progress(f"parametric bootstrap, {b} replications")
        from estimator.inference import bootstrap

        boot = bootstrap(result, seed, b)
        extra = {
            "B": b,
            "seed": seed,
            "bootstrap_p_value": float(boot.p_value),
            "converged": float(jnp.mean(boot.converged)),
        }
        return result, fit_object(result, file, column, boot.intervals, extra)
    return result, fit_object(result, file, column)


# ---------------------------------------------------------------------------------------------
# rows


def interval_text(ci, missing: str = AT_BOUNDARY) -> str:
    """``[lo, hi]`` (``%.4e``), ``[0, hi]`` for a lower bound of exactly 0, ``[lo, inf)`` where the
    upper bound is ``None`` (unbounded above),
    ``missing`` where there is no interval (``None``: a component at its boundary)."""
    if ci is None:
        return missing
    low = "[0" if ci[0] == 0.0 else f"[{ci[0]:.4e}"  # the one-sided [0, hi] of a term at its boundary
    return f"{low}, " + ("inf)" if ci[1] is None else f"{ci[1]:.4e}]")


def unit_text(units: dict, name: str, unit: str | None) -> str:
    """The unit of parameter ``name`` with the signal's unit in place of ``◇``."""
    return units[name].replace("◇", unit or "◇")


def term_labels(components: list) -> list[str]:
    """Each component's kind, numbered (``GM1``, ``GM2``) where its kind appears more than once;
    ``components`` are kinds or JSON components (with a ``"kind"``)."""
    kinds = [c["kind"] if isinstance(c, dict) else c for c in components]
    return [k + (str(kinds[: i + 1].count(k)) if kinds.count(k) > 1 else "") for i, k in enumerate(kinds)]


def ci_head(d: dict, with_method: bool = True) -> list[str]:
    """The interval column's header (``95% CI (asymptotic)``), or none when ``d`` has no intervals."""
    if "inference" not in d:
        return []
    inf = d["inference"]
    return [f"{inf['level']:.0%} CI" + (f" ({inf['method']})" if with_method else "")]


def estimated_table(
    d: dict, *, numbered: bool = False, note_column: bool = False, with_method: bool = True
) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the estimated (discrete) parameters of a fit's JSON object ``d``: term,
    parameter, value, interval (when computed); a component at its boundary is noted on its first
    row, after the value (``(at boundary: not supported by the data)``) or, with ``note_column``,
    as ``at boundary`` in a last column (the app, whose page explains it under the table)."""
    has_ci = "inference" in d
    labels = term_labels(d["components"]) if numbered else [c["kind"] for c in d["components"]]
    rows = []
    for term, c in zip(labels, d["components"], strict=True):
        note = ("at boundary" if note_column else f" ({BOUNDARY_NOTE})") if c["at_boundary"] else ""
        for name, value in c["estimated"].items():
            ci = [interval_text(c["estimated_ci"][name])] if has_ci else []
            if note_column:
                rows.append([term, name, f"{value:.6e}"] + ci + [note])
            else:
                rows.append([term, name, f"{value:.6e}" + note] + ci)
            note = ""
    return ["term", "parameter", "value", *ci_head(d, with_method)] + (["note"] if note_column else []), rows


def kf_table(
    d: dict, unit: str | None, *, numbered: bool = False, with_method: bool = True
) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the Kalman-filter table of a fit's JSON object ``d``: term, parameter,
    value, interval (when computed), unit."""
    has_ci = "inference" in d
    labels = term_labels(d["components"]) if numbered else [c["kind"] for c in d["components"]]
    rows = []
    for term, c in zip(labels, d["components"], strict=True):
        for name, value in c["kf"].items():
            rows.append(
                [term, name, f"{value:.6e}"]
                + ([interval_text(c["ci"][name])] if has_ci else [])
                + [unit_text(c["units"], name, unit)]
            )
    return ["term", "parameter", "value", *ci_head(d, with_method), "unit"], rows


def p_value_text(p) -> str:
    return "n/a" if p is None else format(p, ".4g")


def gof_text(d: dict, sentence: bool = False) -> str:
    """The goodness of fit of a fit's JSON object: objective, degrees of freedom, p-value,
    convergence; ``sentence`` gives the app's form (with the intervals' method), else the CLI's line."""
    conv = f"{'converged' if d['converged'] else 'NOT converged'} in {d['num_steps']} steps"
    if not sentence:
        return (
            f"objective {d['objective']:.4f} on {d['dof']} degrees of freedom (J = {d['levels']}, "
            f"{d['weighting']} weighting), goodness-of-fit p-value {p_value_text(d['p_value'])}; {conv}"
        )
    text = (
        f"Objective {d['objective']:.4f} on {d['dof']} degrees of freedom (J = {d['levels']}, {d['weighting']} "
        f"weighting); goodness-of-fit p-value {p_value_text(d['p_value'])}; {conv}."
    )
    line = inference_text(d)
    return text + (f" {line[0].upper()}{line[1:]}." if line else "")


def inference_text(d: dict) -> str:
    """How the intervals of a fit's JSON object were computed ("" without intervals)."""
    inf = d.get("inference")
    if not inf:
        return ""
    if "B" in inf:
        return (
            f"parametric bootstrap: B = {inf['B']} replications ({inf['converged']:.0%} converged), "
            f"bootstrap goodness-of-fit p-value {inf['bootstrap_p_value']:.4g}"
        )
    return "intervals by the delta method from the GMWM sandwich covariance, on the log scale"


def fit_header(d: dict) -> str:
    return f"GMWM fit of {d['model']} at {d['freq']:g} Hz, N = {d['n']}, {'robust' if d['robust'] else 'classic'} WV"


def ranking_table(d: dict) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the ranking of a ``gmwm select`` JSON object, best first."""
    rows = []
    for r in d["ranking"]:
        note = "a component at its boundary" if r["degenerate"] else ""
        if r.get("white_in_disguise"):  # estimator.chain: a GM faster than two samples is white noise
            note = (note + "; " if note else "") + "GM tau < 2 dt: white noise in disguise, not eligible"
        if r.get("rw_in_disguise"):  # estimator.criteria.rw_in_disguise: a GM the recording cannot tell from an RW
            note = (note + "; " if note else "") + "GM tau > T / 26: random walk in disguise, ranked after"
        rows.append(
            [
                str(r["rank"]),
                r["model"],
                str(r["n_params"]),
                f"{r['wic']:.3f}",
                f"{r['objective']:.3f}",
                f"{r['penalty']:.3f}",
                p_value_text(r["p_value"]),
                note,
            ]
        )
    return ["rank", "model", "p", "WIC", "objective", "penalty", "p-value", "note"], rows


def selection_kf_table(r: dict, unit: str | None) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the KF table, with asymptotic intervals, of one ranked model ``r``."""
    rows = []
    for c in r["components"]:
        edge = " (at boundary)" if c["at_boundary"] else ""
        for name, value in c["kf"].items():
            rows.append(
                [
                    c["kind"] + edge,
                    name,
                    f"{value:.6e}",
                    interval_text(c["ci"][name], "n/a"),
                    unit_text(c["units"], name, unit),
                ]
            )
            edge = ""
    return ["term", "KF", "value", "95% CI (asymptotic)", "unit"], rows


def selection_header(d: dict) -> str:
    head = (
        f"Model selection at {d['freq']:g} Hz, N = {d['n']}, J = {d['levels']}, {d['weighting']} weighting, "
        f"{'robust' if d['robust'] else 'classic'} WV: {len(d['ranking'])} candidates fitted as sub-models of "
        f"{d['union']}; "
    )
    if d["criterion"] in ("hq", "bic"):  # estimator.criteria: Q + c(N) optimism / 2
        c = "2 log log N" if d["criterion"] == "hq" else "log N"
        return head + (
            f"criterion ({d['criterion']}, column WIC) = objective + c optimism / 2, c = {c} = "
            f"{price(d['criterion'], d['n']):.3f}"
        )
    crit = "bootstrap" if d["criterion"] == "bootstrap" else "asymptotic"
    return head + f"WIC = objective + optimism ({crit}" + (f", B = {d['B']}" if d["B"] else "") + ")"


def ranked_model_line(r: dict) -> str:
    return (
        f"#{r['rank']} {r['model']}: WIC {r['wic']:.3f}, objective {r['objective']:.3f}, "
        f"p-value {p_value_text(r['p_value'])}"
    )


def fit_through_chain(
    values,
    model: str,
    freq: float,
    *,
    chain=None,
    scales=None,
    spec: str | None = None,
    ci: str | None = None,
    robust: bool = False,
    eff: float = 0.6,
    weighting: str = "diag",
    levels: int | None = None,
    file: str = "",
    column=None,
):
    """``(result, obj)`` of a fit through a declared signal chain and/or over the levels ``scales``
    (:mod:`estimator.chain`), shared by ``gmwm fit --chain`` and the app: the object of
    :func:`fit_object` plus ``scales`` (the levels fitted), ``chain`` (the operator's description and
    the ``spec`` it came from) and asymptotic intervals through the chain when ``ci``. The bootstrap
    is refused: its replications would be drawn without the chain."""
    import jax.numpy as jnp

    from .chain import chain_layout
    from .gmwm import fit
    from .inference import asymptotic_intervals

    if ci not in (None, "asymptotic"):
        raise ValueError(f"intervals {ci!r} are not available with a chain or a scale range: use asymptotic")
    result = fit(
        jnp.asarray(values),
        model,
        freq,
        robust=robust,
        eff=eff,
        weighting=weighting,
        levels=levels,
        chain=chain,
        scales=scales,
    )
    obj = result.to_dict() | {"file": file, "column": column}
    j0 = int(round(float(jnp.log2(result.wv.scales[0]))))
    obj["scales"] = [j0, j0 + result.wv.levels - 1]
    if chain is not None:
        obj["chain"] = chain.describe() | {"spec": str(spec)}
    if ci == "asymptotic":
        layout = chain_layout(model, freq, chain, obj["scales"][0])
        obj = add_intervals(obj, asymptotic_intervals(result, layout=layout), {})
    return result, obj
