"""White noise (WN): x_k ~ N(0, sigma2) i.i.d."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import NoiseProcess, as_float, check_freq, check_positive


class WhiteNoise(NoiseProcess):
    """Sampled white noise of continuous intensity ``q`` (◇^2/Hz).

    Discrete variance ``sigma2 = q f`` (◇^2): the sample is the mean of w(t) over one period.
    """

    sigma2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "WN"
    param_names: ClassVar[tuple[str, ...]] = ("sigma2",)
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√Hz"}

    def __check_init__(self):
        check_positive(self.kind, "sigma2", self.sigma2)

    @classmethod
    def from_continuous(cls, sqrt_q: ArrayLike, freq: ArrayLike) -> WhiteNoise:
        """``sigma2 = q f`` with ``q = sqrt_q^2`` (◇^2/Hz) and ``freq`` f in Hz."""
        check_freq(freq)
        check_positive(cls.kind, "sqrt_q", sqrt_q)
        return cls(jnp.square(as_float(sqrt_q)) * freq)

    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """``sqrt_q = sqrt(sigma2 / f)`` in ◇/√Hz."""
        check_freq(freq)
        return {"sqrt_q": jnp.sqrt(self.sigma2 / freq)}

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """``4 sin^2(pi f) sigma2``."""
        return 4.0 * jnp.square(jnp.sin(jnp.pi * as_float(f))) * self.sigma2

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``nu2(tau) = sigma2 / tau``."""
        return self.sigma2 / as_float(tau)

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``x_k = sqrt(sigma2) z_k``, ``z_k ~ N(0, 1)``."""
        return jnp.sqrt(self.sigma2) * jax.random.normal(key, (n,), dtype=self.sigma2.dtype)

    def to_unconstrained(self) -> Float[Array, " 1"]:
        return jnp.log(self.sigma2)[None]

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 1"]) -> WhiteNoise:
        return cls(jnp.exp(u[0]))
