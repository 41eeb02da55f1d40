"""Monte Carlo recovery studies: inject known continuous-time noise, estimate it, and measure how
well the Kalman-filter parameters come back at every sampling frequency.

A study is a small TOML or YAML file::

    name = "gyro-mems"
    description = "..."
    scene = "static_bench"        # the true signal under the noise (one physics run serves all reps)
    channel = "gyro_x"
    freqs = [50, 100, 200, 400, 1000]
    duration = 3600.0             # s per recording (or: samples = 65536, the same N at every rate)
    replications = 200
    seed = 0
    terms = [{kind = "WN", sqrt_q = 4.4e-5}, {kind = "GM", sqrt_q = 1e-6, tau = 100.0},
             {kind = "RW", sqrt_q = 2e-7}]
    [estimator]                   # passed to estimator.gmwm.fit_many
    weighting = "diag"            # robust, eff, levels, n_starts, max_steps also

For each frequency, ``replications`` recordings are simulated (the channel's true signal plus the
noise, vmapped over keys ``fold_in(key(seed), rep)``, in batches of bounded memory), fitted by
:func:`estimator.gmwm.fit_many`, and converted to the KF table at that frequency. Per parameter
(relative error ``e_r = theta_r / theta - 1`` over replications ``r``):

    bias = mean(e),  SE(bias) = sd(e) / sqrt(R)
    rel. RMSE = sqrt(mean(e^2)),  SE(RMSE) = sd(e^2) / (2 RMSE sqrt(R))   (delta method)

The recovery check passes at a frequency when ``|bias| <= 3 SE(bias) + RMSE^2 / 2``: the second
term is the second-order bias that any consistent estimator of a positive parameter has at a
finite length (``E[theta exp(eps)] / theta - 1 ~ Var(eps) / 2``). A parameter is *not
identifiable* at a rate and length when its relative RMSE exceeds ``IDENTIFIABLE_RMSE``, or its
component is at its boundary in more than ``BOUNDARY_SHARE`` of the replications, or fewer than
``MIN_CONVERGED`` of the fits converged; such parameters are reported as such, not as failures.
The continuous estimates agree across frequencies when, for every pair of identifiable
frequencies, the difference of mean relative errors is within 3 combined SEs plus both allowances.

Results are data first (:func:`run_study` returns a :class:`StudyResult`, :mod:`validation.report`
writes the CSV, Markdown and figures). Each finished frequency is checkpointed to
``<out>/<name>/partial/``, so an interrupted run resumes without redoing it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
from tqdm.auto import tqdm

from estimator.gmwm import fit_many
from estimator.inference import asymptotic_intervals, link_names
from estimator.layout import layout_of
from estimator.report import term_labels
from sim.files import read_config, write_atomic
from sim.imu_models import PROCESSES, NoiseModel
from sim.imu_spec import CHANNELS, parse_terms
from sim.scene import load_scene
from sim.signals import true_signals

STUDIES_DIR = Path(__file__).resolve().parent / "studies"
IDENTIFIABLE_RMSE = 0.5
BOUNDARY_SHARE = 0.1
MIN_CONVERGED = 0.95
BATCH_ELEMENTS = 1 << 23
"""Samples per simulated batch (replications x N): bounds the memory of one vmapped fit."""
ESTIMATOR_KEYS = {"robust", "eff", "weighting", "levels", "n_starts", "max_steps", "rtol"}


@dataclass(frozen=True)
class Study:
    """A parsed study configuration (see the module docstring)."""

    name: str
    description: str
    scene: str
    channel: str
    freqs: tuple[float, ...]
    duration: float | None
    samples: int | None
    replications: int
    seed: int
    terms: tuple[tuple[str, dict[str, float]], ...]
    estimator: dict = field(default_factory=dict)
    intervals: bool = True
    """Compute each replication's 95% asymptotic (delta-method) intervals and report their coverage."""
    origin: str = "<dict>"

    @property
    def model(self) -> str:
        return "+".join(k for k, _ in self.terms)

    def n(self, freq: float) -> int:
        return self.samples if self.samples is not None else round(self.duration * freq)

    def noise_model(self, freq: float) -> NoiseModel:
        return NoiseModel.from_continuous(self.model, [p for _, p in self.terms], freq)

    def ordered_terms(self) -> list[tuple[str, dict[str, float]]]:
        """The terms in the fitted model's canonical order: the registry's order of kinds, GM terms
        by increasing correlation time (as the estimator reports them)."""
        order = list(PROCESSES)
        return sorted(self.terms, key=lambda t: (order.index(t[0]), t[1].get("tau", 0.0)))

    def parameters(self) -> list[tuple[int, str, str, float]]:
        """(component index, kind, KF name, true value) in the fitted model's canonical order
        (:meth:`ordered_terms`)."""
        terms = self.ordered_terms()
        out = []
        labels = term_labels([k for k, _ in terms])  # GM1, GM2 where a kind repeats: the reports' labels
        for i, ((_, params), label) in enumerate(zip(terms, labels, strict=True)):
            for name in sorted(params, key=lambda s: (s != "sqrt_q", s)):
                out.append((i, label, name, float(params[name])))
        return out


