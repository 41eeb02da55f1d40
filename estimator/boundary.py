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

Which interval a parameter gets (:func:`boundary_bounds`):

- a component at its boundary: the Feldman-Cousins interval ``[0, U se]`` of its amplitude (before,
  it had none);
- a component above its boundary with ``x < FC_SIGNIFICANCE``: the hull of the log-scale delta-method
  interval and the Feldman-Cousins one (each alone undercovers somewhere below 4 standard errors:
  the log-scale interval by 5-9 points at ``m = 1.5-3``, the switch from one to the other by up to 4;
  the hull covers 94-96% at every ``m``, see the test);
- ``x >= FC_SIGNIFICANCE``: unchanged (the log-scale interval, which covers there).

The KF parameter of a one-parameter process (WN ``sqrt_q``, QN ``Q``, RW ``sqrt_q``, DR ``omega``) is
a monotone function of the amplitude and gets the mapped bounds. A GM term's KF parameters depend
on its correlation time too, which a GM at its boundary does not determine: they keep no interval,
and only its estimated ``sigma2`` gets ``[0, U se]``.
"""

from __future__ import annotations

from functools import cache

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import masked_wv
from .layout import Layout

FC_SIGNIFICANCE = 4.0
"""Below this many standard errors above zero (``x = z_a / se_a``) an amplitude's interval is widened
to the hull of the log-scale and the Feldman-Cousins intervals."""

FC_M_MAX = 16.0
"""The largest ``m = a / se_a`` of the quantile table (the set's upper end for ``x <
FC_SIGNIFICANCE`` stays below 7.3)."""
FC_M_STEP = 1.0 / 256.0
_BISECT = 60


def _normal_cdf(x):
    return jax.scipy.special.ndtr(x)


def _coverage(m, c):
    """``P_m(lambda <= c)`` for ``x ~ N(m, 1)``: ``x >= 0`` with ``|x - m| <= sqrt c``, or ``x < 0``
    with ``m^2 - 2 x m <= c``, i.e. ``x >= (m^2 - c) / (2 m)``."""
    s = jnp.sqrt(c)
    upper = _normal_cdf(s) - _normal_cdf(jnp.maximum(-s, -m))
    lo = jnp.where(m > 0, (jnp.square(m) - c) / (2.0 * jnp.where(m > 0, m, 1.0)), -jnp.inf)
    lower = jnp.maximum(_normal_cdf(-m) - _normal_cdf(jnp.minimum(lo, 0.0) - m), 0.0)
    return jnp.maximum(upper, 0.0) + lower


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
    ``m >= 0`` observed as ``x ~ N(m, 1)``: the ends of ``{m : lambda(x, m) <= c(m)}``, found by
    bisection on ``lambda(x, m) - c(m)`` (``c`` interpolated in :func:`fc_table`). Valid for
    ``x < FC_M_MAX - 6``; elementwise, jit- and vmap-able."""
    grid, crit = fc_table(float(level))
    x = jnp.asarray(x, jnp.float64)

    def excess(m):
        return _lambda(x, m) - jnp.interp(m, grid, crit)

    top = jnp.maximum(x, 0.0)  # lambda(x, .) is least at max(x, 0), where it is <= c

    def bisect(lo, hi, inside_low):
        def step(_, b):
            a, c = b
            mid = 0.5 * (a + c)
            inside = excess(mid) <= 0.0
            go_right = inside if inside_low else ~inside
            return jnp.where(go_right, mid, a), jnp.where(go_right, c, mid)

        a, c = jax.lax.fori_loop(0, _BISECT, step, (lo, hi))
        return 0.5 * (a + c)

    upper = bisect(top, top + 8.0, True)
    lower = jnp.where(excess(jnp.zeros_like(x)) <= 0.0, 0.0, bisect(jnp.zeros_like(x), top, False))
    return lower, upper


def amplitude_significance(layout: Layout, u, mask, nu_hat, tau, whiten, cov) -> tuple[Array, Array]:
    """``(z_a, se_a)`` per component: the unconstrained (linearised) estimate of each amplitude on
    its linear scale and its GMWM sandwich standard error (module docstring)."""
    amp = jnp.asarray(layout.amplitude)
    jac = jax.jacfwd(lambda v: masked_wv(layout, v, tau, mask))(u)
    unit = layout.component_wv(u.at[amp].set(0.0), tau) * mask[:, None]  # K x J, amplitude one
    jac = jac.at[:, amp].set(unit.T)
    from .inference import pinv_columns  # a function-level import: inference imports this module

    a_pinv = pinv_columns(whiten @ jac)
    var = a_pinv @ (whiten @ cov @ whiten.T) @ a_pinv.T
    se = jnp.sqrt(jnp.maximum(jnp.diagonal(var)[amp], 0.0))
    step = a_pinv @ (whiten @ (nu_hat - masked_wv(layout, u, tau, mask)))
    z = jnp.exp(layout.clamp(u)[amp]) + step[amp]
    return z, se


def amplitude_entries(layout: Layout) -> tuple[list[bool], list[bool]]:
    """Which entries of the estimated and of the KF link vectors (:func:`estimator.inference.link_names`)
    are functions of their component's amplitude alone: the amplitude itself, and the KF parameter of
    a one-parameter process."""
    est, kf = [], []
    for cls in layout.classes:
        est += [i == cls.amplitude_index for i in range(len(cls.param_names))]
        kf += [cls.n_params == 1] * len(cls.kf_units)
    return est, kf


def boundary_bounds(layout: Layout, u, at_boundary, z, se, freq, level: float):
    """Link-scale bounds from the Feldman-Cousins interval of every amplitude, where they apply.

    Returns ``(use_est, use_kf, lo_est, hi_est, lo_kf, hi_kf, hull_est, hull_kf, zero_est, zero_kf)``:
    ``use_*`` the entries whose interval comes from here (an amplitude entry of a component at its
    boundary, or above it with ``x < FC_SIGNIFICANCE``), ``hull_*`` those of them to be merged with
    the log-scale interval (not at the boundary), ``zero_*`` those whose lower end is exactly zero.
    """
    from .inference import link_names, links  # function-level: inference imports this module

    x = z / jnp.where(se > 0, se, 1.0)
    lo_m, hi_m = fc_interval(jnp.minimum(x, FC_SIGNIFICANCE), level)
    lo_a, hi_a = lo_m * se, hi_m * se
    amp = jnp.asarray(layout.amplitude)
    weak = (x < FC_SIGNIFICANCE) & (se > 0)
    fc_comp = (at_boundary | weak) & (se > 0)
    l_lo = links(layout, u.at[amp].set(jnp.log(jnp.maximum(lo_a, 1e-300))), freq)
    l_hi = links(layout, u.at[amp].set(jnp.log(jnp.maximum(hi_a, 1e-300))), freq)
    est_names, kf_names = link_names(layout)
    amp_est, amp_kf = amplitude_entries(layout)
    own_e = jnp.asarray([i for i, _ in est_names])
    own_k = jnp.asarray([i for i, _ in kf_names])
    use_e = jnp.asarray(amp_est) & fc_comp[own_e]
    use_k = jnp.asarray(amp_kf) & fc_comp[own_k]
    hull_e = use_e & ~at_boundary[own_e]
    hull_k = use_k & ~at_boundary[own_k]
    zero = lo_a <= 0.0
    return use_e, use_k, l_lo[0], l_hi[0], l_lo[1], l_hi[1], hull_e, hull_k, zero[own_e], zero[own_k]
