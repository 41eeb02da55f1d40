"""Tukey-biweight M-estimator of scale, the robust wavelet variance of the GMWM literature.

For coefficients W with scale sigma, the estimator ``s = sigma^2`` solves

    mean_t rho(W_t / sqrt(s)) = a(c),   rho(r) = r^2 (1 - r^2/c^2)^4 1{|r| <= c},

with ``a(c) = E[rho(Z)]``, Z ~ N(0, 1), for Fisher consistency. Its asymptotic variance at the
Gaussian is ``4 s^2 Var[rho(Z)] / E[rho(Z)(Z^2 - 1)]^2`` against ``2 s^2`` for the mean of squares,
so its efficiency relative to the classic estimator is

    eff(c) = E[rho(Z)(Z^2 - 1)]^2 / (2 Var[rho(Z)]),

which increases with the tuning constant c. The R packages wv/gmwm define the same quantity but
with a sign error in one term of Var[rho(Z)] (the z^18 term), so that their c for eff = 0.6
(about 4.97) delivers an efficiency of about 0.74; here c(0.6) is about 4.40.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax.scipy.special import erf
from jaxtyping import Array, ArrayLike

DEFAULT_EFF = 0.6
"""The Gaussian efficiency asked of the robust estimator by default (c = 4.40; see the module docstring)."""


def truncated_normal_moments(c: ArrayLike, kmax: int) -> Array:
    """``mu_{2k} = E[Z^{2k} 1{|Z| <= c}]`` for k = 0..kmax, Z ~ N(0, 1), by the recursion
    ``mu_{2k} = (2k - 1) mu_{2k-2} - 2 c^{2k-1} phi(c)``, ``mu_0 = erf(c / sqrt 2)``."""
    c = jnp.asarray(c, dtype=jnp.float64)
    pdf = jnp.exp(-0.5 * c * c) / math.sqrt(2.0 * math.pi)
    mu = [erf(c / math.sqrt(2.0))]
    for k in range(1, kmax + 1):
        mu.append((2 * k - 1) * mu[-1] - 2.0 * c ** (2 * k - 1) * pdf)
    return jnp.stack(mu)


def _rho_poly(c: Array) -> Array:
    """Coefficients of rho(z) as a polynomial in t = z^2 (index = power of t)."""
    inv_c2 = 1.0 / (c * c)
    coeffs = [0.0] + [math.comb(4, i) * (-inv_c2) ** i for i in range(5)]
    return jnp.stack([jnp.asarray(x, dtype=jnp.float64) * jnp.ones_like(c) for x in coeffs])


def _expect(poly: Array, mu: Array) -> Array:
    return jnp.sum(poly * mu[: poly.shape[0]])


def biweight_constants(c: ArrayLike) -> tuple[Array, Array]:
    """``(a(c), eff(c))``: the consistency constant E[rho(Z)] and the Gaussian efficiency."""
    c = jnp.asarray(c, dtype=jnp.float64)
    rho = _rho_poly(c)  # powers t^0..t^5
    mu = truncated_normal_moments(c, 10)
    a = _expect(rho, mu)
    rho2 = jnp.convolve(rho, rho)  # powers t^0..t^10
    var_rho = _expect(rho2, mu) - a * a
    rho_t = jnp.concatenate([jnp.zeros(1), rho])  # rho(z) z^2
    m = _expect(rho_t, mu) - a
    return a, m * m / (2.0 * var_rho)


@jax.jit
def biweight_tuning(eff: ArrayLike) -> Array:
    """The tuning constant c with ``eff(c) = eff`` (0 < eff < 1), by bisection on [0.5, 60]."""

    def body(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        too_low = biweight_constants(mid)[1] < eff
        return jnp.where(too_low, mid, lo), jnp.where(too_low, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 80, body, (jnp.float64(0.5), jnp.float64(60.0)))
    return 0.5 * (lo + hi)


_MAX_PROBES = 64
_MAX_NEWTON = 60
_MAX_POLISH = 8
_SUBSAMPLE = 2**16


def _g_and_slope(w2, valid, count, c2, a, ls):
    """``g(log s) = mean rho(w / sqrt s) - a`` and ``dg / dlog s``, accumulated in float64."""
    t = w2 * jnp.exp(-ls).astype(w2.dtype)
    u = t / c2.astype(w2.dtype)
    v = jnp.where(u <= 1.0, 1.0 - u, 0.0)
    v3 = v * v * v
    rho = t * v3 * v
    drho = -t * v3 * (1.0 - 5.0 * u)

    def mean(x):
        return jnp.sum(jnp.where(valid, x, 0.0), dtype=jnp.float64) / count

    return mean(rho) - a, mean(drho)


def _solve_bracketed(w2, valid, count, c2, a):
    """The largest root of g, bracketed from above (see :func:`biweight_scale`); where g has no
    root (see there), the maximiser of g."""
    ms = jnp.sum(jnp.where(valid, w2, 0.0), dtype=jnp.float64) / count
    hi0 = jnp.log(jnp.maximum(ms, jnp.finfo(jnp.float64).tiny) / a)
    log2 = jnp.log(2.0)

    def probe_cond(state):
        i, _, g, _, _ = state
        return (i < _MAX_PROBES) & (g < 0.0)

    def probe_body(state):
        i, ls, _, best_ls, best_g = state
        ls = ls - log2
        g = _g_and_slope(w2, valid, count, c2, a, ls)[0]
        better = g > best_g
        return i + 1, ls, g, jnp.where(better, ls, best_ls), jnp.where(better, g, best_g)

    init = (0, hi0, jnp.float64(-1.0), hi0, jnp.float64(-jnp.inf))
    _, lo, g_lo, best_ls, _ = jax.lax.while_loop(probe_cond, probe_body, init)
    hi = jnp.minimum(lo + log2, hi0)
    root = _newton(w2, valid, count, c2, a, lo, hi, 0.5 * (lo + hi), _MAX_NEWTON)
    return jax.lax.cond(g_lo >= 0.0, lambda: root, lambda: _maximise(w2, valid, count, c2, a, best_ls))


def _maximise(w2, valid, count, c2, a, ls0):
    """Golden-section search for the maximiser of g on [ls0 - log 2, ls0 + log 2] (the best probe
    and its neighbours), to 1e-10 in log s; returns (log s, g, slope) there."""
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0

    def g_of(ls):
        return _g_and_slope(w2, valid, count, c2, a, ls)[0]

    def body(_, lohi):
        lo, hi = lohi
        x1 = hi - inv_phi * (hi - lo)
        x2 = lo + inv_phi * (hi - lo)
        left = g_of(x1) >= g_of(x2)
        return jnp.where(left, lo, x1), jnp.where(left, x2, hi)

    lo, hi = jax.lax.fori_loop(0, 50, body, (ls0 - jnp.log(2.0), ls0 + jnp.log(2.0)))
    ls = 0.5 * (lo + hi)
    g, slope = _g_and_slope(w2, valid, count, c2, a, ls)
    return ls, g, slope


def _newton(w2, valid, count, c2, a, lo, hi, ls0, max_iter):
    """Newton on log s inside the bracket [lo, hi] (g(lo) >= 0 > g(hi)), bisecting when a step
    leaves it; returns (log s, g, slope) at the last iterate."""

    def cond(state):
        i, lo, hi, ls, step, _, _ = state
        return (i < max_iter) & (jnp.abs(step) > 1e-13) & (hi - lo > 1e-13)

    def body(state):
        i, lo, hi, ls, _, _, _ = state
        g, slope = _g_and_slope(w2, valid, count, c2, a, ls)
        lo = jnp.where(g >= 0.0, ls, lo)
        hi = jnp.where(g < 0.0, ls, hi)
        newton = ls - g / jnp.where(slope < 0.0, slope, -1.0)
        # Inclusive bounds: once the step is below the rounding of ls, newton equals ls, which
        # is now an end of the bracket; that is convergence (step 0), not a reason to bisect.
        ok = (slope < 0.0) & (newton >= lo) & (newton <= hi)
        new = jnp.where(ok, newton, 0.5 * (lo + hi))
        return i + 1, lo, hi, new, new - ls, g, slope

    init = (0, lo, hi, ls0, jnp.float64(1.0), jnp.float64(jnp.inf), jnp.float64(0.0))
    _, _, _, ls, _, g, slope = jax.lax.while_loop(cond, body, init)
    return ls, g, slope


def biweight_scale(w: Array, c: ArrayLike, a: ArrayLike, *, valid: Array | None = None, count: int | None = None) -> Array:
    """The biweight M-estimate of ``s = sigma^2`` of zero-mean coefficients ``w``: the largest
    root of ``g(s) = mean rho(w / sqrt s) - a``.

    g also vanishes at smaller s (where most points are rejected, and, for multimodal data, in
    between), so the root is bracketed from above: since rho(r) <= r^2, g < 0 for every
    ``s > mean(w^2) / a``; s is halved from there until g >= 0, and Newton's method on log s
    converges inside the bracket, bisecting when a step leaves it.

    For speed the root is first found on a strided subsample of about 2^16 points and then
    polished by Newton steps on all of ``w`` (quadratic convergence: a few passes); if the
    polish does not land on a root of the decreasing branch, the full bracketed search runs on
    all of ``w``. Sums are accumulated in float64 whatever the dtype of ``w``; ``valid`` masks
    the entries to use (``count`` of them, a static int).

    When so large a share of the coefficients are outliers that ``max_s g(s) < 0`` (rho is
    redescending: it rejects them, and the rest cannot reach the consistency constant ``a``),
    there is no root; the estimate is then the ``s`` that maximises ``g``, the scale at which the
    bulk of the coefficients is best described, instead of the degenerate ``s -> 0``.
    """
    n = w.shape[0]
    if valid is None:
        valid, count = jnp.ones(w.shape, bool), n
    c2 = jnp.asarray(c, jnp.float64) ** 2
    a = jnp.asarray(a, jnp.float64)
    w2 = w * w
    stride = max(1, count // _SUBSAMPLE)
    if stride == 1:
        return jnp.exp(_solve_bracketed(w2, valid, count, c2, a)[0])

    sub = w2[:count:stride]
    sub_valid = jnp.ones(sub.shape, bool)
    ls_sub = _solve_bracketed(sub, sub_valid, sub.shape[0], c2, a)[0]
    wide = jnp.float64(jnp.inf)
    ls, g, slope = _newton(w2, valid, count, c2, a, -wide, wide, ls_sub, _MAX_POLISH)
    converged = (jnp.abs(g) < 1e-9) & (slope < 0.0)
    ls = jax.lax.cond(converged, lambda: ls, lambda: _solve_bracketed(w2, valid, count, c2, a)[0])
    return jnp.exp(ls)