def study_from_dict(raw: dict, origin: str = "<dict>") -> Study:
    """Validate a study; errors name the bad entry."""
    known = {
        "name",
        "description",
        "scene",
        "channel",
        "freqs",
        "duration",
        "samples",
        "replications",
        "seed",
        "terms",
        "estimator",
        "intervals",
    }
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"{origin}: unknown key {unknown[0]!r}; expected some of {', '.join(sorted(known))}")
    for key in ("name", "freqs", "replications", "terms"):
        if key not in raw:
            raise ValueError(f"{origin}: missing {key!r}")
    freqs = raw["freqs"]
    if not isinstance(freqs, list) or not freqs:
        raise ValueError(f"{origin}: freqs must be a non-empty list of sampling frequencies (Hz), got {freqs!r}")
    for f in freqs:
        if isinstance(f, bool) or not isinstance(f, int | float) or not (0 < f < math.inf):
            raise ValueError(f"{origin}: freqs: {f!r} is not a positive, finite frequency in Hz")
    duration, samples = raw.get("duration"), raw.get("samples")
    if (duration is None) == (samples is None):
        raise ValueError(f"{origin}: give exactly one of duration (s) or samples (per recording)")
    if duration is not None and not (isinstance(duration, int | float) and 0 < duration < math.inf):
        raise ValueError(f"{origin}: duration must be a positive number of seconds, got {duration!r}")
    if samples is not None and not (isinstance(samples, int) and samples >= 64):
        raise ValueError(f"{origin}: samples must be an integer >= 64, got {samples!r}")
    reps = raw["replications"]
    if not isinstance(reps, int) or reps < 2:
        raise ValueError(f"{origin}: replications must be an integer >= 2, got {reps!r}")
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{origin}: seed must be a non-negative integer, got {seed!r}")
    channel = raw.get("channel", "gyro_x")
    if channel not in CHANNELS:
        raise ValueError(f"{origin}: channel {channel!r} is not one of {', '.join(CHANNELS)}")
    terms = parse_terms({"terms": raw["terms"]}, f"{origin}: terms")
    if not terms:
        raise ValueError(f"{origin}: terms must name at least one noise process")
    for kind, params in terms:
        if any(v == 0 for v in params.values()):
            raise ValueError(
                f"{origin}: terms: {kind} has a zero parameter {params}; a recovery study needs a "
                "non-zero truth (drop the term instead)"
            )
    est = dict(raw.get("estimator", {}))
    bad = sorted(set(est) - ESTIMATOR_KEYS)
    if bad:
        raise ValueError(f"{origin}: estimator: unknown setting {bad[0]!r}; expected some of {sorted(ESTIMATOR_KEYS)}")
    return Study(
        name=str(raw["name"]),
        description=str(raw.get("description", "")),
        scene=str(raw.get("scene", "static_bench")),
        channel=channel,
        freqs=tuple(float(f) for f in freqs),
        duration=None if duration is None else float(duration),
        samples=samples,
        replications=reps,
        seed=seed,
        terms=terms,
        estimator=est,
        intervals=bool(raw.get("intervals", True)),
        origin=origin,
    )


