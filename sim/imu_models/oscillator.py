"""Damped oscillator (OS): a narrowband, second-order Gauss-Markov process (a resonance driven by noise).

The position of a lightly damped harmonic oscillator driven by white noise of intensity q,

    x'' + 2 alpha x' + omega_0^2 x = w(t),      omega_0^2 = omega_d^2 + alpha^2,

is stationary with variance ``s0 = q / (4 alpha omega_0^2)`` and autocovariance

    K(t) = s0 exp(-alpha |t|) [cos(omega_d t) + (alpha / omega_d) sin(omega_d |t|)],

a spectral peak at about ``f0 = omega_d / (2 pi)`` Hz of half-power width ``alpha / pi`` Hz
(quality factor ``Q = omega_0 / (2 alpha)``). It describes a mechanical vibration mode or any
narrowband disturbance that adds to the sensor's broadband noise (the ADIS16405 gyro z of the shared
recording: a peak near 20 Hz, Q about 10-15, on top of the same floor as gyro x and y).

Sampled at f Hz (dt = 1/f) the process is exactly the position of the 2-state Gauss-Markov model
``s_{k+1} = Phi s_k + eta_k`` (s = (x, x')), so ``gamma(k) = K(k dt)``. Its discrete parameters
are per sample and independent of the model of the rate only through dt:

    beta_dt = alpha dt,   omega = omega_d dt  (rad/sample, 0 < omega < pi),   sigma2 = s0,

so ``gamma(k) = Re[A z^|k|]`` with ``z = exp(-beta_dt + i omega)``, ``A = sigma2 (1 - i beta_dt / omega)``,
and every closed form of the AR(1) holds with the complex ``z`` (a sum of two complex-conjugate
geometric autocovariances). KF parameters: ``sigma = sqrt(s0)`` (◇), ``f0 = omega_d / (2 pi)`` (Hz),
``tau = 1 / alpha`` (s, the decay time of the envelope).

The estimator's unconstrained vector is ``(log(beta_dt / BETA0), logit(omega / pi), log sigma2)``
with ``u = 0`` the start shape (``beta_dt = BETA0``, a quarter of the sampling rate: Q about 16), and
clips ``beta_dt`` to ``[1e-6, 1]`` and ``omega`` to ``[OMEGA_MIN, pi)``: below ``OMEGA_MIN`` rad/sample
the closed form (which has a triple root at z = 1) loses more than ``1e-16 / |1 - z|^3`` relative and
the peak is not a narrowband term at this rate any more (a GM describes it).
"""

from __future__ import annotations

import math
from typing import ClassVar

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ._base import Link, NoiseProcess, as_float, check_freq, check_positive, is_concrete
from .registry import register

BETA0 = 0.05
"""``beta_dt`` at ``u = 0`` (the estimator's start shape)."""
LOG_BETA_RANGE = (math.log(1e-6), 0.0)
OMEGA_MIN = 0.02
"""Smallest ``omega`` (rad/sample) the estimator explores (see the module docstring)."""
_LOGIT_MIN = math.log(OMEGA_MIN / (math.pi - OMEGA_MIN))
_LOGIT_MAX = 30.0

LOGIT_PI = Link(
    "logit(omega/pi)",
    lambda v: jnp.pi * jax.nn.sigmoid(v),
    lambda v: math.pi / (1.0 + math.exp(-min(max(v, -700.0), 700.0))),
)
"""``l = log(omega / (pi - omega))`` for 0 < omega < pi."""


def unit_haar(z: Array, tau: Array) -> Array:
    """``sum_{|k| < tau} w_m(k) z^|k| / tau^2`` (``m = tau / 2``, ``w_m`` the Haar weights): the Haar
    WV of a process of autocovariance ``z^|k|``, complex ``z`` allowed,
    ``2 [m - 3 z - m z^2 + 4 z^(m+1) - z^(2m+1)] / (tau^2 (1 - z)^2)``."""
    tau = jnp.asarray(tau, jnp.float64)
    m = 0.5 * tau
    logz = jnp.log(z)
    num = m - 3.0 * z - m * z * z + 4.0 * jnp.exp((m + 1.0) * logz) - jnp.exp((2.0 * m + 1.0) * logz)
    return 2.0 * num / (tau * tau * jnp.square(1.0 - z))


