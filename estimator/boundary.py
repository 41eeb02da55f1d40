"""Intervals for an amplitude at, or close to, its boundary zero (issue 17).

The delta-method interval on the log scale (:mod:`estimator.inference`) has no meaning for a
component whose amplitude the fit drove to zero (``log 0``), and it undercovers when the amplitude
is only a few standard errors above zero (the log is far from linear there). Every amplitude of the
family enters the wavelet variance *linearly* (WN ``sigma2``, QN ``q2``, RW ``gamma2``, DR ``mu^2``,
GM ``sigma2`` at a given ``phi``), so on the linear scale ``a`` of the amplitude the GMWM problem is
locally a Gaussian mean with the constraint ``a >= 0``, and its exact confidence set is the one of
Feldman & Cousins (Phys. Rev. D 57, 3873, 1998): the inverted likelihood-ratio test of that constrained
Gaussian problem.

The linearisation at the fit ``u_hat`` (a column of unit-amplitude WV in place of each amplitude's
column of ``G = d nu / d u``, so that the amplitude may be negative):

    A = W G_lin,      Var(theta_hat) = A^+ (W V W^T) A^+^T          (the GMWM sandwich),
    z_a = a_hat + [A^+ W (nu_hat - nu(u_hat))]_a                       (one Gauss-Newton step, no constraint),
    x = z_a / se_a,    se_a = sqrt(Var_aa),

``V`` the model covariance of nu_hat at the fit (a component at its boundary contributes zero to it,
as it does under ``a = 0``). With ``x ~ N(m, 1)``, ``m = a / se_a >= 0``, the likelihood-ratio
statistic of ``m`` is ``lambda(x, m) = (x - m)^2`` for ``x >= 0`` and ``m^2 - 2 x m`` for ``x < 0``;
``m`` is in the set when ``lambda(x, m) <= c(m)``, ``c(m)`` the ``level`` quantile of ``lambda``
under ``m`` (``z_level^2`` at ``m = 0``, i.e. the ``0.5 chi2(0) + 0.5 chi2(1)`` mixture, rising to
the ``chi2(1)`` quantile 3.84 for large ``m``). The set is an interval ``[L, U] se_a``; for a fit at
its boundary (``x <= 0``) ``L = 0``: the one-sided interval ``[0, U se_a]``. It covers with
probability ``level`` for every ``a >= 0``, zero included (checked in ``tests/estimator/test_boundary.py``
against a Monte Carlo of the Gaussian problem).

The estimate is not Gaussian near zero. ``z_a`` is a linear combination ``c^T nu_hat`` of the WV
estimates, and the largest scales, which carry a weak random walk's signal, have few degrees of
freedom (``eta3``, about ``M_j / tau_j``): ``z_a`` is a weighted sum of chi-square variables, skewed to
the right (skewness about 1.5 for WN+RW at 2^15 samples). With the Gaussian ``c(0) = 1.645^2`` the
test of ``a = 0`` rejected 10.5% of the series of a WN whose random walk was zero (R = 400), and 56-65%
of the fits fell below zero against the Gaussian's 50%. So the critical value of each hypothesis is
taken under the three-moment (Pearson type III) law of ``x`` that matches the mean ``m``, the unit
variance and the skewness

    gamma(a) = kappa_3(a) / (c^T V(a) c)^(3/2)

of ``z_a`` under ``a`` (:func:`_skewness`; ``kappa_3`` the third cumulant of the quadratic form,
:func:`estimator.wv_cumulants.contrast_cumulants`, exact traces checked at small N): ``c(a)`` solves
``P_a(lambda <= c) = level`` (:func:`skewed_critical`). The ordering of the sample space is still the
Gaussian likelihood ratio's; only its calibration changes, so the set keeps its form (``[0, U]`` at
the boundary) and its coverage is the law's. Why the three-moment law and not a simulation of the
WV law: it is deterministic, costs three spectral sums per amplitude (no key, no draws), and it is the
classic approximation of a weighted chi-square sum (Pearson 1959; Imhof 1961; Liu, Tang and Zhang
2009), which matched the Monte Carlo tail of the RW contrast (``tests/estimator/test_wv_cumulants.py``):
the test at zero then rejects 4.0% instead of 6.3% (R = 400, seed of ``/tmp`` diagnostics). Only the
classic estimator (``eff = 1``) is calibrated; the robust one keeps the Gaussian table.

Which interval a parameter gets (:func:`boundary_bounds`):

- a component at its boundary: the Feldman-Cousins interval ``[0, U se]`` of its amplitude (before,
  it had none);
- a component above its boundary with ``x < FC_SIGNIFICANCE``: the Feldman-Cousins interval too (the
  log-scale interval undercovers there in the Gaussian problem, by 5-9 points at ``m = 1.5-3``; the
  hull of both, :data:`FC_HULL`, over-covered in the GMWM Monte Carlo);
- ``x >= FC_SIGNIFICANCE``: unchanged (the log-scale interval, which covers there).

The KF parameter of a one-parameter process (WN ``sqrt_q``, QN ``Q``, RW ``sqrt_q``, DR ``omega``) is
a monotone function of the amplitude and gets the mapped bounds. A GM term's KF parameters depend
on its correlation time too, which a GM at its boundary does not determine: they keep no interval,
and only its estimated ``sigma2`` gets ``[0, U se]``.
"""

