"""Drift (DR): the deterministic trend x_{k+1} = x_k + mu, x_0 = 0."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import NoiseProcess, as_float, check_finite, check_freq
from .registry import register


@register
class Drift(NoiseProcess):
    """A linear trend of rate ``omega`` (◇/s); per-sample increment ``mu = omega / f`` (◇).

    ``mu`` may have either sign; its wavelet variance depends on ``mu^2`` only, so an
    estimator recovers ``|mu|``.
    """

    mu: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "DR"
    linear_trend: ClassVar[bool] = True
    order: ClassVar[int] = 50
    title: ClassVar[str] = "Drift"
    summary: ClassVar[str] = "slowly varying deterministic trend component."
    param_units: ClassVar[dict[str, str]] = {"mu": "◇"}
    kf_units: ClassVar[dict[str, str]] = {"omega": "◇/s"}
    help_card: ClassVar[str] = r"""
<h5>1) Continuous-time model</h5>
<p>A deterministic drift is defined as a linear trend in time:</p>
$$x(t) = x(0) + \omega\,t$$
<p>where \(\omega\) is the drift rate.</p>
<h5>2) Sampling at frequency \(f\)</h5>
$$t_k = k\Delta t, \qquad \Delta t = \frac{1}{f}, \qquad x_k := x(t_k).$$
<p>This gives</p>
$$x_k = x(0) + \omega\,k\Delta t.$$
<p>Equivalently, the discrete-time recursion is</p>
$$x_{k+1} = x_k + \mu,$$
<p>with the per-sample drift increment</p>
$$\mu := \omega\Delta t = \frac{\omega}{f}.$$
<h5>3) Parameter conversion</h5>
<ul><li>Estimated parameter: \(\mu\) (drift increment per sample).</li>
<li>Continuous drift rate: \(\omega = \mu/\Delta t = \mu f\).</li>
<li>Returned DR parameter in the KF table: \(\omega\).</li></ul>
<p>Units</p>
$$[\omega] = \frac{\diamond}{\mathrm{s}}, \qquad [\mu] = \diamond.$$
"""

    def __check_init__(self):
        check_finite(self.kind, "mu", self.mu)

    @classmethod
    def from_continuous(cls, omega: ArrayLike, freq: ArrayLike) -> Drift:
        """``mu = omega / f``."""
        check_freq(freq)
        check_finite(cls.kind, "omega", omega)
        return cls(as_float(omega) / freq)

    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        """``omega = mu f`` in ◇/s."""
        check_freq(freq)
        return {"omega": self.mu * freq}

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """Zero: a drift is deterministic and adds nothing to the variance of the estimated WV."""
        return jnp.zeros(jnp.broadcast_shapes(jnp.shape(f), jnp.shape(self.mu)), dtype=self.mu.dtype)

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``nu2(tau) = mu^2 tau^2 / 16`` (the squared Haar coefficient of a line)."""
        tau = as_float(tau)
        return jnp.square(self.mu * tau) / 16.0

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``x_k = k mu`` (deterministic; ``key`` is unused)."""
        del key
        return self.mu * jnp.arange(n, dtype=self.mu.dtype)

    def to_unconstrained(self) -> Float[Array, " 1"]:
        # The WV identifies |mu| only and is proportional to mu^2: optimise log(mu^2).
        return jnp.log(jnp.square(self.mu))[None]

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 1"]) -> Drift:
        return cls(jnp.exp(0.5 * u[0]))

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """``log |mu| = v / 2`` (v = log mu^2); KF ``log omega = v / 2 + log f``."""
        return [0.5 * v[0]], [0.5 * v[0] + log_f]
