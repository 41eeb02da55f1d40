"""The covariance that a deterministic linear trend (DR) adds to the Haar wavelet variance (issue 17).

With ``x = mu t + y`` (``y`` the stochastic part), the Haar MODWT coefficients are
``W_{j,t} = c_j + W^y_{j,t}`` with the constant ``c_j = mu tau_j / 4`` (so ``c_j^2 = mu^2 tau_j^2 / 16``,
the DR's WV), and

    nu_hat_j = c_j^2 + 2 c_j Wbar_j + mean_t (W^y_{j,t})^2,       Wbar_j = mean_t W^y_{j,t}.

The stationary covariance (:func:`estimator.covariance.model_wv_covariance`) is that of the last term;
the cross term is what it leaves out, and at the scales where the trend dominates it is by far the
larger: it is the trend's own estimation error (with only the stationary part, a WN+DR fit at 50 Hz
and 2^19 samples claimed a 0.04%-wide interval for a drift that was 1.1% off). The mean of the
coefficients telescopes: ``sum_t W_{j,t}`` keeps only the first and the last ``tau_j - 1`` samples,
with the tent weights ``g_j(k) = min(k + 1, tau_j - k - 1)`` (k = 0..tau_j - 2, summing to
``m_j^2``, ``m_j = tau_j / 2``), so that

    Wbar_j = D_j / (tau_j M_j),   D_j = sum_k g_j(k) (y_{M_j + k} - y_k) = sum_t v_{j,t} d_t,

``M_j = N - tau_j + 1`` and ``d_t = y_t - y_{t-1}`` the stationary differences. ``v_j`` is the tent
convolved with a box of ``M_j`` ones, a sequence symmetric about the same centre ``N / 2`` for every
level, so its Fourier transform is ``e^{-i 2 pi f N/2} K_j(f)`` with the real

    K_j(f) = D_{m_j}(f)^2 D_{M_j}(f),     D_L(f) = sin(pi L f) / sin(pi f),

and ``Cov(D_i, D_j) = int S_d(f) K_i(f) K_j(f) df`` (``S_d`` the differences' spectrum, the one every
process provides). The rule on the ``2N`` frequencies ``k / (2N)`` is exact for a ``S_d`` of finitely
many lags (WN, QN, RW: the integrand is then a trigonometric polynomial of degree below ``2N``), and
exact to ``phi^N`` for a GM. The cross term and the squares are uncorrelated (odd moments of a
symmetric law), so

    Cov(nu_hat_i, nu_hat_j) += 4 c_i c_j Cov(Wbar_i, Wbar_j)
                            = sqrt(nu_i^DR nu_j^DR) 4 Cov(D_i, D_j) / (tau_i tau_j M_i M_j).

Checked against the dense ``v_i^T Sigma_d v_j`` at small N and against the Monte Carlo covariance of
the WV of WN+DR and RW+DR series (``tests/estimator/test_trend.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import scales


def _dirichlet(length: Array, k: Array, n2: int) -> Array:
    """``sin(pi L f) / sin(pi f)`` at ``f = k / n2`` (integers ``L`` and ``k``), the phase ``L k``
    reduced modulo ``2 n2`` in integer arithmetic (exact for L, k up to 2^31); ``L`` at ``f = 0``."""
    phase = jnp.mod(length[:, None] * k[None, :], 2 * n2).astype(jnp.float64) / n2
    s = jnp.sin(jnp.pi * k / n2)[None, :]
    zero = s == 0.0
    return jnp.where(zero, length[:, None].astype(jnp.float64), jnp.sin(jnp.pi * phase) / jnp.where(zero, 1.0, s))


def trend_kernel(difference_spectrum, n: int, levels: int) -> Float[Array, "J J"]:
    """``4 Cov(D_i, D_j) / (tau_i tau_j M_i M_j)``: multiplied by ``sqrt(nu_i^DR nu_j^DR)`` it is the
    trend's cross term of ``Cov(nu_hat)`` (module docstring). ``difference_spectrum(f)``: the spectral
    density of the stochastic part's first difference (a DR adds zero to it)."""
    tau = 2 ** jnp.arange(1, levels + 1, dtype=jnp.int64)
    m, big_m = tau // 2, n - tau + 1
    n2 = 2 * n
    k = jnp.arange(n + 1, dtype=jnp.int64)
    kern = jnp.square(_dirichlet(m, k, n2)) * _dirichlet(big_m, k, n2)  # J x (N + 1)
    weight = jnp.where((k == 0) | (k == n), 1.0, 2.0) * difference_spectrum(k / n2) / n2
    cov_d = (kern * weight[None, :]) @ kern.T
    scale = (scales(levels) * big_m.astype(jnp.float64))[:, None]
    return 4.0 * cov_d / (scale * scale.T)


