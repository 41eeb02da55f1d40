"""Gauss-Markov (GM): the AR(1) x_{k+1} = phi x_k + eta_k, eta_k ~ N(0, sigma2), stationary start.

The sampled first-order Gauss-Markov (Ornstein-Uhlenbeck) process dx = -beta x dt + w dt with
white-noise intensity q (◇^2/s) has, at sampling frequency f (dt = 1/f),

    phi = exp(-beta dt),        sigma2 = q (1 - exp(-2 beta dt)) / (2 beta).

A correlation time tau = 1/beta of hours sampled at kHz puts phi within 1e-7 of 1 (and within
1e-12 for longer ones), so every formula here works with ``1 - phi`` and ``beta dt = -log(phi)``
computed without cancellation (log1p, expm1 and series).
"""

from __future__ import annotations

import math
from typing import ClassVar

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import LOG_NEG_LOG, Link, NoiseProcess, as_float, check_freq, check_positive, is_concrete
from .registry import register

_SERIES_TERMS = 24  # (1)^24/24! ~ 1.6e-24: the series below is exact to float64 for y <= 1


def _exp_remainder3(y: Array) -> Array:
    """``r(y) = exp(-y) - 1 + y - y^2/2 = sum_{k>=3} (-y)^k / k!`` for ``y >= 0``, to full precision.

    The series (Horner form) is used for ``y <= 1``, where the closed form cancels; for ``y > 1``
    the closed form loses at most a factor 16 (its terms are at most 16 |r(y)|).
    """
    small = y <= 1.0
    ys = jnp.where(small, y, 0.0)
    acc = jnp.ones_like(ys)
    for k in range(_SERIES_TERMS, 3, -1):
        acc = 1.0 - ys / k * acc
    series = -(ys**3) / 6.0 * acc
    yl = jnp.where(small, 1.0, y)
    direct = jnp.expm1(-yl) + yl - 0.5 * yl * yl
    return jnp.where(small, series, direct)


@jax.jit
def ar1_haar_wv(phi: ArrayLike, sigma2: ArrayLike, tau: ArrayLike, beta_dt: ArrayLike | None = None) -> Array:
    """Haar wavelet variance of a stationary AR(1) with innovation variance ``sigma2``.

    With ``m = tau / 2``::

        nu2 = 2 sigma2 [m - 3 phi - m phi^2 + 4 phi^(m+1) - phi^(2m+1)]
              / (tau^2 (1 - phi)^2 (1 - phi^2)).

    The bracket N(phi) has a triple root at phi = 1. For phi = exp(-b) > 0 it equals, exactly,
    ``-3 r(b) - m r(2b) + 4 r((m+1) b) - r((2m+1) b)`` with ``r`` the third-order remainder of
    exp(-y) (the constant, linear and quadratic terms cancel identically), which has no
    catastrophic cancellation when ``x = m b <= 1``; for ``x > 1`` (or ``phi <= 0``) the form
    ``N = m (1 - phi)(1 + phi) - phi (1 - a)(3 - a)``, ``a = phi^m``, is well conditioned.

    ``beta_dt = -log(phi)``, when known exactly (a GM built from its correlation time), replaces
    the one recovered from the rounded phi: near phi = 1 the float64 phi holds ``1 - phi`` only to
    ``1e-16 / (1 - phi)`` relative, which ``beta_dt`` and ``1 - phi = -expm1(-beta_dt)`` do not lose.

    Jitted (nested in the callers' programs, where XLA inlines it: the same operations): ``select``
    calls it once per GM slot and candidate inside its traces, and a nested jit traces it once per
    argument shape instead of every time (a warm-cache ``gmwm select`` at N = 1e6 spent about a quarter
    of its 15 s re-tracing it; ``results/bench_select_s5.md``).
    """
    phi = as_float(phi)
    sigma2 = as_float(sigma2)
    tau = as_float(tau)
    m = 0.5 * tau
    positive = phi > 0.0
    if beta_dt is None:
        one_m_phi = 1.0 - phi  # exact (Sterbenz) for phi in [0.5, 2]
        b = beta_dt_from_phi(jnp.where(positive, phi, 0.5))
    else:
        b = jnp.where(positive, as_float(beta_dt), 0.5)
        one_m_phi = jnp.where(positive, -jnp.expm1(-b), 1.0 - phi)
    x = m * b
    small = positive & (x <= 1.0)

    bs = jnp.where(small, b, 0.0)
    # the four remainders in one call: one traced series instead of four
    ys = jnp.stack(jnp.broadcast_arrays(bs, 2.0 * bs, (m + 1.0) * bs, (2.0 * m + 1.0) * bs))
    r = _exp_remainder3(ys)
    n_series = -3.0 * r[0] - m * r[1] + 4.0 * r[2] - r[3]
    # 1 - phi^m: -expm1(m log|phi|) avoids cancellation when |phi|^m is near 1; the sign of
    # phi^m for negative phi only matters when m is odd (m = 1, tau = 2).
    abs_phi = jnp.abs(phi)
    log_abs_phi = jnp.log(jnp.where(abs_phi > 0.0, abs_phi, 1.0))
    abs_a = jnp.where(abs_phi > 0.0, jnp.exp(m * log_abs_phi), 0.0)
    m_odd = jnp.mod(m, 2.0) == 1.0
    negative_a = (phi < 0.0) & m_odd
    one_m_a = jnp.where(negative_a, 1.0 + abs_a, jnp.where(abs_phi > 0.0, -jnp.expm1(m * log_abs_phi), 1.0))
    a = jnp.where(negative_a, -abs_a, abs_a)
    n_direct = m * one_m_phi * (1.0 + phi) - phi * one_m_a * (3.0 - a)

    numerator = jnp.where(small, n_series, n_direct)
    return 2.0 * sigma2 * numerator / (tau * tau * one_m_phi**3 * (1.0 + phi))