def load_study(path_or_name: str | Path) -> Study:
    """A study from a .toml/.yaml file, or a shipped study (``validation/studies/NAME.toml``) by name."""
    path = Path(path_or_name)
    if path.suffix.lower() not in (".toml", ".yaml", ".yml"):
        shipped = STUDIES_DIR / f"{path_or_name}.toml"
        if not shipped.is_file():
            names = ", ".join(sorted(p.stem for p in STUDIES_DIR.glob("*.toml")))
            raise ValueError(f"unknown study {str(path_or_name)!r}: not a .toml/.yaml file nor a shipped study ({names})")
        path = shipped
    if not path.is_file():
        raise FileNotFoundError(f"study file {path} does not exist")
    raw = read_config(path)
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a study is a table of settings")
    return study_from_dict(raw, origin=str(path))


@eqx.filter_jit
def simulate_batch(model: NoiseModel, keys, n: int, clean):
    """``model.simulate(k, n) + clean`` for every key of ``keys``: the (R, n) replications of a study."""
    return jax.vmap(lambda k: model.simulate(k, n) + clean)(keys)


@dataclass(frozen=True)
class FreqResult:
    """One frequency: every replication's KF estimates (``estimates[p][r]``) and fit status."""

    freq: float
    n: int
    estimates: list[list[float]]
    converged: list[bool]
    at_boundary: list[list[bool]]
    objective: list[float]
    fit_seconds: float
    ci_low: list[list[float]] | None = None
    """Per parameter and replication, the 95% asymptotic interval (NaN: none, the component is at
    its boundary); ``None`` when the study does not compute intervals."""
    ci_high: list[list[float]] | None = None

    def to_json(self) -> dict:
        return self.__dict__.copy()


