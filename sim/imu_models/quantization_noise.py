"""Quantization noise (QN): x_k = sqrt(12 q2) (Y_k - Y_{k-1}), Y_k ~ U(0, 1) i.i.d."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import NoiseProcess, as_float, check_positive
from .registry import register


@register
class QuantizationNoise(NoiseProcess):
    """Quantization of step ``Q`` (◇); parameter ``q2 = Q^2`` (◇^2), the same at every frequency."""

    q2: Float[Array, "*batch"] = eqx.field(converter=as_float)

    kind: ClassVar[str] = "QN"
    order: ClassVar[int] = 20
    title: ClassVar[str] = "Quantization Noise"
    summary: ClassVar[str] = "high-frequency measurement resolution noise."
    param_units: ClassVar[dict[str, str]] = {"q2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"Q": "◇"}
    wv_fourth_cumulant: ClassVar[float | None] = -1.2
    """``144 kappa_4(Y)`` for Y ~ U(0, 1) (``kappa_4 = -1/120``): QN is not Gaussian."""
    help_card: ClassVar[str] = r"""
<h5>1) Measurement model</h5>
<p>Quantization noise arises from the finite resolution of digital sensors.</p>
<p>A continuous signal \(x(t)\) is recorded with a quantization step \(Q\).</p>
<p>The measured value is</p>
$$x_k^{(m)} = Q\,\mathrm{round}\!\left(\frac{x(t_k)}{Q}\right).$$
<p>The quantization error is</p>
$$e_k = x_k^{(m)} - x(t_k), \qquad e_k \in [-Q/2,\,Q/2].$$
<p>Under the usual assumption that the signal varies sufficiently between samples, the error is modeled as</p>
$$e_k \sim U(-Q/2,\,Q/2).$$
<h5>2) Discrete-time stochastic representation used in GMWM</h5>
<p>To reproduce the theoretical Allan variance / wavelet variance of quantization noise, the process is modeled as</p>
$$x_k = \sqrt{12Q^2}\,(Y_k - Y_{k-1}),$$
<p>with</p>
$$Y_k \sim U(0,1).$$
<p>This construction generates a process whose wavelet variance corresponds to quantization noise.</p>
<h5>3) Parameter conversion</h5>
<ul><li>Estimated parameter: \(Q^2\).</li>
<li>Returned QN parameter in the KF table: \(Q\).</li>
<li>The parameter does not depend on the sampling frequency \(f\).</li></ul>
<p>Units</p>
<p>Since \(Y_k\) is dimensionless, the signal and the quantization step share the same unit.</p>
$$[Q] = \diamond, \qquad [Q^2] = \diamond^2.$$
"""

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

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """``log q2 = v``; KF ``log Q = v / 2``."""
        return [v[0]], [0.5 * v[0]]