def beta_dt_from_phi(phi: Array) -> Array:
    """``beta dt = -log(phi)`` for 0 < phi < 1: through ``log1p(phi - 1)`` near 1 (where
    ``phi - 1`` is exact), through ``log`` below 1/2 (where ``phi - 1`` would round away phi)."""
    near_one = phi > 0.5
    return jnp.where(near_one, -jnp.log1p(jnp.where(near_one, phi, 1.0) - 1.0), -jnp.log(jnp.where(near_one, 0.5, phi)))


def _linear_recurrence(a: Array, b: Array) -> Array:
    """x_k = a_k x_{k-1} + b_k (x_{-1} = 0) by a parallel (log-depth) associative scan."""

    def combine(left, right):
        a_l, b_l = left
        a_r, b_r = right
        return a_l * a_r, a_r * b_l + b_r

    return jax.lax.associative_scan(combine, (a, b))[1]


@register
class GaussMarkov(NoiseProcess):
    """First-order Gauss-Markov process as an AR(1): autoregression ``phi`` and innovation
    variance ``sigma2`` (◇^2). Physical GM terms have 0 < phi < 1; any |phi| < 1 is a valid AR(1)
    for the wavelet variance and the simulator.
    """

    phi: Float[Array, "*batch"]
    sigma2: Float[Array, "*batch"]
    beta_dt: Float[Array, "*batch"]
    """``-log(phi) = beta / f``, carried exactly: phi near 1 cannot hold it (see :func:`ar1_haar_wv`)."""

    kind: ClassVar[str] = "GM"
    order: ClassVar[int] = 30
    title: ClassVar[str] = "Gauss–Markov"
    summary: ClassVar[str] = "correlated process with exponential memory."
    repeatable: ClassVar[bool] = True
    param_units: ClassVar[dict[str, str]] = {"phi": "1", "sigma2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√s", "tau": "s"}
    help_card: ClassVar[str] = r"""
<h5>1) Continuous-time model (Ornstein–Uhlenbeck / FOGM)</h5>
$$\frac{dx(t)}{dt} = -\beta\,x(t) + w(t)$$
$$\mathbb{E}[w(t)] = 0, \qquad \mathbb{E}[w(t)w(s)] = q\,\delta(t-s)$$
<p>where \(\beta>0\) is the decay rate and \(q\) is the continuous-time noise intensity.</p>
<h5>2) Sampling at frequency \(f\) and AR(1) reparametrization</h5>
$$t_k = k\Delta t, \qquad \Delta t = \frac{1}{f}, \qquad x_k := x(t_k).$$
<p>Over one sampling interval, the solution can be written as a deterministic decay term plus a driven term:</p>
$$x_{k+1} = e^{-\beta\Delta t}\,x_k + \int_{t_k}^{t_{k+1}} e^{-\beta(t_{k+1}-s)}\,w(s)\,ds.$$
<p>Define the AR(1) parameters</p>
$$\phi := e^{-\beta\Delta t}, \qquad \eta_k := \int_{t_k}^{t_{k+1}} e^{-\beta(t_{k+1}-s)}\,w(s)\,ds,$$
<p>which yields the discrete-time AR(1) form</p>
$$x_{k+1} = \phi x_k + \eta_k, \qquad \eta_k \sim \mathcal{N}(0,\sigma^2).$$
<p>Using \(\mathbb{E}[w(t)w(s)]=q\delta(t-s)\), the innovation variance is</p>
$$\sigma^2 = \mathrm{Var}(\eta_k) = \frac{q}{2\beta}\left(1-e^{-2\beta\Delta t}\right).$$
<h5>3) Parameter conversion</h5>
<ul><li>Estimated parameters (discrete): \(\phi\) and \(\sigma^2\).</li>
<li>Continuous decay rate: $$\beta = -\frac{\log(\phi)}{\Delta t}.$$</li>
<li>Continuous intensity: $$q = \frac{2\beta\sigma^2}{1-e^{-2\beta\Delta t}}.$$</li>
<li>Returned GM parameters in the KF table: \(\sqrt{q}\) and \(1/\beta\).</li></ul>
<p>The quantity \(1/\beta\) is often called the correlation time, commonly denoted by \(\tau\).</p>
<p>Units</p>
$$[\beta] = \frac{1}{\mathrm{s}}, \qquad \left[\frac{1}{\beta}\right]=\mathrm{s}.$$
$$[q] = \frac{\diamond^2}{\mathrm{s}}, \qquad \left[\sqrt{q}\right] = \frac{\diamond}{\sqrt{\mathrm{s}}}
= \frac{\diamond}{\mathrm{s}\sqrt{\mathrm{Hz}}}.$$
"""
    amplitude_index: ClassVar[int] = 1
    param_links: ClassVar[dict[str, Link]] = {"phi": LOG_NEG_LOG}
    kf_positive: ClassVar[tuple[str, ...]] = ("tau",)

    def __init__(self, phi: ArrayLike, sigma2: ArrayLike, beta_dt: ArrayLike | None = None):
        """``GaussMarkov(phi, sigma2)``; ``beta_dt = -log(phi)`` is derived from phi unless given
        (exactly) by the caller."""
        self.phi = as_float(phi)
        self.sigma2 = as_float(sigma2)
        if beta_dt is None:
            positive = self.phi > 0.0
            beta_dt = jnp.where(positive, beta_dt_from_phi(jnp.where(positive, self.phi, 0.5)), jnp.inf)
        self.beta_dt = as_float(beta_dt)

    def __check_init__(self):
        if is_concrete(self.phi):
            p = jnp.asarray(self.phi)
            if not bool(jnp.all(jnp.isfinite(p) & (jnp.abs(p) < 1.0))):
                shown = p.item() if p.ndim == 0 else p.tolist()
                raise ValueError(f"GM: phi must satisfy |phi| < 1 (a stationary AR(1)), got {shown!r}")
        check_positive(self.kind, "sigma2", self.sigma2)

    @classmethod
    def from_continuous(cls, sqrt_q: ArrayLike, tau: ArrayLike, freq: ArrayLike) -> GaussMarkov:
        """``phi = exp(-beta dt)``, ``sigma2 = q (1 - exp(-2 beta dt)) / (2 beta)``, ``beta = 1/tau``.

        ``sqrt_q`` in ◇/√s, correlation time ``tau`` in s, ``freq`` in Hz.
        """
        check_freq(freq)
        check_positive(cls.kind, "sqrt_q", sqrt_q)
        check_positive(cls.kind, "tau", tau)
        q = jnp.square(as_float(sqrt_q))
        beta_dt = 1.0 / (as_float(tau) * freq)
        phi = jnp.exp(-beta_dt)
        sigma2 = q * as_float(tau) * 0.5 * -jnp.expm1(-2.0 * beta_dt)
        return cls(phi, sigma2, beta_dt)

    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """``beta = -log(phi) f``, ``q = 2 beta sigma2 / (1 - exp(-2 beta dt))``; returns
        ``sqrt_q`` (◇/√s) and the correlation time ``tau = 1/beta`` (s). Requires 0 < phi < 1.
        """
        check_freq(freq)
        if is_concrete(self.phi) and not bool(jnp.all(self.phi > 0.0)):
            raise ValueError(
                f"GM: phi = {jnp.asarray(self.phi).tolist()!r} <= 0 has no continuous-time Gauss-Markov "
                "equivalent (it needs 0 < phi < 1)"
            )
        beta_dt = self.beta_dt
        beta = beta_dt * freq
        q = 2.0 * beta * self.sigma2 / -jnp.expm1(-2.0 * beta_dt)
        return {"sqrt_q": jnp.sqrt(q), "tau": 1.0 / beta}

    @property
    def stationary_variance(self) -> Array:
        """``sigma2 / (1 - phi^2)`` (◇^2), ``1 - phi^2 = -expm1(-2 beta dt)`` for 0 < phi < 1."""
        one_m_phi2 = jnp.where(self.phi > 0.0, -jnp.expm1(-2.0 * self.beta_dt), (1.0 - self.phi) * (1.0 + self.phi))
        return self.sigma2 / one_m_phi2

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """``4 sin^2(pi f) sigma2 / (1 - 2 phi cos(2 pi f) + phi^2)``, the denominator written as
        ``(1 - phi)^2 + 4 phi sin^2(pi f)`` to stay exact for phi near 1."""
        s2 = jnp.square(jnp.sin(jnp.pi * as_float(f)))
        one_m_phi = jnp.where(self.phi > 0.0, -jnp.expm1(-self.beta_dt), 1.0 - self.phi)
        return 4.0 * s2 * self.sigma2 / (jnp.square(one_m_phi) + 4.0 * self.phi * s2)

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """The AR(1) Haar wavelet variance; see :func:`ar1_haar_wv`."""
        return ar1_haar_wv(self.phi, self.sigma2, tau, self.beta_dt)

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``x_0 ~ N(0, sigma2/(1-phi^2))``, ``x_{k+1} = phi x_k + eta_k``, by a parallel scan."""
        dtype = self.sigma2.dtype
        z = jax.random.normal(key, (n,), dtype=dtype)
        scale = jnp.sqrt(self.sigma2)
        b = scale * z
        b = b.at[0].set(jnp.sqrt(self.stationary_variance) * z[0])
        a = jnp.broadcast_to(self.phi.astype(dtype), (n,))
        return _linear_recurrence(a, b)

    def to_unconstrained(self) -> Float[Array, " 2"]:
        # phi = exp(-exp(u0)) keeps 0 < phi < 1 and resolves phi near 1 through beta dt.
        return jnp.stack([jnp.log(self.beta_dt), jnp.log(self.sigma2)])

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 2"]) -> GaussMarkov:
        beta_dt = jnp.exp(u[0])
        return cls(jnp.exp(-beta_dt), jnp.exp(u[1]), beta_dt)

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """``log(beta dt) = v_0`` (phi's link), ``log sigma2 = v_1``; KF ``log sqrt_q = (log 2 + v_0 +
        log f + v_1 - log(1 - exp(-2 beta dt))) / 2`` (from ``q = 2 beta sigma2 / (1 - exp(-2 beta dt))``)
        and ``log tau = -v_0 - log f``: computed from ``log(beta dt)`` directly, never through phi,
        which rounds to 1 for long correlation times."""
        beta_dt = jnp.exp(v[0])
        log_q = math.log(2.0) + v[0] + log_f + v[1] - jnp.log(-jnp.expm1(-2.0 * beta_dt))
        return [v[0], v[1]], [0.5 * log_q, -v[0] - log_f]