from __future__ import annotations

from functools import cache, partial

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import masked_wv
from .layout import Layout
from .wv_cumulants import contrast_cumulants, pearson_cdf

FC_SIGNIFICANCE = 4.0
"""Below this many standard errors above zero (``x = z_a / se_a``) an amplitude's interval is widened
to the hull of the log-scale and the Feldman-Cousins intervals."""

FC_HULL = False
"""Whether an amplitude above its boundary but below ``FC_SIGNIFICANCE`` gets the hull of its log-scale
and Feldman-Cousins intervals (True) or the latter alone (False, the default: with each hypothesis
tested at its own SE the hull over-covered, 98.3% against 94.7% for a RW 3 times the tiny case, see
``results/inference_coverage.md``)."""

FC_M_MAX = 16.0
"""The largest ``m = a / se_a`` of the quantile table (the set's upper end for ``x <
FC_SIGNIFICANCE`` stays below 7.3)."""
FC_M_STEP = 1.0 / 64.0
_BISECT = 60


def _normal_cdf(x):
    return jax.scipy.special.ndtr(x)


def _coverage(m, c, cdf=_normal_cdf):
    """``P_m(lambda <= c)`` for ``x = m + e``, ``e`` of CDF ``cdf`` (default ``N(0, 1)``): ``x >= 0``
    with ``|x - m| <= sqrt c``, or ``x < 0`` with ``m^2 - 2 x m <= c``, i.e. ``x >= (m^2 - c) / (2 m)``."""
    s = jnp.sqrt(c)
    upper = cdf(s) - cdf(jnp.maximum(-s, -m))
    lo = jnp.where(m > 0, (jnp.square(m) - c) / (2.0 * jnp.where(m > 0, m, 1.0)), -jnp.inf)
    lower = jnp.maximum(cdf(-m) - cdf(jnp.minimum(lo, 0.0) - m), 0.0)
    return jnp.maximum(upper, 0.0) + lower


def skewed_critical(m, skew, level: float):
    """``c(m)`` with ``P_m(lambda <= c) = level`` when ``x - m`` has the standardised three-moment
    law of skewness ``skew`` (:func:`estimator.wv_cumulants.pearson_cdf`), by bisection on
    ``[0, 400]`` (the Gaussian table's :func:`fc_table` for ``skew = 0``)."""
    cdf = partial(pearson_cdf, skew=skew)
    lo, hi = jnp.zeros_like(m), jnp.full_like(m, 400.0)

    def step(_, b):
        a, c = b
        mid = 0.5 * (a + c)
        below = _coverage(m, mid, cdf) < level
        return jnp.where(below, mid, a), jnp.where(below, c, mid)

    lo, hi = jax.lax.fori_loop(0, _BISECT, step, (lo, hi))
    return 0.5 * (lo + hi)


