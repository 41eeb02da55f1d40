"""Selection criteria on the GMWM objective: how much each candidate pays for its parameters.

Every criterion is the objective ``Q(M)`` under the common weighting plus a penalty built from the
candidate's estimated optimism ``o(M)`` (:mod:`estimator.selection`: ``2 tr(Omega Cov(nu(theta_hat),
nu_hat))`` plus 2 per parameter the fit cannot determine). ``o / 2`` is the candidate's effective
number of parameters in the units of ``Q``: with the efficient weighting and a well-specified model
``o = 2 p`` and ``Q`` is a chi-square statistic (minus twice a log-likelihood ratio, asymptotically);
with another weighting ``o / 2`` rescales each parameter to what it buys in ``Q``. So

    criterion(M) = Q(M) + c(N) o(M) / 2,

with ``c`` the price of one effective parameter:

* ``asymptotic`` (the WIC, ``c = 2``, an AIC): an unbiased estimate of the prediction error. It is
  not consistent: the drop of ``Q`` from a spurious term exceeds 2 per parameter with a probability
  that does not vanish as N grows (16% for one chi-square(1) parameter; more for a GM at zero
  amplitude, whose correlation time the fit places where it lowers ``Q`` most), so it adds spurious
  terms at every length (30% of WN+RW replications at 2^18 grew a GM, ``results/selection.md``);
* ``bootstrap``: the same ``c = 2`` with the optimism from a parametric bootstrap;
* ``hq`` (Hannan and Quinn 1979, ``c = 2 log log N``, N the number of samples): the smallest price
  that grows with N and still gives a consistent choice (the law of the iterated logarithm);
  5.0 at N = 2^18, 5.1 at 2^20;
* ``bic`` (Schwarz 1978, ``c = log N``): consistent, and the large-sample approximation of the
  posterior probability of the model; 12.5 at N = 2^18. Its price makes a true but weak term
  (one whose CRLB relative SD is a few tens of percent) lose to the smaller model.

Whatever the price, two rules of :mod:`estimator.selection` hold: a candidate dominated by another
(more parameters and a strictly larger objective) never ranks above it (:func:`dominance`), and a
candidate with a GM faster than two sampling intervals (white noise in disguise) ranks after every
candidate without one. Its mirror, a GM slower than the recording can resolve (a random walk in
disguise, :func:`rw_in_disguise`: ``tau > T / 26``), ranks after every candidate without either. Ties go to fewer
parameters, then to the model string.
"""

from __future__ import annotations

import math

CRITERIA = ("asymptotic", "bootstrap", "hq", "bic")
"""The criteria of ``estimator.select(criterion=...)`` and ``gmwm select --criterion``."""
DEFAULT_CRITERION = "hq"
"""The default: the criterion that chose the true model most often in the selection Monte Carlo
(``python -m validation.study_selection``, ``results/selection.md``)."""
BOOTSTRAP_OPTIMISM = ("bootstrap",)
"""Criteria whose optimism is the parametric bootstrap's (the others use the asymptotic one)."""


def price(criterion: str, n: int) -> float:
    """``c(N)``, the price of one effective parameter (``o / 2``) in units of the objective:
    2 (``asymptotic``, ``bootstrap``), ``2 log log N`` (``hq``), ``log N`` (``bic``); N samples."""
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if criterion in ("asymptotic", "bootstrap"):
        return 2.0
    if not (isinstance(n, int) and n >= 16):
        raise ValueError(f"the {criterion} criterion needs the number of samples N >= 16, got {n!r}")
    return 2.0 * math.log(math.log(n)) if criterion == "hq" else math.log(n)


def dominance(p, objective, value) -> list[float]:
    """``C(M) = max(value(M), max{C(M') : p(M') < p(M), Q(M') < Q(M)})``, the candidates taken by
    increasing p: no candidate with more parameters and a strictly larger objective than another
    gets a smaller criterion (with ties ranked by fewer parameters it never ranks above it); the
    smallest raise that enforces it."""
    out = [float(v) for v in value]
    for i in sorted(range(len(p)), key=lambda k: p[k]):
        dominating = [out[j] for j in range(len(p)) if p[j] < p[i] and objective[j] < objective[i]]
        if dominating:
            out[i] = max(out[i], max(dominating))
    return out


def criterion_values(criterion: str, p, objective, optimism, n: int) -> list[float]:
    """``Q + c(N) o / 2`` for every candidate, dominance applied (see the module docstring)."""
    c = price(criterion, n)
    raw = [q + 0.5 * c * o for q, o in zip(objective, optimism, strict=True)]
    return dominance(p, objective, raw)


