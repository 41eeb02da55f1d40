"""The interface every noise process implements, and the boundary checks they share.

Units follow the seed's convention: ``◇`` is the base unit of the signal (rad/s for a gyroscope,
m/s^2 for an accelerometer); scales ``tau`` of the wavelet variance are in samples.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from typing import ClassVar, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray


def as_float(x: ArrayLike) -> Float[Array, "..."]:
    """Converter for module fields: a float64 array (float32 stays float32 if asked for)."""
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.float64)


def is_concrete(x) -> bool:
    """Whether ``x`` holds values (not a tracer under jit/vmap), so that it can be checked now."""
    return not isinstance(x, jax.core.Tracer)


def check_positive(kind: str, name: str, value) -> None:
    """Raise ``ValueError`` naming ``value`` unless every entry is finite and > 0.

    Only concrete values are checked: inside ``jit``/``vmap`` the estimator keeps parameters
    positive by construction (log transforms), so there is nothing to check there.
    """
    if is_concrete(value):
        v = jnp.asarray(value)
        if not bool(jnp.all(jnp.isfinite(v) & (v > 0))):
            raise ValueError(f"{kind}: {name} must be finite and > 0, got {_show(v)}")


def check_finite(kind: str, name: str, value) -> None:
    if is_concrete(value):
        v = jnp.asarray(value)
        if not bool(jnp.all(jnp.isfinite(v))):
            raise ValueError(f"{kind}: {name} must be finite, got {_show(v)}")


def check_freq(freq) -> None:
    """Sampling frequencies are in Hz and must be finite and > 0."""
    if is_concrete(freq):
        f = jnp.asarray(freq)
        if not bool(jnp.all(jnp.isfinite(f) & (f > 0))):
            raise ValueError(f"sampling frequency freq must be finite and > 0 Hz, got {_show(f)}")


def _show(v) -> str:
    return repr(v.item()) if v.ndim == 0 else repr(v.tolist())


class Link(NamedTuple):
    """The link ``l = g(theta)`` of a parameter, the scale on which the estimator builds its
    intervals (``l_hat -/+ z se``, mapped back), chosen so that ``l`` is unbounded and an interval
    never leaves the parameter's domain.

    ``inverse`` maps ``l`` back (arrays, traceable); ``inverse_float`` does the same for a Python
    float and returns ``None`` where the bound lies beyond float64 (an interval unbounded above);
    ``decreasing`` says that theta decreases as ``l`` grows (the bounds swap).
    """

    name: str
    inverse: Callable[[Array], Array]
    inverse_float: Callable[[float], float | None]
    decreasing: bool = False


LOG = Link("log", jnp.exp, lambda v: math.exp(max(v, -745.0)) if v < 709.0 else None)
"""``l = log(theta)`` for a positive parameter (variances, sqrt_q, tau, omega, Q, |mu|)."""
LOG_NEG_LOG = Link(
    "log(-log)", lambda v: jnp.exp(-jnp.exp(v)), lambda v: math.exp(-math.exp(min(v, 709.0))), decreasing=True
)
"""``l = log(-log theta)`` for 0 < theta < 1 (the AR(1) coefficient phi = exp(-beta dt): l = log(beta dt))."""

SAMPLING_CARD = r"""$$t_k = k\Delta t, \qquad \Delta t = \frac{1}{f}$$"""
"""The sampling relation shared by the help cards (LaTeX, typeset by the app's KaTeX)."""


class NoiseProcess(eqx.Module):
    """A discrete-time stochastic process of the GMWM model family.

    Subclasses hold their discrete parameters as fields named as in the seed (``sigma2``,
    ``gamma2``, ``phi``, ``mu``, ``q2``) and implement the same few methods, so that the
    estimator, the simulator and the reports speak to every process through this interface.
    Fields may carry leading batch dimensions (for ``vmap`` or broadcasting over parameters).

    The class declares, once, everything the rest of the testbed needs to know about the process
    (model strings, IMU specs, the estimator's intervals, model selection, the app, the reports):
    its kind, whether it may repeat, its parameters with units and links, its help card; it is
    made known by :func:`sim.imu_models.registry.register`.
    """

    kind: eqx.AbstractClassVar[str]
    """Short name used in model strings: ``WN``, ``RW``, ``GM``, ``DR`` or ``QN``."""
    order: eqx.AbstractClassVar[int]
    """Position in the canonical order of a model's terms (WN 10, QN 20, GM 30, RW 40, DR 50)."""
    title: eqx.AbstractClassVar[str]
    """Long name, e.g. ``White Noise``."""
    summary: eqx.AbstractClassVar[str]
    """One line for the app's list of processes."""
    repeatable: ClassVar[bool] = False
    """Whether a model may hold the process more than once (GM); two copies of the others would be
    unidentifiable."""
    param_units: eqx.AbstractClassVar[dict[str, str]]
    """The discrete (estimated) parameters with their units, in the order of ``to_unconstrained``."""
    kf_units: eqx.AbstractClassVar[dict[str, str]]
    """Kalman-filter (continuous-time) parameter names with their units, ``◇`` the signal's unit."""
    param_links: ClassVar[dict[str, Link]] = {}
    """The link of each discrete parameter for intervals (:data:`LOG` where not named)."""
    kf_links: ClassVar[dict[str, Link]] = {}
    """The link of each KF parameter for intervals (:data:`LOG` where not named)."""
    help_card: eqx.AbstractClassVar[str]
    """The help card (HTML with LaTeX between ``$$``/``\\( \\)``): model, sampling, conversion, units."""
    wv_fourth_cumulant: ClassVar[float | None] = None
    """For a non-Gaussian process, ``144 kappa_4`` of its driving noise (see
    :func:`estimator.inference.model_covariance`); ``None`` for a Gaussian or deterministic one."""
    linear_trend: ClassVar[bool] = False
    """True for a deterministic linear trend (DR): its Haar coefficients are a constant ``c_j`` per scale,
    whose cross term ``2 c_j mean_t W_{j,t}`` with the stochastic part adds to the covariance of the WV
    (:mod:`estimator.trend`)."""
    in_default_candidates: ClassVar[bool] = True
    """Whether ``gmwm select``'s default candidate set includes the process (False for a term a user
    adds when the data show it, such as a resonance: OS)."""
    kf_positive: ClassVar[tuple[str, ...]] = ()
    kf_below_nyquist: ClassVar[tuple[str, ...]] = ()
    """KF parameters that are frequencies (Hz) and must lie below the Nyquist frequency of the rate the
    process is sampled at (OS's f0): an IMU specification checks them against its freq, or its chain's
    internal_freq."""
    """KF parameters that are not amplitudes (GM's tau) and may not be 0 in an IMU specification,
    where a zero amplitude means an absent term."""
    param_names: ClassVar[tuple[str, ...]]
    """Names of the discrete parameters (the keys of ``param_units``)."""
    amplitude_index: ClassVar[int] = 0
    """Index in ``to_unconstrained`` of ``log(a)``, where the wavelet variance is proportional to
    ``a`` with the other parameters fixed (sigma2, gamma2, q2, mu^2). The estimator uses it to
    solve for all amplitudes at once as a linear (non-negative least-squares) problem."""

    @abc.abstractmethod
    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """The Kalman-filter table entries at sampling frequency ``freq`` (Hz)."""

    @abc.abstractmethod
    def difference_spectrum(self, f: ArrayLike) -> Array:
        """Spectral density of the first difference ``x_k - x_{k-1}`` at frequency ``f``
        (cycles/sample, |f| <= 1/2; ◇^2 per cycle/sample), normalised so that its integral over
        (-1/2, 1/2) is the difference's variance. Finite for every process, random walk included;
        the spectrum of x itself is this divided by ``4 sin^2(pi f)``. Zero for a deterministic term."""

    @abc.abstractmethod
    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """Closed-form Haar (MODWT) wavelet variance at dyadic scales ``tau`` (samples)."""

    @abc.abstractmethod
    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``n`` samples of the process, exactly by its discrete formulas."""

    @abc.abstractmethod
    def to_unconstrained(self) -> Float[Array, " p"]:
        """The parameters mapped to R^p (log variances, ...), for optimisation."""

    @classmethod
    @abc.abstractmethod
    def from_unconstrained(cls, u: Float[Array, " p"]) -> NoiseProcess:
        """Inverse of ``to_unconstrained``."""

    @classmethod
    @abc.abstractmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """The link values of the discrete and of the KF parameters (in the order of
        ``param_units`` and ``kf_units``) at the unconstrained parameters ``v`` of this process,
        ``log_f`` the log of the sampling frequency (Hz); exact and differentiable, for the
        delta method. They are inverted by :meth:`param_link` / :meth:`kf_link`."""

    @classmethod
    def param_link(cls, name: str) -> Link:
        return cls.param_links.get(name, LOG)

    @classmethod
    def kf_link(cls, name: str) -> Link:
        return cls.kf_links.get(name, LOG)

    @classmethod
    def card_title(cls) -> str:
        return f"{cls.title} ({cls.kind})"

    @property
    def params(self) -> dict[str, Array]:
        """The discrete parameters by name."""
        return {name: getattr(self, name) for name in self.param_names}

    n_params: ClassVar[int]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        units = cls.__dict__.get("param_units")
        if isinstance(units, dict):
            cls.param_names = tuple(units)
            cls.n_params = len(units)