@cache
def fc_table(level: float) -> tuple[Array, Array]:
    """``(m, c(m))`` on the grid ``m = 0, FC_M_STEP, ..., FC_M_MAX``: the ``level`` quantile of the
    likelihood-ratio statistic under ``m``, by bisection (``P_m(lambda <= c)`` increases with c)."""
    with jax.ensure_compile_time_eval():  # concrete even when first asked for inside a trace (cached)
        m = jnp.arange(0.0, FC_M_MAX + FC_M_STEP / 2, FC_M_STEP)
        lo, hi = jnp.zeros_like(m), jnp.full_like(m, 400.0)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            below = _coverage(m, mid) < level
            lo, hi = jnp.where(below, mid, lo), jnp.where(below, hi, mid)
        return m, 0.5 * (lo + hi)


def _lambda(x, m):
    return jnp.where(x >= 0, jnp.square(x - m), jnp.square(m) - 2.0 * x * m)


def fc_interval(x: Float[Array, "..."], level: float = 0.95) -> tuple[Array, Array]:
    """The Feldman-Cousins interval ``[L, U]`` (in units of the standard error) of a Gaussian mean
    ``m >= 0`` observed as ``x ~ N(m, 1)``: :func:`fc_amplitude_interval` with a unit variance."""
    x = jnp.asarray(x, jnp.float64)
    return fc_amplitude_interval(x, lambda a: jnp.ones_like(a), level)


def fc_amplitude_interval(z, variance, level: float = 0.95, skew=None) -> tuple[Array, Array]:
    """The Feldman-Cousins set ``{a >= 0 : lambda(z / s(a), a / s(a)) <= c(a / s(a))}`` of an amplitude
    observed as ``z ~ N(a, s(a)^2)``, ``s(a)^2 = variance(a)``. Each hypothesis ``a`` is tested with its
    own standard error, as the inversion of a test must (with the SE at the fit, a larger estimate
    carries a larger SE, and the sets of small estimates were far too wide). Ends by bisection (``c``
    interpolated in :func:`fc_table`, its last value beyond); the upper end is ``inf`` where the set
    does not close within 40 SE (an amplitude known only to within a factor). ``z`` a scalar."""
    z = jnp.asarray(z, jnp.float64)

    def sd(a):
        return jnp.sqrt(jnp.maximum(variance(a), 1e-300))

    def critical(a, m):
        if skew is None:  # the Gaussian table, built only here: the classic estimator never reads it
            grid, crit = fc_table(float(level))
            return jnp.interp(m, grid, crit)
        return skewed_critical(m, skew(a), float(level))

    def excess(a):
        s = sd(a)
        return _lambda(z / s, a / s) - critical(a, a / s)

    top = jnp.maximum(z, 0.0)  # the constrained estimate, inside the set
    reach = top + 40.0 * sd(top)

    def bisect(lo, hi, inside_low):
        def step(_, b):
            a, c = b
            mid = 0.5 * (a + c)
            inside = excess(mid) <= 0.0
            go_right = inside if inside_low else ~inside
            return jnp.where(go_right, mid, a), jnp.where(go_right, c, mid)

        a, c = jax.lax.fori_loop(0, _BISECT, step, (lo, hi))
        return 0.5 * (a + c)

    upper = jnp.where(excess(reach) <= 0.0, jnp.inf, bisect(top, reach, True))
    lower = jnp.where(excess(jnp.zeros_like(z)) <= 0.0, 0.0, bisect(jnp.zeros_like(z), top, False))
    return lower, upper


