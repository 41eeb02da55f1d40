"""Quantization noise (QN): x_k = sqrt(12 q2) (Y_k - Y_{k-1}), Y_k ~ U(0, 1) i.i.d."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import NoiseProcess, as_float, check_positive


class QuantizationNoise(NoiseProcess):
    """Quantization of step ``Q`` (◇); parameter ``q2 = Q^2`` (◇^2), the same at every frequency."""

    q2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "QN"
    param_names: ClassVar[tuple[str, ...]] = ("q2",)
    kf_units: ClassVar[dict[str, str]] = {"Q": "◇"}

    def __check_init__(self):
        check_positive(self.kind, "q2", self.q2)

    @classmethod
    def from_continuous(cls, Q: ArrayLike, freq: ArrayLike | None = None) -> QuantizationNoise:
        """``q2 = Q^2``; ``freq`` is accepted for a uniform interface and not used."""
        del freq
        check_positive(cls.kind, "Q", Q)
        return cls(jnp.square(as_float(Q)))

    def to_continuous(self, freq: ArrayLike | None = None) -> dict[str, Array]:
        """``Q = sqrt(q2)`` in ◇ (independent of the sampling frequency)."""
        del freq
        return {"Q": jnp.sqrt(self.q2)}

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """``16 sin^4(pi f) q2``: x is the difference of white noise of variance q2 (12 q2 var(Y))."""
        return 16.0 * jnp.square(jnp.square(jnp.sin(jnp.pi * as_float(f)))) * self.q2

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``nu2(tau) = 6 q2 / tau^2``."""
        tau = as_float(tau)
        return 6.0 * self.q2 / (tau * tau)

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``x_k = sqrt(12 q2) (Y_k - Y_{k-1})`` from ``n + 1`` uniforms."""
        y = jax.random.uniform(key, (n + 1,), dtype=self.q2.dtype)
        return jnp.sqrt(12.0 * self.q2) * (y[1:] - y[:-1])

    def to_unconstrained(self) -> Float[Array, " 1"]:
        return jnp.log(self.q2)[None]

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 1"]) -> QuantizationNoise:
        return cls(jnp.exp(u[0]))