def ranking(values, p, names, disguised, rw_disguised=None) -> list[int]:
    """Candidate indices from best to worst: by criterion, then fewer parameters, then name; a
    candidate with white noise in disguise after every candidate without, and (``rw_disguised``,
    :func:`rw_in_disguise`) a candidate with a random walk in disguise after every candidate with
    neither."""
    rw = rw_disguised if rw_disguised is not None else [False] * len(values)
    order = sorted(range(len(values)), key=lambda i: (_finite(values[i]), p[i], names[i]))
    return sorted(order, key=lambda i: (bool(disguised[i]), bool(rw[i])))


def choose(criterion: str, p, objective, optimism, disguised, *, n: int, names=None, levels=None, rw_disguised=None) -> int:
    """The index of the candidate the criterion picks (the first of :func:`ranking`)."""
    del levels  # the price depends on the number of samples only
    names = names if names is not None else [f"{i:04d}" for i in range(len(p))]
    values = criterion_values(criterion, p, objective, optimism, n)
    return ranking(values, p, names, disguised, rw_disguised)[0]


UNIT_ROOT_BIAS = 14.1
"""The 5% critical value of the Dickey-Fuller normalised-bias statistic ``N (1 - phi_hat)`` with an
estimated mean, N -> infinity (Fuller 1976, Table 10.A.1; 8.1 without a mean, 20.7 at 1%): if the
truth is a random walk (phi = 1), the AR(1) estimate from N noise-free samples has
``N (1 - phi_hat) < 14.1`` with probability 95%. The floor of :data:`RW_DISGUISE_BIAS`: no estimator
tells an AR(1) from an RW more finely than the series' own least squares."""
RW_DISGUISE_BIAS = 26.0
"""The same 5% point for the GM that a GMWM fit puts in place of a true random walk: the 95% quantile
of ``N (1 - phi_hat)`` of the WN+GM (or WN+QN+GM) candidate fitted to WN+RW and QN+WN+RW recordings
(diagonal weighting, N = 2^18, 100 Hz; 100 draws of ``python -m validation.study_selection``, 95% range
of that quantile about 19-28; over all 196 draws of that study, the harness's WN+RW included, it is 22
and 97% lie below 26; ``results/selection.md``). It is larger than the Dickey-Fuller 14.1
because the WV, blind to the mean and summarising the series by one variance per octave, under
noise, holds less information on phi than the series itself: GMWM's slow GMs standing in for an RW
had ``N (1 - phi)`` up to 26 in 95% of the draws."""


def rw_in_disguise(tau, n: int, freq: float, bias: float = RW_DISGUISE_BIAS) -> bool:
    """A GM of correlation time ``tau`` [s] fitted to N samples at ``freq`` [Hz] is a random walk in
    disguise when ``N (1 - phi) < bias``, ``phi = exp(-1 / (freq tau))``: its phi lies within the
    spread of the estimate that the fit gives a true unit root (:data:`RW_DISGUISE_BIAS`, 26 for
    GMWM, at least the Dickey-Fuller 14.1), so the recording cannot tell it from phi = 1. Since
    ``1 - phi ~ dt / tau``, this is ``tau > T / 26`` for a recording of ``T = N dt`` (101 s at
    N = 2^18 and 100 Hz, 6.4 min at 10^6).

    Over such a recording the GM ``x_k = phi x_{k-1} + eta_k``, ``Var eta = sigma2`` (the innovation
    variance of :mod:`sim.imu_models.gauss_markov`), is the RW of ``gamma2 = sigma2`` (the same KF
    ``sqrt_q``) bent at its largest scales: the Haar WV of the GM at scale t is
    ``gamma2 t / 12 (1 - 3 t / (8 tau) + ...)`` for dt << t << tau, the RW's to within ``3 t / (8 tau)``; at
    ``tau = T / 14.1`` the largest scale of a dyadic WV, ``T / 4``, still holds about a third of the RW's
    WV, where that scale's estimate has two to four degrees of freedom. A candidate holding one is
    ranked after every candidate without (the RW, one parameter fewer, is the model the data can
    support), as a GM faster than two samples is after the candidates with WN (where it stands for one).
    ``tau = inf`` (phi = 1) is True; None or NaN (no GM) False."""
    if tau is None or math.isnan(float(tau)) or float(tau) <= 0.0:
        return False
    one_minus_phi = -math.expm1(-1.0 / (float(freq) * float(tau)))
    return n * one_minus_phi < bias


def _finite(v: float) -> float:
    return v if math.isfinite(v) else math.inf
