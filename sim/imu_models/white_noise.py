"""White noise (WN): x_k ~ N(0, sigma2) i.i.d."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import SAMPLING_CARD, NoiseProcess, as_float, check_freq, check_positive
from .registry import register


@register
class WhiteNoise(NoiseProcess):
    """Sampled white noise of continuous intensity ``q`` (◇^2/Hz).

    Discrete variance ``sigma2 = q f`` (◇^2): the sample is the mean of w(t) over one period.
    """

    sigma2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "WN"
    order: ClassVar[int] = 10
    title: ClassVar[str] = "White Noise"
    summary: ClassVar[str] = "independent sample-to-sample random noise."
    param_units: ClassVar[dict[str, str]] = {"sigma2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√Hz"}
    help_card: ClassVar[str] = (
        r"""
<h5>1) Continuous-time model</h5>
$$x(t) = w(t)$$
$$\mathbb{E}[w(t)] = 0, \qquad \mathbb{E}[w(t)w(s)] = q\,\delta(t-s)$$
<p>where:</p>
<ul><li>\(q\): continuous-time noise intensity (power spectral density).</li>
<li>\(\delta(\cdot)\): Dirac delta function.</li><li>\(t,s\): time instants.</li></ul>
<h5>2) Sampling at frequency \(f\)</h5>
"""
        + SAMPLING_CARD
        + r"""
<p>We define the discrete-time sample over the interval \([t_k, t_k+\Delta t]\) as:</p>
$$x_k := x_{t_k} = \frac{1}{\Delta t}\int_{t_k}^{t_k+\Delta t} w(t)\,dt.$$
<p>Using the covariance definition of white noise, the variance of the sampled process is</p>
$$\mathrm{Var}(x_k) = \frac{1}{\Delta t^2} \int_{t_k}^{t_k+\Delta t}\int_{t_k}^{t_k+\Delta t} q\,\delta(t-s)\,dt\,ds
= \frac{q}{\Delta t}.$$
<p>Therefore the sampled process is</p>
$$x_k \sim \mathcal{N}(0,\sigma^2), \qquad \sigma^2 = \frac{q}{\Delta t} = q f.$$
<h5>3) Parameter conversion</h5>
<ul><li>Estimated parameter: \(\sigma^2\) (discrete-time variance).</li>
<li>Continuous intensity: \(q = \sigma^2\Delta t = \sigma^2/f\).</li>
<li>Returned WN parameter in the KF table: \(\sqrt{q}\).</li></ul>
<p>Using \([\cdot]\) to denote the units of a quantity, and \(\diamond\) to denote the base unit of the signal.</p>
<p>Examples: for a gyroscope, \(\diamond\) can be \(\frac{\mathrm{deg}}{\mathrm{s}}\) or \(\frac{\mathrm{rad}}{\mathrm{s}}\);
for an accelerometer, \(\diamond\) can be \(\frac{\mathrm{mm}}{\mathrm{s}}\) or \(\frac{\mathrm{m}}{\mathrm{s}^2}\).</p>
<p>Units: if \([x] = \diamond\), then</p>
$$[q] = \frac{\diamond^2}{\mathrm{Hz}}$$
<p>and therefore</p>
$$\left[\sqrt{q}\right] = \frac{\diamond}{\sqrt{\mathrm{Hz}}}.$$
"""
    )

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

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """``log sigma2 = v``; KF ``log sqrt_q = (v - log f) / 2``."""
        return [v[0]], [0.5 * (v[0] - log_f)]
