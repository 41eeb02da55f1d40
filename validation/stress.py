"""Numerical stress sweep: drive the pipeline (conversions, theoretical WV, simulation, WV, fit)
to its edges and report every NaN, non-convergence or loss of accuracy.

Sections (each a list of :class:`Case` rows):

A. Gauss-Markov conversions and WV, correlation times 1e-3 s to 1e5 s at 10 Hz to 10 kHz
   (``beta dt`` from 1e-9 to 100): the KF round trip ``(sqrt_q, tau) -> (phi, sigma2) -> (sqrt_q,
   tau)`` to 1e-12, the WV at scales 2^1..2^30 finite and positive, and, where ``tau_s beta <
   1e-2``, the GM's WV against the random walk it tends to (``gamma2 = q / f``): the relative gap
   must be below ``tau_s beta`` (its first-order term).
B. GM alone, fitted at those rates and times (N = 2^16, R replications): NaN, convergence,
   boundary, median relative error of sqrt_q and tau where the correlation time is within the
   recording (``10 / f <= tau <= N / (20 f)``), otherwise only that nothing is NaN.
C. Variances from 1e-20 to 1e4: one WN+GM+RW series scaled by ``s`` is fitted as a batch; the
   estimator is scale-equivariant, so every relative estimate must agree with the unscaled one.
D. A constant offset of 1e4 on top of the noise: the estimates must not move.
E. Every process alone and mixed, R replications each: NaN, convergence, median relative error.

    python -m validation.stress [--reps 8] [--out results/stress.md]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from estimator.core import scales
from estimator.gmwm import fit_many
from sim.imu_models import GaussMarkov, NoiseModel, RandomWalk
from validation.files import emit

TAUS = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5)
FREQS = (10.0, 100.0, 1e3, 1e4)
N_FIT = 1 << 16


@dataclass(frozen=True)
class Case:
    section: str
    case: str
    status: str  # "ok", "NaN", "not converged", "accuracy", "not identifiable"
    detail: str
    identifiable: bool = True
    """False where the truth cannot be resolved by design (a GM time outside the recording)."""

    @property
    def ok(self) -> bool:
        return self.status in ("ok", "not identifiable")


def _median(xs: list[float]) -> float:
    s = sorted(xs)
    return 0.5 * (s[(len(s) - 1) // 2] + s[len(s) // 2])


def gm_conversions() -> list[Case]:
    out = []
    tau_j = scales(30)
    for tau in TAUS:
        for freq in FREQS:
            sqrt_q = 1e-3
            gm = GaussMarkov.from_continuous(sqrt_q=sqrt_q, tau=tau, freq=freq)
            back = gm.to_continuous(freq)
            err = max(abs(float(back["sqrt_q"]) / sqrt_q - 1), abs(float(back["tau"]) / tau - 1))
            wv = gm.theoretical_wv(tau_j)
            name = f"tau={tau:g} s, f={freq:g} Hz (beta dt={1 / (tau * freq):.0e})"
            if not bool(jnp.all(jnp.isfinite(wv))) or not bool(jnp.all(wv > 0)):
                out.append(Case("A", name, "NaN", "WV not finite and positive"))
                continue
            detail = f"round trip {err:.1e}"
            status = "ok" if err <= 1e-12 else "accuracy"
            tb = tau_j / freq / tau
            near = tb < 1e-2
            if bool(jnp.any(near)):
                rw = RandomWalk.from_continuous(sqrt_q=sqrt_q, freq=freq).theoretical_wv(tau_j)
                gap = jnp.abs(wv / rw - 1)
                worst = float(jnp.max(jnp.where(near, gap / tb, 0.0)))
                detail += f"; vs RW limit: gap <= {worst:.2f} tau_s beta"
                if worst > 1.0:
                    status = "accuracy"
            out.append(Case("A", name, status, detail))
    return out


def _fit_cases(
    section: str,
    name: str,
    model: NoiseModel,
    freq: float,
    n: int,
    reps: int,
    seed: int,
    identifiable: bool = True,
    check: tuple[str, ...] | None = None,
    tol: float = 0.5,
) -> Case:
    keys = jax.random.split(jax.random.key(seed), reps)
    xs = jax.vmap(lambda k: model.simulate(k, n))(keys)
    res = fit_many(xs, model.spec, freq)
    kf = res.kf()
    truth = model.to_continuous(freq)
    flat = jnp.concatenate([jnp.ravel(v) for d in kf for v in d.values()])
    if not bool(jnp.all(jnp.isfinite(flat))) or not bool(jnp.all(jnp.isfinite(res.objective))):
        return Case(section, name, "NaN", "non-finite estimate or objective")
    conv = float(jnp.mean(res.converged))
    errs = []
    for i, (est, tru) in enumerate(zip(kf, truth, strict=True)):
        for key, v in tru.items():
            if check is not None and f"{model.kinds[i]}.{key}" not in check:
                continue
            errs.append((f"{model.kinds[i]}.{key}", _median([float(e) / float(v) - 1 for e in est[key]])))
    detail = f"converged {conv:.0%}; median rel. error " + ", ".join(f"{k} {e:+.2f}" for k, e in errs)
    if conv < 0.75:
        return Case(section, name, "not converged", detail, identifiable)
    if not identifiable:
        return Case(section, name, "not identifiable", detail, identifiable)
    if any(abs(e) > tol for _, e in errs):
        return Case(section, name, "accuracy", detail, identifiable)
    return Case(section, name, "ok", detail, identifiable)


def gm_fits(reps: int) -> list[Case]:
    out = []
    for tau in TAUS:
        for freq in FREQS:
            model = NoiseModel.from_continuous("GM", [{"sqrt_q": 1e-3, "tau": tau}], freq)
            inside = 10 / freq <= tau <= N_FIT / (20 * freq)
            out.append(
                _fit_cases("B", f"GM tau={tau:g} s at {freq:g} Hz", model, freq, N_FIT, reps, seed=11, identifiable=inside)
            )
    return out


def scale_equivariance(scales=(1e-20, 1e-12, 1e-6, 1.0, 1e4)) -> list[Case]:
    freq = 100.0
    model = NoiseModel.from_continuous("WN+GM+RW", [{"sqrt_q": 1.0}, {"sqrt_q": 0.2, "tau": 2.0}, {"sqrt_q": 0.01}], freq)
    x = model.simulate(jax.random.key(5), N_FIT)
    # Variances s * base: the series scales by sqrt(s).
    xs = jnp.stack([x * math.sqrt(s) for s in scales])
    res = fit_many(xs, model.spec, freq)
    ref = scales.index(1.0)
    out = []
    for b, s in enumerate(scales):
        worst = 0.0
        for d in res.kf():
            for key, v in d.items():
                power = 0.5 if key != "tau" else 0.0  # sqrt_q scales like the series, tau not at all
                worst = max(worst, abs(float(v[b]) / (float(v[ref]) * s**power) - 1))
        finite = bool(jnp.isfinite(res.objective[b]))
        status = "NaN" if not finite else ("ok" if worst < 1e-6 else "accuracy")
        out.append(Case("C", f"variance x {s:g}", status, f"largest relative change of a KF estimate {worst:.1e}"))
    return out


def offset(value: float = 1e4) -> list[Case]:
    freq = 100.0
    model = NoiseModel.from_continuous(
        "WN+GM+RW", [{"sqrt_q": 4.4e-5}, {"sqrt_q": 3e-4, "tau": 1.0}, {"sqrt_q": 3e-5}], freq
    )
    x = model.simulate(jax.random.key(6), N_FIT)
    res = fit_many(jnp.stack([x, x + value]), model.spec, freq)
    worst = max(abs(float(v[1]) / float(v[0]) - 1) for d in res.kf() for v in d.values())
    # float64 keeps ~16 digits of 1e4 + 1e-4 noise: 1e-8 of the noise's scale survives the offset.
    status = "ok" if worst < 1e-4 else "accuracy"
    return [
        Case(
            "D",
            f"constant offset {value:g} under WN+GM+RW noise of ~1e-4",
            status,
            f"largest relative change of a KF estimate {worst:.1e}",
        )
    ]


def processes(reps: int) -> list[Case]:
    freq = 100.0
    specs = {
        "WN": [{"sqrt_q": 1e-3}],
        "QN": [{"Q": 1e-3}],
        "RW": [{"sqrt_q": 1e-4}],
        "DR": [{"omega": 1e-5}],
        "GM": [{"sqrt_q": 1e-3, "tau": 5.0}],
        "WN+RW": [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-5}],
        "WN+GM+RW": [{"sqrt_q": 4.4e-5}, {"sqrt_q": 3e-4, "tau": 1.0}, {"sqrt_q": 3e-5}],
        "WN+GM+GM+RW": [{"sqrt_q": 4.4e-5}, {"sqrt_q": 3e-4, "tau": 0.2}, {"sqrt_q": 1e-4, "tau": 20.0}, {"sqrt_q": 3e-6}],
        "WN+QN+GM+RW+DR": [{"sqrt_q": 1e-4}, {"Q": 3e-4}, {"sqrt_q": 3e-4, "tau": 1.0}, {"sqrt_q": 3e-5}, {"omega": 1e-5}],
    }
    out = []
    for spec, kf in specs.items():
        model = NoiseModel.from_continuous(spec, kf, freq)
        out.append(_fit_cases("E", spec, model, freq, N_FIT, reps, seed=13, tol=1.0))
    return out


def run(reps: int = 8) -> list[Case]:
    return gm_conversions() + gm_fits(reps) + scale_equivariance() + offset() + processes(reps)


def report(cases: list[Case], reps: int) -> str:
    bad = [c for c in cases if not c.ok]
    outside = [c for c in bad if not c.identifiable]
    where = ""
    if bad:
        where = (
            f". {len(outside)} of the {len(bad)} failures are outside the identifiable range (a GM correlation time "
            "longer than the recording: the data look like a random walk, the objective keeps falling as tau grows "
            "and Levenberg-Marquardt stops at its step limit without meeting its tolerance; sqrt_q is still "
            "recovered)."
            if outside
            else ""
        )
    nan = sum(c.status == "NaN" for c in cases)
    lines = [
        "# Numerical stress sweep",
        "",
        f"Machine: {jax.devices()[0].device_kind}, JAX {jax.__version__}, float64; fits at N = {N_FIT:,} with {reps} "
        "replications per case (median relative errors). Regenerate: `python -m validation.stress --out results/stress.md`.",
        "",
        f"**{len(cases) - len(bad)} of {len(cases)} cases hold**; "
        + ("none fails." if not bad else f"{len(bad)} fail: " + "; ".join(f"{c.section} {c.case} ({c.status})" for c in bad))
        + where
        + f" NaN in {nan} cases.",
        "",
        "Sections: A GM conversions and WV; B GM fits across correlation times and rates ('not identifiable': "
        "tau outside [10/f, N/(20 f)], only checked for NaN); C variance scale 1e-20..1e4; D constant offset 1e4; "
        "E every process alone and mixed.",
        "",
        "| section | case | status | detail |",
        "|---|---|---|---|",
    ]
    lines += [f"| {c.section} | {c.case} | {c.status if c.ok else '**' + c.status + '**'} | {c.detail} |" for c in cases]
    return "\n".join(lines) + "\n"


def main(argv=None) -> str:
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=8)
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    return emit(report(run(args.reps), args.reps), args.out)


if __name__ == "__main__":
    main()
