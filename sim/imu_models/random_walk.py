"""Random walk (RW): x_{k+1} = x_k + eta_k, eta_k ~ N(0, gamma2), x_0 = 0."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import SAMPLING_CARD, NoiseProcess, as_float, check_freq, check_positive
from .registry import register


@register
class RandomWalk(NoiseProcess):
    """Sampled integral of white noise of intensity ``q`` (◇^2/s).

    Discrete increment variance ``gamma2 = q / f`` (◇^2).
    """

    gamma2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "RW"
    order: ClassVar[int] = 40
    title: ClassVar[str] = "Random Walk"
    summary: ClassVar[str] = "integrated white noise with long-term growth."
    param_units: ClassVar[dict[str, str]] = {"gamma2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√s"}
    help_card: ClassVar[str] = (
        r"""
<h5>1) Continuous-time model</h5>
<p>A continuous-time random walk is defined as the integral of white noise:</p>
$$\frac{dx(t)}{dt} = w(t)$$
$$\mathbb{E}[w(t)] = 0, \qquad \mathbb{E}[w(t)w(s)] = q\,\delta(t-s)$$
<p>Equivalently,</p>
$$x(t) = \int_0^t w(\tau)\,d\tau.$$
<h5>2) Sampling at frequency \(f\)</h5>
"""
        + SAMPLING_CARD
        + r"""
<p>The increment between two samples is</p>
$$x(t_{k+1}) - x(t_k) = \int_{t_k}^{t_{k+1}} w(t)\,dt.$$
<p>Using the covariance definition of white noise, the variance of this increment is</p>
$$\mathrm{Var}\big(x(t_{k+1})-x(t_k)\big) = \int_{t_k}^{t_{k+1}}\int_{t_k}^{t_{k+1}} q\,\delta(t-s)\,dt\,ds = q\Delta t.$$
<p>Therefore the discrete-time model is</p>
$$x_{k+1} = x_k + \eta_k, \qquad \eta_k \sim \mathcal{N}(0,\gamma^2)$$
<p>with</p>
$$\gamma^2 = q\Delta t = \frac{q}{f}.$$
<h5>3) Parameter conversion</h5>
<ul><li>Estimated parameter: \(\gamma^2\) (variance of the increments).</li>
<li>Continuous intensity: \(q = \gamma^2 / \Delta t = \gamma^2 f\).</li>
<li>Returned RW parameter in the KF table: \(\sqrt{q}\).</li></ul>
<p>Units follow the same convention introduced in the WN card.</p>
$$[\gamma^2] = \diamond^2, \qquad [q] = \frac{\diamond^2}{\mathrm{s}}, \qquad
[\sqrt{q}] = \frac{\diamond}{\sqrt{\mathrm{s}}} = \frac{\diamond}{\mathrm{s}\sqrt{\mathrm{Hz}}}.$$
"""
    )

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

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """``log gamma2 = v``; KF ``log sqrt_q = (v + log f) / 2`` (q = gamma2 f)."""
        return [v[0]], [0.5 * (v[0] + log_f)]
