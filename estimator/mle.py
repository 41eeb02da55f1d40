"""A maximum-likelihood reference estimator: the Whittle likelihood of the first differences.

With ``d_k = x_k - x_{k-1}`` (M = N - 1 samples), its periodogram ``I_l = |sum_k d_k e^{-2 pi i l k / M}|^2 / M``
(one FFT per recording) and ``S(f; u)`` the model's ``difference_spectrum``, the estimator minimises

    L(u) = 1/M sum_{l in G} w_l [log S_M(f_l; u) + I_l / S_M(f_l; u)],   f_l = l / M,

with ``S_M = E[I_l]`` the *expected periodogram* of M differences (the debiased Whittle likelihood of
Sykulski et al., Biometrika 2019), computed by one FFT of ``(1 - h/M) gamma(h)`` from the closed-form
autocovariances of the differences (:func:`estimator.crlb.difference_autocov`); it removes the
leakage bias of the plain spectrum at short lengths.

Models without a random walk are fitted on x itself (less its least-squares line with DR), with the
expected periodogram from the autocovariances of x: the differences' DFT carries the edge term below,
which there dominates the lowest ordinates (seen: WN sqrt_q of WN+DR with 1.45x the CRLB's variance on
the differences, at N = 4096). Known limit with a random walk (not fixed): the DFT of the differences
of a stationary part y carries the edge term
``z_l (y_M - y_0)``, one random variable common to every ordinate, of power ``2 var(y) / M``. Where a
random walk's ``gamma2`` is not large against it (a small RW under a large WN, ``gamma2 M / (2 sigma2)``
of order 10), its errors do not average out over the low ordinates and the Whittle ML estimate of the
RW is less efficient than the CRLB (seen: rel. SD 7.5% against a bound of 5.0% for WN+RW at 100 Hz,
``gamma2 / sigma2 = 9e-4``, N = 26,871). The exact Gaussian likelihood (a Kalman filter) has no such
term; it is the remedy, not built here.

over the same unconstrained parameters as the GMWM fit (log variances, ``log(beta dt)``;
:mod:`estimator.layout`), started from the GMWM fit, by BFGS (optimistix) with exact gradients.
``G`` is the half grid ``0 < l <= M/2`` (weights 2, and 1 at Nyquist), plus ``l = 0`` when the model has a
random walk and no drift (``S(0) = gamma2 > 0``, the mean of the differences known to be zero).
The Whittle likelihood is the Gaussian likelihood up to terms that vanish relative to it as M grows;
its estimator is asymptotically efficient for Gaussian series, i.e. attains the CRLB of
:mod:`estimator.crlb`. Quantization noise is treated as Gaussian with its spectrum (the same
approximation the CRLB makes).

Drift is estimated apart (the mean and the covariance parameters are orthogonal): with a random walk
in the model the mean of the differences ``(x_{N-1} - x_0) / (N - 1)`` (efficient when the random walk
sets the zero-frequency spectrum), without one the least-squares slope of x (efficient for a
stationary remainder, Grenander 1954). Like the GMWM fit it reports ``|mu|``.

``fit_mle`` returns an :class:`MLEFit` whose ``kf()`` and ``to_dict()`` have the shape of a GMWM fit's,
so that reports and the harness treat both alike. The core (:func:`mle_core`) is jit-compiled and
vmappable over recordings (:func:`fit_mle_many`).
"""

from __future__ import annotations

from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from sim.imu_models import NoiseModel, check_freq

from .core import components_json
from .crlb import difference_autocov, whittle_information
from .gmwm import fit, fit_many
from .layout import Layout, layout_of

AMPLITUDE_FLOOR = 1e-12
"""A component's log-amplitude may not fall below that of ``AMPLITUDE_FLOOR`` times the series'
difference variance (the likelihood is flat there; the component is then at its boundary)."""


def levels_mode(layout: Layout) -> bool:
    """True for a model without a random walk: x itself is stationary (after its trend), and the
    likelihood is that of x, whose DFT has no edge term (see the module docstring)."""
    return "RW" not in layout.kinds


def analysed_series(layout: Layout, x: Float[Array, " N"]) -> Float[Array, " M"]:
    """The differences (a model with RW), or x less its least-squares line (DR) or as it is (the
    ordinate l = 0, which holds the mean, is not used)."""
    if not levels_mode(layout):
        return jnp.diff(x)
    if "DR" in layout.kinds:
        n = x.shape[0]
        k = jnp.arange(n, dtype=x.dtype) - 0.5 * (n - 1)
        slope = jnp.sum(k * (x - jnp.mean(x))) / jnp.sum(k * k)
        return x - slope * k
    return x


def periodogram(x: Float[Array, " N"]) -> Float[Array, " H"]:
    """``I_l = |sum_k x_k e^{-2 pi i l k / M}|^2 / M`` for ``l = 0..floor(M/2)`` (◇^2 per cycle/sample)."""
    return jnp.square(jnp.abs(jnp.fft.rfft(x))) / x.shape[0]


