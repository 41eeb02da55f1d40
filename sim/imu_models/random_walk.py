"""Random walk (RW): x_{k+1} = x_k + eta_k, eta_k ~ N(0, gamma2), x_0 = 0."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import NoiseProcess, as_float, check_freq, check_positive


class RandomWalk(NoiseProcess):
    """Sampled integral of white noise of intensity ``q`` (◇^2/s).

    Discrete increment variance ``gamma2 = q / f`` (◇^2).
    """

    gamma2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "RW"
    param_names: ClassVar[tuple[str, ...]] = ("gamma2",)
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√s"}

    def __check_init__(self):
        check_positive(self.kind, "gamma2", self.gamma2)

    @classmethod
    def from_continuous(cls, sqrt_q: ArrayLike, freq: ArrayLike) -> RandomWalk:
        """``gamma2 = q / f`` with ``q = sqrt_q^2`` (◇^2/s)."""
        check_freq(freq)
        check_positive(cls.kind, "sqrt_q", sqrt_q)
        return cls(jnp.square(as_float(sqrt_q)) / freq)

    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """``sqrt_q = sqrt(gamma2 f)`` in ◇/√s (= ◇/(s √Hz))."""
        check_freq(freq)
        return {"sqrt_q": jnp.sqrt(self.gamma2 * freq)}

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """``gamma2``: the increments are white."""
        return jnp.broadcast_to(self.gamma2, jnp.broadcast_shapes(jnp.shape(f), jnp.shape(self.gamma2)))

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``nu2(tau) = gamma2 (tau^2 + 2) / (12 tau)``."""
        tau = as_float(tau)
        return self.gamma2 * (tau * tau + 2.0) / (12.0 * tau)

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``x_0 = 0``, ``x_k = sum_{i<k} eta_i``."""
        eta = jnp.sqrt(self.gamma2) * jax.random.normal(key, (n - 1,), dtype=self.gamma2.dtype)
        return jnp.concatenate([jnp.zeros((1,), eta.dtype), jnp.cumsum(eta)])

    def to_unconstrained(self) -> Float[Array, " 1"]:
        return jnp.log(self.gamma2)[None]

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 1"]) -> RandomWalk:
        return cls(jnp.exp(u[0]))