def trend_covariance(nu_trend: Float[Array, " J"], difference_spectrum, n: int) -> Float[Array, "J J"]:
    """The trend's cross term ``sqrt(nu_i^DR nu_j^DR) trend_kernel_ij`` of ``Cov(nu_hat)``."""
    root = jnp.sqrt(nu_trend)
    return jnp.outer(root, root) * trend_kernel(difference_spectrum, n, nu_trend.shape[0])


def trend_kernels(difference_spectra, n: int, levels: int, chunk: int = 2**13) -> Float[Array, "C J J"]:
    """:func:`trend_kernel` of ``C`` models at once, shape (C, J, J): ``difference_spectra(f)`` gives the
    C difference spectra at the frequencies ``f``, shape (C, len(f)).

    The same sum on the same ``N + 1`` frequencies ``k / (2N)``, ordered for speed (as
    :func:`estimator.covariance.model_wv_covariances`): the kernels ``K_j`` do not depend on the model,
    so the J (J + 1) / 2 products ``K_i K_j`` of a chunk of frequencies are formed once for all C models
    and contracted with the C weighted spectra in one matrix product, instead of C products
    ``(K diag(w_c)) K^T`` of a J x (N + 1) kernel (which at N = 1e6 for ``select``'s 64 sub-models was
    about 5e10 flops and a 10 GB temporary, most of a warm ``select``). Equal to C calls of
    :func:`trend_kernel` up to rounding (the terms are summed in another order)."""
    tau = 2 ** jnp.arange(1, levels + 1, dtype=jnp.int64)
    m, big_m = tau // 2, n - tau + 1
    n2 = 2 * n
    n_chunks = -(-(n + 1) // chunk)
    k = jnp.arange(n_chunks * chunk, dtype=jnp.int64).reshape(n_chunks, chunk)
    iu, ju = jnp.triu_indices(levels)

    # the kernels of all chunks first (n_chunks x J x chunk, 150 MB at N = 1e6): formed inside the
    # scan's body, next to their products, they took 2.5x longer (measured at N = 2^16)
    kerns = jax.vmap(lambda k_c: jnp.square(_dirichlet(m, k_c, n2)) * _dirichlet(big_m, k_c, n2))(k)

    def body(acc, xs):
        k_c, kern = xs
        ends = jnp.where((k_c == 0) | (k_c == n), 1.0, 2.0)
        weight = jnp.where(k_c <= n, ends * difference_spectra(k_c / n2) / n2, 0.0)  # C x chunk
        return acc + (kern[iu] * kern[ju]) @ weight.T, None

    n_models = difference_spectra(jnp.zeros(1)).shape[0]
    acc, _ = jax.lax.scan(body, jnp.zeros((iu.shape[0], n_models)), (k, kerns))
    upper = jnp.zeros((n_models, levels, levels)).at[:, iu, ju].set(acc.T)
    cov_d = upper + jnp.swapaxes(upper, 1, 2) - upper * jnp.eye(levels)
    scale = (scales(levels) * big_m.astype(jnp.float64))[:, None]
    return 4.0 * cov_d / (scale * scale.T)