def level_autocov(comp, h: Array) -> Array:
    """Autocovariance of x itself at lags ``h >= 0`` (stationary processes only): WN ``sigma2 delta_h``,
    QN ``q2 (2 delta_h - delta_{h-1})``, GM ``sigma2 phi^h / (1 - phi^2)``."""
    if comp.kind == "WN":
        return jnp.where(h == 0, comp.sigma2, 0.0)
    if comp.kind == "QN":
        return comp.q2 * jnp.where(h == 0, 2.0, jnp.where(h == 1, -1.0, 0.0))
    if comp.kind == "GM":
        return comp.stationary_variance * jnp.exp(-comp.beta_dt * h)
    return jnp.zeros_like(h)


def _weights(layout: Layout, m: int) -> Array:
    ls = jnp.arange(m // 2 + 1)
    w = jnp.where(2 * ls == m, 1.0, 2.0)
    use0 = "RW" in layout.kinds and "DR" not in layout.kinds
    return w.at[0].set(1.0 if use0 else 0.0)


def _stochastic_spectrum(layout: Layout, u, f):
    return sum(c.difference_spectrum(f) for c in layout.components(u) if c.kind != "DR")


def expected_periodogram(layout: Layout, u, m: int) -> Array:
    """``E[I_l] = gamma(0) + 2 sum_{0<h<M} (1 - h/M) gamma(h) cos(2 pi l h / M)`` for ``l = 0..M/2``,
    from the closed-form autocovariances of the differences (one FFT)."""
    h = jnp.arange(m, dtype=jnp.float64)
    acov = level_autocov if levels_mode(layout) else difference_autocov
    gam = sum(acov(c, h) for c in layout.components(u) if c.kind != "DR")
    c = (1.0 - h / m) * gam
    return 2.0 * jnp.real(jnp.fft.rfft(c)) - c[0]


def whittle_objective(layout: Layout, u, pgram, m: int, lower):
    """``L(u)`` of the module docstring (per difference sample), with the expected periodogram."""
    u = jnp.maximum(layout.clamp(u), lower)
    w = _weights(layout, m)
    s = expected_periodogram(layout, u, m)
    s = jnp.where(w > 0, s, 1.0)
    return jnp.sum(w * (jnp.log(s) + pgram / s)) / m


def stoch_mask(layout: Layout) -> Array:
    """1 on the rows and columns of the stochastic parameters, and on the drift's diagonal (the drift
    is estimated apart; its unit entry keeps the preconditioner regular)."""
    own = jnp.asarray([k != "DR" for k, (a, b) in zip(layout.kinds, layout.slices, strict=True) for _ in range(a, b)])
    mask = jnp.outer(own, own).astype(jnp.float64)
    return mask + jnp.diag(jnp.where(own, 0.0, 1.0))


def drift_estimate(layout: Layout, x) -> Array:
    """``|mu_hat|`` per sample: mean of the differences with a random walk, else the LS slope."""
    n = x.shape[0]
    if "RW" in layout.kinds:
        mu = (x[-1] - x[0]) / (n - 1)
    else:
        k = jnp.arange(n, dtype=x.dtype) - 0.5 * (n - 1)
        mu = jnp.sum(k * (x - jnp.mean(x))) / jnp.sum(k * k)
    return jnp.abs(mu)


class MLEFit(eqx.Module):
    """A Whittle maximum-likelihood fit (the fields that a GMWM fit's reports read).

    Attributes:
        model: the fitted :class:`NoiseModel` (GM terms by increasing correlation time, ``|mu|``).
        freq: the sampling frequency (Hz) of the KF table.
        u: the unconstrained parameters; u0 those of the GMWM start.
        objective: ``L(u)`` at the optimum (per difference sample); start_objective at the start.
        converged: BFGS met its tolerance; num_steps its steps.
        at_boundary: per component, amplitude at its floor (not supported by the data).
    """

    model: NoiseModel
    freq: Float[Array, ""]
    u: Float[Array, " p"]
    u0: Float[Array, " p"]
    objective: Float[Array, ""]
    start_objective: Float[Array, ""]
    converged: Bool[Array, ""]
    num_steps: Int[Array, ""]
    at_boundary: Bool[Array, " K"]
    n: int = eqx.field(static=True)

    @property
    def kinds(self) -> tuple[str, ...]:
        return self.model.kinds

    def kf(self) -> list[dict[str, Array]]:
        """The Kalman-filter table, as ``GMWMFit.kf``."""
        return self.model.to_continuous(self.freq)

    def to_dict(self) -> dict:
        """The JSON object of ``gmwm fit --method mle --json`` (keys of the GMWM object that apply)."""
        comps = components_json(self.model, self.kf(), self.at_boundary)
        return {
            "model": "+".join(self.kinds),
            "method": "mle",
            "freq": float(self.freq),
            "n": self.n,
            "objective": float(self.objective),
            "converged": bool(self.converged),
            "num_steps": int(self.num_steps),
            "components": comps,
        }


@partial(jax.jit, static_argnames=("layout", "max_steps", "rtol"))
def mle_core(x, u0, layout: Layout, freq, max_steps: int = 256, rtol: float = 1e-8) -> MLEFit:
    """The Whittle ML fit of one series from the start ``u0`` (jit; vmap over ``x`` and ``u0``)."""
    n = x.shape[0]
    series = analysed_series(layout, x)
    m = series.shape[0]
    pgram = periodogram(series)
    var_d = jnp.mean(jnp.square(jnp.diff(x)))
    amp = jnp.asarray(layout.amplitude)
    stoch = jnp.asarray([k != "DR" for k in layout.kinds])
    lower = jnp.full(layout.n_params, -jnp.inf).at[amp].set(jnp.where(stoch, jnp.log(AMPLITUDE_FLOOR * var_d), -jnp.inf))
    u0 = jnp.maximum(layout.clamp(u0), lower + 1.0)

    def objective(u, args):
        return whittle_objective(layout, u, pgram, m, lower)

    # Precondition by the Whittle information at the start, F = V diag(e) V^T: in v = diag(e)^1/2 V^T u
    # the Hessian of the log-likelihood M L / 2 is close to the identity, so BFGS takes few steps and its
    # tolerances are in units of a standard deviation. Flat directions (a component the data do not
    # support) are floored at 1e-10 of the largest eigenvalue.
    info = whittle_information(layout, u0, n) * stoch_mask(layout)
    e, vecs = jnp.linalg.eigh(info)
    e = jnp.maximum(e, 1e-10 * e[-1])
    to_u = vecs / jnp.sqrt(e)[None, :]
    to_v = (vecs * jnp.sqrt(e)[None, :]).T

    def scaled(v, args):
        return 0.5 * m * objective(u0 + to_u @ v, args)

    solver = optx.BFGS(rtol=rtol, atol=rtol)
    sol = optx.minimise(scaled, solver, jnp.zeros_like(u0), max_steps=max_steps, throw=False)
    del to_v
    u = jnp.maximum(layout.clamp(u0 + to_u @ sol.value), lower)
    obj, obj0 = objective(u, None), objective(u0, None)
    keep = obj <= obj0
    u = jnp.where(keep, u, u0)
    if "DR" in layout.kinds:
        j = layout.slices[layout.kinds.index("DR")][0]
        u = u.at[j].set(jnp.log(jnp.square(drift_estimate(layout, x))))
    u = layout.sort_gm(u)
    edge = jnp.asarray(
        [(u[a] <= lower[a] + 1e-6) if k != "DR" else False for k, a in zip(layout.kinds, layout.amplitude, strict=True)]
    )
    return MLEFit(
        model=NoiseModel(layout.components(u)),
        freq=jnp.asarray(freq, jnp.float64),
        u=u,
        u0=u0,
        objective=jnp.minimum(obj, obj0),
        start_objective=obj0,
        converged=sol.result == optx.RESULTS.successful,
        num_steps=sol.stats["num_steps"],
        at_boundary=edge,
        n=n,
    )


def _check(x, model: str, freq):
    check_freq(freq)
    layout = layout_of(model)
    if layout.kinds == ("DR",):
        raise ValueError("model 'DR' alone has no stochastic part to fit by likelihood; add a noise term")
    return layout


def fit_mle(x: ArrayLike, model: str, freq: float, *, max_steps: int = 256, rtol: float = 1e-8, **gmwm_kw) -> MLEFit:
    """Whittle ML fit of ``model`` (e.g. ``"WN+GM+RW"``) to the series ``x`` sampled at ``freq`` Hz,
    started from ``estimator.gmwm.fit(x, model, freq, **gmwm_kw)``."""
    layout = _check(x, model, freq)
    start = fit(x, model, freq, **gmwm_kw)
    return mle_core(jnp.asarray(x, jnp.float64), start.u, layout, freq, max_steps, rtol)


def fit_mle_many(xs: ArrayLike, model: str, freq: float, *, max_steps: int = 256, rtol: float = 1e-8, **gmwm_kw) -> MLEFit:
    """:func:`fit_mle` for a (B, N) batch, one vmapped computation (GMWM starts from ``fit_many``)."""
    layout = _check(xs, model, freq)
    xs = jnp.asarray(xs, jnp.float64)
    start = fit_many(xs, model, freq, **gmwm_kw)
    run = jax.vmap(lambda x, u0: mle_core(x, u0, layout, freq, max_steps, rtol))
    return run(xs, start.u)
