"""The asymptotic covariance of the empirical wavelet variance under a model.

For a Gaussian process with spectrum S_x, the Haar WV estimates at levels i, k have

    Cov(nu_hat_i, nu_hat_k) ~ 2 int_{-1/2}^{1/2} G_i(f) G_k(f) df / max(M_i, M_k),
    G_j(f) = |H_j(f)|^2 S_x(f),  |H_j(f)|^2 = 4 sin^4(pi f m_j) / (tau_j^2 sin^2(pi f)),

(divided by the efficiency for the robust estimator). With the model's spectrum in closed form
the integral has no sampling noise: the estimate from the periodogram (``wavelet_variance(...,
cov=True)``) has only a few ordinates under the kernels of the largest scales, and weights that
noisy, and correlated with nu_hat, push the GMWM objective well above its chi-square law.
The grid is the Fourier grid of the series plus its f = 0 ordinate (trapezoid rule), where
``G_j -> (tau_j^2 / 16) S_d(0)``: for red spectra it carries a large part of the largest scales'
integral.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import scales
from .wavelet_variance import integrate_kernels


def model_wv_covariance(difference_spectrum, n: int, levels: int, eff: float = 1.0) -> Float[Array, "J J"]:
    """``Cov(nu_hat)`` (J x J) for N = ``n`` samples, from ``difference_spectrum(f)``, the spectral
    density of the model's first difference (see ``NoiseProcess.difference_spectrum``)."""
    n_grid = n
    s_d = difference_spectrum(jnp.arange(n_grid // 2 + 1) / n_grid)
    g0 = jnp.square(scales(levels)) / 16.0 * s_d[0]
    c_mat = integrate_kernels(s_d, n_grid, levels) + jnp.outer(g0, g0) / n_grid
    n_coef = n - scales(levels) + 1.0
    return 2.0 * c_mat / jnp.maximum(n_coef[:, None], n_coef[None, :]) / eff


def kernel_chunks(n: int, levels: int, chunk: int):
    """``(k_max, k, kerns)``: the frequency indices ``k = 1..`` in chunks of ``chunk`` ([n_chunks, chunk],
    valid where ``k <= k_max = (N - 1) // 2``, strictly inside (0, 1/2) as
    :func:`estimator.wavelet_variance.integrate_kernels`) and the kernels ``K_j(k / N) = |H_j|^2 /
    (4 sin^2(pi f))`` of every chunk ([n_chunks, chunk, J]), shared by :func:`model_wv_covariances` and
    :func:`estimator.bootstrap_fast.model_wv_variances`. The kernels of all chunks are formed first
    (76 MB at N = 1e6): formed inside the scan's body, next to their products, the same values took
    1.4x longer (64 models at N = 2^18)."""
    k_max = (n - 1) // 2
    n_chunks = max(-(-k_max // chunk), 1)
    k = jnp.arange(1, n_chunks * chunk + 1, dtype=jnp.float64).reshape(n_chunks, chunk)
    tau = scales(levels)

    def kernels(k_c):
        sf2 = jnp.square(jnp.sin(jnp.pi * (k_c / n)))
        rows, sn2 = [], sf2
        for _ in range(levels):  # sin^2(pi f m), m = 2^(j-1), by doubling (as integrate_kernels)
            rows.append(sn2)
            sn2 = 4.0 * sn2 * (1.0 - sn2)
        return jnp.square(jnp.stack(rows, axis=1) / sf2[:, None]) / (tau[None, :] ** 2)  # [chunk, J]

    return k_max, k, jax.vmap(kernels)(k)


def model_wv_covariances(difference_spectra, n: int, levels: int, eff: float = 1.0, chunk: int = 2**13):
    """:func:`model_wv_covariance` of ``C`` models at once, shape (C, J, J): ``difference_spectra(f)``
    gives the C difference spectra at the frequencies ``f``, shape (C, len(f)).

    The same trapezoid sum on the same grid, ordered for speed: with ``K_j(f) = |H_j(f)|^2 /
    (4 sin^2(pi f))`` the kernel of level j (the model-free part of ``G_j = K_j S_d``),

        C_ik(model c) = (2 / N) sum_f K_i(f) K_k(f) S_d,c(f)^2,

    so the J (J + 1) / 2 kernel products of a chunk of frequencies are formed once for all C models
    and contracted with the C squared spectra in one matrix product, instead of C separate kernel
    evaluations and C products ``G^T G`` (``select`` needs one covariance per candidate: 64 integrals
    over N / 2 frequencies at N = 1e6). Equal to the one-model sum up to rounding (the terms are
    summed in another order, and ``sin^2(pi f)`` may round differently by an ulp, which the doubling
    of ``integrate_kernels`` amplifies by up to 2^J: relative differences of ~1e-11 at J = 18, the
    one-model sum's own rounding level). Measured on 64 models at N = 1e5 on the 2-core CPU: 5x
    faster than 64 one-model sums in vmapped groups of 8 (``/tmp`` experiment, loaded machine)."""
    n_grid = n
    k_max, k, kerns = kernel_chunks(n, levels, chunk)
    tau = scales(levels)
    iu, ju = jnp.triu_indices(levels)

    def body(acc, xs):
        k_c, kern = xs
        valid = k_c <= k_max
        f_c = k_c / n_grid
        pairs = kern[:, iu] * kern[:, ju]  # [chunk, J (J + 1) / 2]
        s = jnp.where(valid[None, :], difference_spectra(f_c), 0.0)  # [C, chunk]
        return acc + pairs.T @ jnp.square(s).T, None

    n_models = difference_spectra(jnp.zeros(1)).shape[0]
    acc, _ = jax.lax.scan(body, jnp.zeros((iu.shape[0], n_models)), (k, kerns))
    upper = jnp.zeros((n_models, levels, levels)).at[:, iu, ju].set(acc.T)
    c_mat = 2.0 * (upper + jnp.swapaxes(upper, 1, 2) - upper * jnp.eye(levels)) / n_grid
    g0 = jnp.square(tau)[None, :] / 16.0 * difference_spectra(jnp.zeros(1))[:, :1]  # [C, J]: the f = 0 ordinate
    c_mat = c_mat + g0[:, :, None] * g0[:, None, :] / n_grid
    n_coef = n - tau + 1.0
    return 2.0 * c_mat / jnp.maximum(n_coef[:, None], n_coef[None, :]) / eff