def amplitude_intervals(
    layout: Layout,
    u,
    mask,
    nu_hat,
    tau,
    whiten,
    cov,
    cov_at,
    weighting: str,
    level: float,
    n: int | None = None,
    eff=1.0,
    at_boundary=None,
):
    """``(z_a, se_a, lo_a, hi_a)`` per component: the unconstrained (linearised) estimate of each
    amplitude on its linear scale, its GMWM sandwich standard error at the fit, and its
    Feldman-Cousins interval (:func:`fc_amplitude_interval`).

    The variance under a hypothesised amplitude ``a`` (the others at the fit) is the sandwich with
    ``V(a) = V0 + a V1 + a^2 V2`` (the WV covariance is quadratic in the spectrum, hence in each
    amplitude: three evaluations of ``cov_at(u)`` give it exactly) and with the weighting that the
    estimator's pilot would take under ``a``, ``W(a) = whitening(V(a))``: with the fit's own weighting
    kept, a hypothesis far from the fit is judged by an estimator tuned to another truth, and the sets
    of a weak random walk never closed.

    ``at_boundary`` (optional, per component): when given, the Feldman-Cousins intervals are computed
    only if some component needs one (:func:`boundary_bounds`: at its boundary, or ``x <
    FC_SIGNIFICANCE``), under ``lax.cond``; otherwise ``lo_a = 0``, ``hi_a = inf`` (unused). The values
    that are used do not change. The 3K covariance evaluations of the hypotheses are most of the
    cost of an interval (with a drift at N = 2^19, 7 trend kernels of J x (N + 1)), and a typical
    fit needs none."""
    from .inference import pinv_columns  # function-level import: inference imports this module

    amp = jnp.asarray(layout.amplitude)
    jac = jax.jacfwd(lambda v: masked_wv(layout, v, tau, mask))(u)
    unit = layout.component_wv(u.at[amp].set(0.0), tau) * mask[:, None]  # K x J, amplitude one
    jac = jac.at[:, amp].set(unit.T)

    def variances(w, c):
        a_pinv = pinv_columns(w @ jac)
        return jnp.diagonal(a_pinv @ (w @ c @ w.T) @ a_pinv.T)[amp], a_pinv

    var_fit, a_pinv = variances(whiten, cov)
    se = jnp.sqrt(jnp.maximum(var_fit, 0.0))
    step = a_pinv @ (whiten @ (nu_hat - masked_wv(layout, u, tau, mask)))
    z = jnp.exp(layout.clamp(u)[amp]) + step[amp]
    span = jnp.maximum(z, 0.0) + 4.0 * se
    if at_boundary is None:
        lo, hi = _fc_intervals(layout, u, mask, jac, amp, z, se, span, a_pinv, whiten, cov_at, weighting, level, n, eff)
    else:
        need = jnp.any((at_boundary | (z / jnp.where(se > 0, se, 1.0) < FC_SIGNIFICANCE)) & (se > 0))
        lo, hi = jax.lax.cond(
            need,
            lambda: _fc_intervals(layout, u, mask, jac, amp, z, se, span, a_pinv, whiten, cov_at, weighting, level, n, eff),
            lambda: (jnp.zeros_like(z), jnp.full_like(z, jnp.inf)),
        )
    return z, se, lo, hi


def _fc_intervals(layout, u, mask, jac, amp, z, se, span, a_pinv, whiten, cov_at, weighting, level, n, eff):
    """The Feldman-Cousins interval of every amplitude (the body of :func:`amplitude_intervals`)."""
    from .gmwm import whitening
    from .inference import pinv_columns

    def variances(w, c):
        a_pinv = pinv_columns(w @ jac)
        return jnp.diagonal(a_pinv @ (w @ c @ w.T) @ a_pinv.T)[amp], a_pinv

    lo, hi = [], []
    for k in range(layout.n_components):
        v0, v1, v2 = (cov_at(u.at[amp[k]].set(jnp.log(t * span[k]))) for t in (0.0, 1.0, 2.0))
        c2 = (v2 - 2.0 * v1 + v0) / (2.0 * jnp.square(span[k]))
        c1 = (v1 - v0) / span[k] - c2 * span[k]

        def variance(a, v0=v0, c1=c1, c2=c2, k=k):
            c = v0 + a * c1 + jnp.square(a) * c2
            return variances(whitening(c, weighting), c)[0][k]

        skew = None
        if n is not None and eff == 1.0:  # the classic estimator: the skewness of the WV's chi-square law
            skew = _skewness(layout, u, mask, k, (a_pinv @ whiten)[amp[k]], n, (v0, c1, c2))
        lk, hk = fc_amplitude_interval(z[k], variance, level, skew)
        lo.append(lk)
        hi.append(hk)
    return jnp.stack(lo), jnp.stack(hi)


