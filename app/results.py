"""Fits and what the Summary tab shows and downloads, free of any web framework.

The JSON object is exactly ``gmwm fit --json``'s and the tables are its rows: both come from the
one report layer, :mod:`estimator.report` (same reader, same fit, same intervals), so the page, its
downloads and the command agree digit for digit. Values are shown as ``gmwm fit`` prints them
(``%.6e``); the model boxes are the registered processes (:data:`sim.imu_models.PROCESSES`).
"""

from __future__ import annotations

import csv
import io
import json
import math

from estimator import report

MAX_REPEAT = 5
"""The most copies of a repeatable process (GM) the app's count field allows."""


def components() -> tuple[str, ...]:
    """The model boxes in the model string's order (the README's ``WN+QN+GM+GM+RW+DR``, whatever
    order the boxes were ticked in): the registered kinds."""
    from sim.imu_models import PROCESSES

    return tuple(PROCESSES)


def repeatable() -> tuple[str, ...]:
    """The kinds that the count field repeats (GM)."""
    from sim.imu_models import PROCESSES

    return tuple(k for k, c in PROCESSES.items() if c.repeatable)


def model_boxes() -> dict[str, str]:
    """The choices of the model checkbox group: ``{kind: label}``, one per registered process."""
    return {k: k for k in components()}


def model_string(terms: list[str] | tuple[str, ...], gm_count: int = 1) -> str:
    """``WN+GM+GM+RW`` from the ticked terms (each repeatable kind, GM, repeated ``gm_count``
    times, 1 to :data:`MAX_REPEAT`)."""
    kinds = components()
    if not terms:
        raise ValueError(f"tick at least one model component ({', '.join(kinds)})")
    bad = [t for t in terms if t not in kinds]
    if bad:
        raise ValueError(f"unknown model component {bad[0]!r}")
    rep = repeatable()
    for t in rep:
        if t in terms and not (isinstance(gm_count, int) and 1 <= gm_count <= MAX_REPEAT):
            raise ValueError(f"the number of {t} terms must be 1 to {MAX_REPEAT}, got {gm_count!r}")
    out: list[str] = []
    for t in kinds:
        if t in terms:
            out += [t] * (gm_count if t in rep else 1)
    return "+".join(out)


def run_fit(
    values,
    model: str,
    freq: float,
    *,
    B: int | None = None,
    chain=None,
    scales: str | None = None,
    chain_spec: str | None = None,
    **options,
):
    """The GMWM fit and its JSON object (``gmwm fit --json``'s, with intervals when ``ci``):
    :func:`estimator.report.fit_with_intervals`, to which ``options`` go as they are (its keywords
    and defaults: ``robust``, ``eff``, ``weighting``, ``ci``, ``b``, ``seed``, ``file``, ``column``,
    ``progress``, ...; ``B`` is the page's name for ``b``, the bootstrap's replications). With a
    ``chain`` (from :func:`resolve_chain`) and/or ``scales`` ("JMIN:JMAX"),
    :func:`estimator.report.fit_through_chain`, as ``gmwm fit --chain --scales``, with the options it
    takes (not the bootstrap's ``b``, ``seed``, nor ``progress``: it refuses the bootstrap).
    ``progress`` hears each stage, so that the page can say where a long fit is."""
    if not (freq and freq > 0 and math.isfinite(freq)):
        raise ValueError(f"the sampling frequency must be a finite number of Hz > 0, got {freq!r}")
    from sim.imu_models import parse_model

    parse_model(model)
    if B is not None:
        options["b"] = B
    progress = options.get("progress") or (lambda s: None)
    progress("compiling and fitting (the first fit of a model compiles for 15-60 s; later ones reuse the cache)")
    if chain is not None or scales:
        plain_only = _keywords(report.fit_with_intervals) - _keywords(report.fit_through_chain)
        chained = {k: v for k, v in options.items() if k not in plain_only}
        result, obj = report.fit_through_chain(
            values, model, freq, chain=chain, scales=scales or None, spec=chain_spec, **chained
        )
    else:
        result, obj = report.fit_with_intervals(values, model, freq, **options)
    progress("plotting")
    return result, obj