def run_frequency(
    study: Study, freq: float, *, progress: bool = False, mesh=None, batch_elements: int = BATCH_ELEMENTS
) -> FreqResult:
    """Simulate and fit all replications at one frequency (see the module docstring). With a
    ``mesh`` (:func:`validation.distributed.replication_mesh`) the replications of a batch are
    sharded over its devices, across processes too; the results are the same. A batch holds at
    most ``batch_elements`` samples (replications x N; larger suits a GPU's memory); replication
    r always draws from ``fold_in(root, r)``, so the batching does not change the results (beyond
    the order of floating-point reductions: the estimates agree to the solver's tolerance)."""
    import time

    from . import distributed

    n = study.n(freq)
    model = study.noise_model(freq)
    scene = load_scene(study.scene)
    signal = true_signals(scene, freq, n)
    c = CHANNELS.index(study.channel)
    clean = jnp.asarray(signal.values[0, :, c])  # length 1 when constant: broadcast in the sum
    params = study.parameters()
    kf_index = {key: col for col, key in enumerate(link_names(layout_of(study.model))[1])}
    most = max(1, min(study.replications, batch_elements // n))
    batch = -(-study.replications // -(-study.replications // most))  # equal batches: little padding
    if mesh is not None:
        batch = -(-batch // mesh.size) * mesh.size  # every device gets the same number of rows
    root = jax.random.fold_in(jax.random.key(study.seed), round(freq * 1000))
    estimates = [[] for _ in params]
    lows, highs = [[] for _ in params], [[] for _ in params]
    converged, boundary, objective = [], [], []
    t_fit = 0.0
    with tqdm(total=study.replications, disable=not progress, desc=f"{study.name} {freq:g} Hz", unit="rep") as bar:
        for start in range(0, study.replications, batch):
            size = min(batch, study.replications - start)
            lo, hi = (0, batch) if mesh is None else distributed.local_block(batch)
            keys = jax.vmap(lambda r: jax.random.fold_in(root, r))(jnp.arange(start + lo, start + hi))
            xs = simulate_batch(model, keys, n, clean)
            if mesh is not None:
                xs = distributed.shard_rows(xs, mesh)
            t0 = time.perf_counter()
            res = fit_many(xs, study.model, freq, **study.estimator)
            kf, conv, edge, obj = res.kf(), res.converged, res.at_boundary, res.objective
            ci = (None, None)
            if study.intervals:
                iv = asymptotic_intervals(res)
                ci = (iv.kf_low, iv.kf_high)
            if mesh is not None:
                kf, conv, edge, obj, ci = distributed.gather_rows((kf, conv, edge, obj, ci))
            jax.block_until_ready(kf)
            t_fit += time.perf_counter() - t0
            for p, (i, _, name, _) in enumerate(params):
                estimates[p].extend(float(v) for v in kf[i][name][:size])
                if study.intervals:
                    col = kf_index[(i, name)]
                    lows[p].extend(float(v) for v in ci[0][:size, col])
                    highs[p].extend(float(v) for v in ci[1][:size, col])
            converged.extend(bool(v) for v in conv[:size])
            boundary.extend([bool(b) for b in row] for row in edge[:size])
            objective.extend(float(v) for v in obj[:size])
            bar.update(size)
    if not study.intervals:
        lows = highs = None
    return FreqResult(freq, n, estimates, converged, boundary, objective, t_fit, lows, highs)


@dataclass(frozen=True)
class ParamSummary:
    label: str
    name: str
    truth: float
    bias: float
    bias_se: float
    rmse: float
    rmse_se: float
    median: float
    boundary: float
    converged: float
    allowance: float
    passed: bool
    identifiable: bool
    reason: str
    coverage: float = math.nan
    """Share of the replications whose 95% interval holds the truth (NaN: no intervals)."""
    coverage_se: float = math.nan
    interval_share: float = math.nan
    """Share of the replications that have an interval (a component at its boundary has none)."""
    crlb_rel_sd: float = math.nan
    """The Cramér-Rao bound's relative SD at this rate and length (:mod:`estimator.crlb`)."""
    efficiency: float = math.nan
    """``crlb_rel_sd^2 / MSE`` of the relative error: 1 for an efficient estimator."""
    crlb_identifiable: bool = True
    """False when the CRLB relative SD exceeds ``NOT_IDENTIFIABLE_REL_SD`` (50%): no estimator can
    recover the parameter at this length."""


def crlb_rel_sd(study: Study, freq: float, n: int) -> list[float]:
    """The CRLB relative SD of every parameter of ``study.parameters()`` at ``freq`` and ``n`` samples."""
    from estimator.crlb import crlb, kf_names

    terms = study.ordered_terms()
    model = NoiseModel.from_continuous("+".join(k for k, _ in terms), [p for _, p in terms], freq)
    bound = crlb(model, freq, n)
    col = {key: j for j, key in enumerate(kf_names(bound.layout))}
    rel = bound.kf_rel_sd.tolist()
    return [rel[col[(i, name)]] for i, _, name, _ in study.parameters()]


def summarize(study: Study, fr: FreqResult) -> list[ParamSummary]:
    """The per-parameter figures of one frequency (formulas in the module docstring), with the CRLB's
    relative SD, the efficiency ``CRLB / MSE`` and whether the CRLB allows recovery at all."""
    from estimator.crlb import NOT_IDENTIFIABLE_REL_SD

    bounds = crlb_rel_sd(study, fr.freq, fr.n)
    out = []
    conv = sum(fr.converged) / len(fr.converged)
    for p, (i, label, name, truth) in enumerate(study.parameters()):
        e = [v / truth - 1.0 for v in fr.estimates[p]]
        r = len(e)
        bias = sum(e) / r
        sd = math.sqrt(sum((x - bias) ** 2 for x in e) / (r - 1))
        sq = [x * x for x in e]
        mse = sum(sq) / r
        rmse = math.sqrt(mse)
        sd_sq = math.sqrt(sum((x - mse) ** 2 for x in sq) / (r - 1))
        rmse_se = sd_sq / (2 * rmse * math.sqrt(r)) if rmse > 0 else 0.0
        srt = sorted(e)
        median = 0.5 * (srt[(r - 1) // 2] + srt[r // 2])
        bnd = sum(row[i] for row in fr.at_boundary) / r
        allowance = 3 * sd / math.sqrt(r) + rmse**2 / 2
        reasons = []
        if rmse > IDENTIFIABLE_RMSE:
            reasons.append(f"relative RMSE {rmse:.0%} > {IDENTIFIABLE_RMSE:.0%}")
        if bnd > BOUNDARY_SHARE:
            reasons.append(f"at its boundary in {bnd:.0%} of fits")
        if conv < MIN_CONVERGED:
            reasons.append(f"only {conv:.0%} of fits converged")
        cov = cov_se = share = math.nan
        if fr.ci_low is not None:
            pairs = [
                (lo, hi)
                for lo, hi in zip(fr.ci_low[p], fr.ci_high[p], strict=True)
                if math.isfinite(lo) and math.isfinite(hi)
            ]
            share = len(pairs) / r
            if pairs:
                # Among the replications that have an interval; the share that has one is reported beside.
                m = len(pairs)
                cov = sum(lo <= truth <= hi for lo, hi in pairs) / m
                pc = min(max(cov, 1 / m), 1 - 1 / m)  # a binomial SE that is not 0 at 0% or 100%
                cov_se = math.sqrt(pc * (1 - pc) / m)
        out.append(
            ParamSummary(
                label,
                name,
                truth,
                bias,
                sd / math.sqrt(r),
                rmse,
                rmse_se,
                median,
                bnd,
                conv,
                allowance,
                abs(bias) <= allowance,
                not reasons,
                "; ".join(reasons),
                cov,
                cov_se,
                share,
                bounds[p],
                bounds[p] ** 2 / mse if mse > 0 else math.nan,
                bounds[p] <= NOT_IDENTIFIABLE_REL_SD,
            )
        )
    return out


@dataclass(frozen=True)
class StudyResult:
    study: Study
    freqs: list[FreqResult]

    def summaries(self) -> dict[float, list[ParamSummary]]:
        return {fr.freq: summarize(self.study, fr) for fr in self.freqs}

    def agreement(self) -> dict[str, tuple[bool, float]]:
        """Per parameter: whether the identifiable frequencies agree, and the largest pairwise
        ``|bias_f - bias_g| / sqrt(SE_f^2 + SE_g^2)`` beyond the allowances (0 when within)."""
        sums = self.summaries()
        out = {}
        for p, (_, label, name, _) in enumerate(self.study.parameters()):
            rows = [s[p] for s in sums.values() if s[p].identifiable]
            worst = 0.0
            ok = True
            for a in range(len(rows)):
                for b in range(a + 1, len(rows)):
                    x, y = rows[a], rows[b]
                    gap = abs(x.bias - y.bias) - (x.rmse**2 + y.rmse**2) / 2
                    z = gap / math.sqrt(x.bias_se**2 + y.bias_se**2 + 1e-300)
                    worst = max(worst, z)
                    ok &= z <= 3
            out[f"{label}.{name}"] = (ok, worst)
        return out

    def recovered(self) -> tuple[int, int, int]:
        """``(recovered, not identifiable by the CRLB, total)`` over parameters x frequencies: recovered
        means allowed by the CRLB, identifiable in the study (RMSE, boundary, convergence) and unbiased;
        the two counts are disjoint."""
        rows = [s for ss in self.summaries().values() for s in ss]
        ok = sum(s.crlb_identifiable and s.identifiable and s.passed for s in rows)
        return ok, sum(not s.crlb_identifiable for s in rows), len(rows)

    @property
    def passed(self) -> bool:
        """Every identifiable parameter passes its bias check at every frequency, and the
        frequencies agree."""
        checks = [s.passed for ss in self.summaries().values() for s in ss if s.identifiable]
        return all(checks) and all(ok for ok, _ in self.agreement().values())


def run_study(
    study: Study,
    out_dir: str | Path | None = None,
    *,
    progress: bool = False,
    resume: bool = True,
    mesh=None,
    batch_elements: int = BATCH_ELEMENTS,
) -> StudyResult:
    """Run every frequency of ``study``; with ``out_dir``, checkpoint each finished frequency to
    ``out_dir/<name>/partial/`` and (``resume``) reuse the checkpoints of an earlier run of the
    same study."""
    results = []
    partial = Path(out_dir) / study.name / "partial" if out_dir is not None else None
    fingerprint = json.dumps({k: v for k, v in study.__dict__.items() if k != "origin"}, sort_keys=True, default=str)
    for freq in study.freqs:
        ck = partial / f"freq_{freq:g}.json" if partial is not None else None
        if resume and ck is not None and ck.is_file():
            saved = json.loads(ck.read_text())
            if saved.get("fingerprint") == fingerprint:
                results.append(FreqResult(**saved["result"]))
                continue
        fr = run_frequency(study, freq, progress=progress, mesh=mesh, batch_elements=batch_elements)
        if ck is not None and jax.process_index() == 0:
            write_atomic(ck, json.dumps({"fingerprint": fingerprint, "result": fr.to_json()}) + "\n")
        results.append(fr)
    return StudyResult(study, results)