def _skewness(layout: Layout, u, mask, k: int, contrast, n: int, cov_poly):
    """``a -> gamma(a)``: the skewness of the linearised amplitude ``z_k = contrast^T nu_hat`` under
    the hypothesis that component k has amplitude ``a`` (the others at the fit),

        gamma(a) = kappa_3(a) / (contrast^T V(a) contrast)^(3/2),

    ``kappa_3`` the Gaussian third cumulant (:func:`estimator.wv_cumulants.contrast_cumulants`, a
    cubic in ``a``) and ``V(a) = V0 + a V1 + a^2 V2`` the model covariance of the WV (all its terms:
    quantization's cumulant, a trend's, the floor). The contrast is the fit's (its weighting); the
    skewness does not depend on its scale, and only little on the weighting."""
    first = layout.first_level - 1
    c_full = jnp.concatenate([jnp.zeros(first), contrast])  # a scale-range fit: the scales below are unused
    others = jnp.asarray(mask).at[k].set(0.0)
    unit_u = u.at[jnp.asarray(layout.amplitude)].set(0.0)  # every amplitude one
    spec0 = layout.difference_spectrum(u, others)
    spec1 = layout.difference_spectrum(unit_u, jnp.zeros(layout.n_components).at[k].set(1.0))
    _, k3 = contrast_cumulants(c_full, spec0, spec1, n)
    v0, c1, c2 = (contrast @ v @ contrast for v in cov_poly)

    def skew(a):
        var = jnp.maximum(v0 + a * c1 + jnp.square(a) * c2, 1e-300)
        return (k3[0] + a * (k3[1] + a * (k3[2] + a * k3[3]))) / var**1.5

    return skew


def amplitude_entries(layout: Layout) -> tuple[list[bool], list[bool]]:
    """Which entries of the estimated and of the KF link vectors (:func:`estimator.inference.link_names`)
    are functions of their component's amplitude alone: the amplitude itself, and the KF parameter of
    a one-parameter process."""
    est, kf = [], []
    for cls in layout.classes:
        est += [i == cls.amplitude_index for i in range(len(cls.param_names))]
        kf += [cls.n_params == 1] * len(cls.kf_units)
    return est, kf


def _owners(layout: Layout) -> tuple[Array, Array]:
    from .inference import link_names

    est, kf = link_names(layout)
    return jnp.asarray([i for i, _ in est]), jnp.asarray([i for i, _ in kf])


def boundary_bounds(layout: Layout, u, at_boundary, z, se, lo_a, hi_a, freq):
    """Link-scale bounds from the Feldman-Cousins interval of every amplitude, where they apply.

    Returns ``(use_est, use_kf, lo_est, hi_est, lo_kf, hi_kf, hull_est, hull_kf, zero_est, zero_kf)``:
    ``use_*`` the entries whose interval comes from here (an amplitude entry of a component at its
    boundary, or above it with ``x < FC_SIGNIFICANCE``), ``hull_*`` those of them to be merged with
    the log-scale interval (not at the boundary), ``zero_*`` those whose lower end is exactly zero.
    """
    from .inference import link_names, links  # function-level: inference imports this module

    x = z / jnp.where(se > 0, se, 1.0)
    amp = jnp.asarray(layout.amplitude)
    weak = (x < FC_SIGNIFICANCE) & (se > 0)
    fc_comp = (at_boundary | weak) & (se > 0)
    l_lo = links(layout, u.at[amp].set(jnp.log(jnp.maximum(lo_a, 1e-300))), freq)
    l_hi = links(layout, u.at[amp].set(jnp.log(jnp.maximum(hi_a, 1e-300))), freq)
    l_hi = tuple(jnp.where(jnp.isinf(hi_a)[own], jnp.inf, v) for own, v in zip(_owners(layout), l_hi, strict=True))
    est_names, kf_names = link_names(layout)
    amp_est, amp_kf = amplitude_entries(layout)
    own_e = jnp.asarray([i for i, _ in est_names])
    own_k = jnp.asarray([i for i, _ in kf_names])
    use_e = jnp.asarray(amp_est) & fc_comp[own_e]
    use_k = jnp.asarray(amp_kf) & fc_comp[own_k]
    hull_e = use_e & ~at_boundary[own_e] & FC_HULL
    hull_k = use_k & ~at_boundary[own_k] & FC_HULL
    zero = lo_a <= 0.0
    return use_e, use_k, l_lo[0], l_hi[0], l_lo[1], l_hi[1], hull_e, hull_k, zero[own_e], zero[own_k]