@register
class Oscillator(NoiseProcess):
    """Damped oscillator (second-order Gauss-Markov), see the module docstring: decay ``beta_dt``
    (1/sample), frequency ``omega`` (rad/sample) and stationary variance ``sigma2`` (◇^2)."""

    beta_dt: Float[Array, "*batch"]
    omega: Float[Array, "*batch"]
    sigma2: Float[Array, "*batch"]

    kind: ClassVar[str] = "OS"
    order: ClassVar[int] = 35
    title: ClassVar[str] = "Damped oscillator"
    summary: ClassVar[str] = "narrowband noise: a resonance (second-order Gauss-Markov) driven by white noise."
    repeatable: ClassVar[bool] = True
    in_default_candidates: ClassVar[bool] = False
    param_units: ClassVar[dict[str, str]] = {"beta_dt": "1", "omega": "rad", "sigma2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"sigma": "◇", "f0": "Hz", "tau": "s"}
    param_links: ClassVar[dict[str, Link]] = {"omega": LOGIT_PI}
    kf_positive: ClassVar[tuple[str, ...]] = ("f0", "tau")
    kf_below_nyquist: ClassVar[tuple[str, ...]] = ("f0",)
    amplitude_index: ClassVar[int] = 2
    help_card: ClassVar[str] = r"""
<h5>1) Continuous-time model (damped oscillator, second-order Gauss–Markov)</h5>
$$\ddot x + 2\alpha\,\dot x + \omega_0^2\,x = w(t), \qquad \omega_0^2 = \omega_d^2 + \alpha^2$$
$$K(t) = s_0\,e^{-\alpha|t|}\left[\cos(\omega_d t) + \frac{\alpha}{\omega_d}\sin(\omega_d |t|)\right]$$
<p>A spectral peak at \(f_0 = \omega_d / 2\pi\) of half-power width \(\alpha/\pi\): a vibration mode or
narrowband disturbance added to the broadband noise.</p>
<h5>2) Sampling at frequency \(f\)</h5>
$$\beta\Delta t = \alpha/f, \qquad \omega = 2\pi f_0 / f, \qquad \sigma^2 = s_0,
\qquad \gamma(k) = K(k\Delta t)$$
<h5>3) KF parameters</h5>
<p>\(\sigma = \sqrt{s_0}\) [◇], \(f_0\) [Hz] (below \(f/2\)), \(\tau = 1/\alpha\) [s].</p>
"""

    def __init__(self, beta_dt: ArrayLike, omega: ArrayLike, sigma2: ArrayLike):
        self.beta_dt = as_float(beta_dt)
        self.omega = as_float(omega)
        self.sigma2 = as_float(sigma2)

    def __check_init__(self):
        check_positive(self.kind, "beta_dt", self.beta_dt)
        check_positive(self.kind, "sigma2", self.sigma2)
        if is_concrete(self.omega):
            w = jnp.asarray(self.omega)
            if not bool(jnp.all(jnp.isfinite(w) & (w > 0) & (w < jnp.pi))):
                raise ValueError(
                    f"OS: omega must lie in (0, pi) rad/sample (below the Nyquist frequency), got {w.tolist()!r}"
                )

    @classmethod
    def from_continuous(cls, sigma: ArrayLike, f0: ArrayLike, tau: ArrayLike, freq: ArrayLike) -> Oscillator:
        """``beta_dt = 1 / (tau f)``, ``omega = 2 pi f0 / f``, ``sigma2 = sigma^2``; ``f0`` (Hz) must
        be below the Nyquist frequency ``f / 2`` of the rate the process is sampled at."""
        check_freq(freq)
        check_positive(cls.kind, "sigma", sigma)
        check_positive(cls.kind, "f0", f0)
        check_positive(cls.kind, "tau", tau)
        if is_concrete(f0) and is_concrete(freq) and not bool(jnp.all(jnp.asarray(f0) < 0.5 * jnp.asarray(freq))):
            raise ValueError(
                f"OS: f0 = {jnp.asarray(f0).tolist()!r} Hz is not below the Nyquist frequency freq / 2 = "
                f"{0.5 * float(jnp.max(jnp.asarray(freq))):g} Hz of the rate it is sampled at"
            )
        return cls(1.0 / (as_float(tau) * freq), 2.0 * jnp.pi * as_float(f0) / freq, jnp.square(as_float(sigma)))

    def to_continuous(self, freq: ArrayLike) -> dict[str, Array]:
        check_freq(freq)
        return {"sigma": jnp.sqrt(self.sigma2), "f0": self.omega * freq / (2.0 * jnp.pi), "tau": 1.0 / (self.beta_dt * freq)}

    @property
    def stationary_variance(self) -> Array:
        return self.sigma2

    def _az(self) -> tuple[Array, Array]:
        """``(A, z)``: ``gamma(k) = Re[A z^|k|]``."""
        z = jnp.exp(-self.beta_dt + 1j * self.omega)
        return self.sigma2 * (1.0 - 1j * self.beta_dt / self.omega), z

    def autocovariance(self, k: ArrayLike) -> Array:
        """``gamma(k) = sigma2 exp(-beta_dt |k|) [cos(omega k) + (beta_dt / omega) sin(omega |k|)]``."""
        k = jnp.abs(as_float(k))
        return (
            self.sigma2
            * jnp.exp(-self.beta_dt * k)
            * (jnp.cos(self.omega * k) + self.beta_dt / self.omega * jnp.sin(self.omega * k))
        )

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """``4 sin^2(pi f) Re[A (1 - z^2) / ((1 - z e^{-i theta})(1 - z e^{i theta}))]``, ``theta = 2 pi f``
        (the spectrum of x is the bracket: the two-sided sum of ``Re[A z^|k|] e^{-i theta k}``)."""
        f = as_float(f)
        a, z = self._az()
        e = jnp.exp(1j * 2.0 * jnp.pi * f)
        s = jnp.real(a * (1.0 - z * z) / ((1.0 - z / e) * (1.0 - z * e)))
        return 4.0 * jnp.square(jnp.sin(jnp.pi * f)) * s

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``Re[A U(z, tau)]``, ``U`` of :func:`unit_haar` (the AR(1) closed form at complex ``z``)."""
        a, z = self._az()
        return jnp.real(a * unit_haar(z, as_float(tau)))

    def transition(self) -> tuple[Array, Array]:
        """``(Phi, C)`` of the exact 2-state model per sample, ``s = (x, x' dt)``: ``Phi = exp(F)``,
        ``C C^T = P - Phi P Phi^T`` with the stationary ``P = sigma2 diag(1, omega_0^2)``."""
        b, w = self.beta_dt, self.omega
        e = jnp.exp(-b)
        c, s = jnp.cos(w), jnp.sin(w)
        w02 = w * w + b * b
        phi = e * jnp.array([[c + b / w * s, s / w], [-w02 / w * s, c - b / w * s]])
        p = self.sigma2 * jnp.diag(jnp.stack([jnp.ones_like(w02), w02]))
        q = p - phi @ p @ phi.T
        q = 0.5 * (q + q.T)
        l11 = jnp.sqrt(jnp.clip(q[0, 0], 0.0))
        l21 = jnp.where(l11 > 0, q[1, 0] / jnp.where(l11 > 0, l11, 1.0), 0.0)
        l22 = jnp.sqrt(jnp.clip(q[1, 1] - l21 * l21, 0.0))
        return phi, jnp.array([[l11, 0.0], [l21, l22]])

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """``s_0 ~ N(0, P)``, ``s_{k+1} = Phi s_k + C xi_k`` (exact, stationary), by a sequential scan."""
        phi, chol = self.transition()
        z = jax.random.normal(key, (n, 2), dtype=jnp.float64)
        w02 = self.omega**2 + self.beta_dt**2
        s0 = jnp.sqrt(self.sigma2) * z[0] * jnp.stack([jnp.ones_like(w02), jnp.sqrt(w02)])
        eta = z[1:] @ chol.T

        def step(s, e):
            s = phi @ s + e
            return s, s[0]

        _, xs = jax.lax.scan(step, s0, eta)
        return jnp.concatenate([s0[:1], xs])

    def to_unconstrained(self) -> Float[Array, " 3"]:
        return jnp.stack(
            [jnp.log(self.beta_dt / BETA0), jnp.log(self.omega) - jnp.log(jnp.pi - self.omega), jnp.log(self.sigma2)]
        )

    @staticmethod
    def _shape(u: Array) -> tuple[Array, Array]:
        lb = jnp.clip(u[0] + math.log(BETA0), *LOG_BETA_RANGE)
        lw = jnp.clip(u[1], _LOGIT_MIN, _LOGIT_MAX)
        return lb, lw

    @classmethod
    def from_unconstrained(cls, u: Float[Array, " 3"]) -> Oscillator:
        lb, lw = cls._shape(u)
        return cls(jnp.exp(lb), jnp.pi * jax.nn.sigmoid(lw), jnp.exp(u[2]))

    @classmethod
    def link_values(cls, v: Float[Array, " p"], log_f: Array) -> tuple[list[Array], list[Array]]:
        """Discrete ``log beta_dt``, ``logit(omega / pi)``, ``log sigma2``; KF ``log sigma = v_2 / 2``,
        ``log f0 = log omega + log f - log 2 pi``, ``log tau = -log beta_dt - log f``."""
        lb, lw = cls._shape(v)
        log_w = math.log(math.pi) + jax.nn.log_sigmoid(lw)
        return [lb, lw, v[2]], [0.5 * v[2], log_w + log_f - math.log(2.0 * math.pi), -lb - log_f]