def _keywords(fn) -> set[str]:
    """The keyword-only parameters of ``fn``."""
    import inspect

    return {n for n, p in inspect.signature(fn).parameters.items() if p.kind is p.KEYWORD_ONLY}


def _ci(ci) -> str:
    """An interval as ``gmwm fit`` prints it: ``[lo, hi]``, ``[lo, inf)``, or the boundary note."""
    return report.interval_text(ci)


def tables(d: dict, unit: str) -> tuple[list[str], list[list[str]], list[str], list[list[str]]]:
    """Headers and rows of the two Summary tables (estimated parameters; KF parameters with units),
    formatted as ``gmwm fit`` prints them (the method of the intervals is named by :func:`gof_text`;
    a repeated kind is numbered, GM1, GM2; the boundary note has its own narrow column)."""
    eh, est = report.estimated_table(d, numbered=True, note_column=True, with_method=False)
    kh, kf = report.kf_table(d, unit, numbered=True, with_method=False)
    return eh, est, kh, kf


def gof_text(d: dict) -> str:
    return report.gof_text(d, sentence=True)


def kf_csv(d: dict, unit: str) -> str:
    """The KF table as CSV, full precision (``repr`` of the float), with the interval bounds when computed."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    has_ci = "inference" in d
    w.writerow(["term", "parameter", "value", "unit"] + (["ci_low", "ci_high"] if has_ci else []))
    for c in d["components"]:
        for name, value in c["kf"].items():
            ci = c["ci"][name] if has_ci else None
            w.writerow(
                [c["kind"], name, repr(value), c["units"][name].replace("◇", unit or "◇")]
                + (["" if ci is None else repr(ci[0]), "" if ci is None else repr(ci[1])] if has_ci else [])
            )
    return buf.getvalue()


def kf_json(d: dict) -> str:
    return json.dumps(d, indent=1, allow_nan=False, ensure_ascii=False) + "\n"


def sensor_of(column: str | None) -> str | None:
    """``gyroscope`` or ``accelerometer`` from a channel name (``gyro_x``, ``accel_z``, ``acc1``, ``gyr``...)."""
    c = (column or "").lower()
    if c.startswith("gyr") or "gyro" in c:
        return "gyroscope"
    if c.startswith("acc"):
        return "accelerometer"
    return None


def kalibr_terms(d: dict) -> tuple[float | None, float | None, str]:
    """(noise density, random walk, how) of one fit, in Kalibr's sense.

    Noise density is the WN ``sqrt_q`` [◇/√Hz]. Random walk is the RW ``sqrt_q`` [◇/√s = ◇/(s√Hz)];
    a model without RW uses its GM term of longest correlation time instead (over scales well below
    tau a Gauss-Markov process with intensity q grows like a random walk of the same q), and says so.
    """
    wn = [c for c in d["components"] if c["kind"] == "WN"]
    rw = [c for c in d["components"] if c["kind"] == "RW"]
    gm = [c for c in d["components"] if c["kind"] == "GM"]
    nd = wn[0]["kf"]["sqrt_q"] if wn else None
    how = "noise density = WN sqrt_q" if wn else "no WN term: noise density missing"
    if rw:
        walk, how = rw[0]["kf"]["sqrt_q"], how + "; random walk = RW sqrt_q"
    elif gm:
        g = max(gm, key=lambda c: c["kf"]["tau"])
        walk = g["kf"]["sqrt_q"]
        how += f"; no RW term: random walk = sqrt_q of the GM term with tau = {g['kf']['tau']:.4g} s"
    else:
        walk, how = None, how + "; no RW or GM term: random walk missing"
    return nd, walk, how


def kalibr_yaml(fits: dict[str, dict], freq: float | None) -> str:
    """A Kalibr-style ``imu.yaml`` from the latest fit of a gyroscope and of an accelerometer channel
    (``fits`` maps ``gyroscope``/``accelerometer`` to a fit's JSON object); a sensor not fitted yet is
    written as ``null`` so that the file never claims a number nobody estimated."""

    def num(v):
        return "null" if v is None else repr(float(v))

    lines = ["# Kalibr IMU noise parameters from GMWM fits (gmwm app); continuous-time, SI units of the data."]
    values = {}
    for sensor, key, unit_nd, unit_rw in (
        ("accelerometer", "accelerometer", "m/s^2/sqrt(Hz)", "m/s^3/sqrt(Hz)"),
        ("gyroscope", "gyroscope", "rad/s/sqrt(Hz)", "rad/s^2/sqrt(Hz)"),
    ):
        d = fits.get(sensor)
        if d is None:
            values[key] = (None, None, f"{sensor}: not fitted", unit_nd, unit_rw)
        else:
            nd, rw, how = kalibr_terms(d)
            values[key] = (
                nd,
                rw,
                f"{sensor}: {d.get('column')} of {d.get('file')}, model {d['model']}: {how}",
                unit_nd,
                unit_rw,
            )
    for key, (nd, rw, how, unit_nd, unit_rw) in values.items():
        lines.append(f"# {how}")
        lines.append(f"{key}_noise_density: {num(nd)}  # [{unit_nd}] white noise")
        lines.append(f"{key}_random_walk: {num(rw)}  # [{unit_rw}] bias diffusion")
    lines.append("rostopic: /imu0")
    lines.append(f"update_rate: {num(freq)}  # [Hz]")
    return "\n".join(lines) + "\n"


NO_CHAIN = "none"
TRUTH_CHAIN = "truth.json of this dataset"


def chain_choices(folder=None) -> dict[str, str]:
    """The app's chain choice: none, each library grade that declares a chain, and the dataset's own
    ``truth.json`` when the data come from a dataset folder whose truth records a chain."""
    import json
    from pathlib import Path

    from sim.imu_spec import CHANNELS, library_grades, load_spec

    out = {NO_CHAIN: "none (the processes as sampled)"}
    for name in library_grades():
        spec = load_spec(name)
        if any(spec.channel(c).chain is not None for c in CHANNELS):
            out[name] = f"library grade {name}"
    if folder is not None and (Path(folder) / "truth.json").is_file():
        try:
            channels = json.loads((Path(folder) / "truth.json").read_text()).get("channels", {})
        except (OSError, ValueError):
            channels = {}
        if any(isinstance(v, dict) and "chain" in v for v in channels.values()):
            out[str(Path(folder) / "truth.json")] = TRUTH_CHAIN
    return out


def resolve_chain(
    choice: str | None, column: str | None, freq: float, scales: str | None = None, ci=None, n: int | None = None
):
    """The checked chain operator (or None) and scale range of the app's fit, before any work:
    the same checks and messages as ``gmwm fit --chain --scales`` (a decimation that does not divide,
    a channel without a chain, a malformed range, the bootstrap refused). The range is checked
    against the WV's levels of ``n`` samples (``floor(log2 n) - 1``, the fit's default) when the
    length is given, as the CLI does once the file is read; without ``n``, only its syntax
    (:func:`estimator.chain.check_scales_syntax`)."""
    from estimator.chain import as_operator, check_scales_syntax, load_chain, parse_scales
    from estimator.wavelet_variance import check_levels

    scales = (scales or "").strip() or None
    chain = None
    if choice and choice != NO_CHAIN:
        chain = as_operator(load_chain(choice, column), freq)
    if scales is not None:
        check_scales_syntax(scales)
        if n is not None:
            parse_scales(scales, check_levels(int(n), None))
    if (chain is not None or scales is not None) and ci == "bootstrap":
        raise ValueError("bootstrap intervals are not available with a chain or a scale range: choose asymptotic")
    return chain, scales
