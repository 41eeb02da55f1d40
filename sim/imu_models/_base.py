"""The interface every noise process implements, and the boundary checks they share.

Units follow the seed's convention: ``◇`` is the base unit of the signal (rad/s for a gyroscope,
m/s^2 for an accelerometer); scales ``tau`` of the wavelet variance are in samples.
"""

from __future__ import annotations

import abc
from typing import ClassVar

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


class NoiseProcess(eqx.Module):
    """A discrete-time stochastic process of the GMWM model family.

    Subclasses hold their discrete parameters as fields named as in the seed (``sigma2``,
    ``gamma2``, ``phi``, ``mu``, ``q2``) and implement the same few methods, so that the
    estimator, the simulator and the reports speak to every process through this interface.
    Fields may carry leading batch dimensions (for ``vmap`` or broadcasting over parameters).
    """

    kind: eqx.AbstractClassVar[str]
    """Short name used in model strings: ``WN``, ``RW``, ``GM``, ``DR`` or ``QN``."""
    param_names: eqx.AbstractClassVar[tuple[str, ...]]
    """Names of the discrete (estimated) parameters, in the order of ``to_unconstrained``."""
    kf_units: eqx.AbstractClassVar[dict[str, str]]
    """Kalman-filter (continuous-time) parameter names with their units, ``◇`` the signal's unit."""
    amplitude_index: ClassVar[int] = 0
    """Index in ``to_unconstrained`` of ``log(a)``, where the wavelet variance is proportional to
    ``a`` with the other parameters fixed (sigma2, gamma2, q2, mu^2). The estimator uses it to
    solve for all amplitudes at once as a linear (non-negative least-squares) problem."""

    @abc.abstractmethod
    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """The Kalman-filter table entries at sampling frequency ``freq`` (Hz)."""

    @abc.abstractmethod
    @abc.abstractmethod
    def difference_spectrum(self, f: ArrayLike) -> Array:
        """Spectral density of the first difference ``x_k - x_{k-1}`` at frequency ``f``
        (cycles/sample, |f| <= 1/2; ◇^2 per cycle/sample), normalised so that its integral over
        (-1/2, 1/2) is the difference's variance. Finite for every process, random walk included;
        the spectrum of x itself is this divided by ``4 sin^2(pi f)``. Zero for a deterministic term."""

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

    @property
    def params(self) -> dict[str, Array]:
        """The discrete parameters by name."""
        return {name: getattr(self, name) for name in self.param_names}

    n_params: ClassVar[int]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        names = cls.__dict__.get("param_names")
        if isinstance(names, tuple):
            cls.n_params = len(names)
