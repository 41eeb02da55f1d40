"""The second and third cumulants of a linear combination ``z = c^T nu_hat`` of the Haar wavelet
variance estimates of a Gaussian process (issue 17: the law of an amplitude's estimate near its
boundary).

``nu_hat_j = mean_t W_{j,t}^2`` is a quadratic form in the Gaussian data, so ``z`` is one too,
a weighted sum of chi-square variables whose cumulants are ``kappa_r = 2^(r-1) (r-1)! tr((Q Sigma)^r)``.
With the wavelet coefficients' cross-spectra ``H_i(f) H_j(f)^* S_x(f)`` the phases cancel around
a cycle, and the spectral (Whittle) form of the traces, with the same treatment of the sums' ends
as :func:`estimator.covariance.model_wv_covariance` (the coefficient sets are nested, of sizes
``M_j = N - tau_j + 1``, so a sum over coefficients of levels i, j, k has ``min(M_i, M_j, M_k)``
terms), is

    kappa_2 = 2 sum_ij c_i c_j min(M_i, M_j) / (M_i M_j) int G_i G_j df          (= c^T V c),
    kappa_3 = 8 sum_ijk c_i c_j c_k min(M_i, M_j, M_k) / (M_i M_j M_k) int G_i G_j G_k df,

``G_j(f) = |H_j(f)|^2 S_x(f) = K_j(f) S_d(f)``, ``K_j = sin^4(pi f m_j) / (tau_j^2 sin^4(pi f))``,
``m_j = tau_j / 2`` and ``S_d`` the first difference's spectrum. ``M_j`` decreases with j, so
``min(M_i, M_j, M_k) = M_max(i,j,k)`` and, with ``P_m(f) = sum_{i <= m} c_i G_i(f) / M_i``,

    sum_ijk (...) = sum_m M_m (P_m^3 - P_{m-1}^3) = sum_m (M_m - M_{m+1}) P_m^3     (M_{J+1} = 0),

O(J) per frequency instead of O(J^3). The largest scales carry few degrees of freedom (about
``M_j / tau_j``), which makes ``z`` skewed: the Gaussian approximation of its law puts the test of
an amplitude at zero at a 10% size for a nominal 5% (``results/inference_coverage.md``).

The spectrum is ``S_d = S0 + a S1`` (an amplitude ``a`` and its unit-amplitude spectrum ``S1``),
and :func:`contrast_cumulants` returns both cumulants as polynomials in ``a``. Quantization noise
is taken as Gaussian here (its uniform law's own cumulants are left out of ``kappa_3``); so is the
cross term of a deterministic trend with the stochastic part (:mod:`estimator.trend`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import scales


def contrast_cumulants(
    c: Float[Array, " J"], spec0, spec1, n: int, chunk: int = 2**13
) -> tuple[Float[Array, " 3"], Float[Array, " 4"]]:
    """``(k2, k3)``: ``kappa_2(a) = sum_p k2[p] a^p`` and ``kappa_3(a) = sum_p k3[p] a^p`` of
    ``z = c^T nu_hat`` for N = ``n`` samples and the difference spectrum ``spec0(f) + a spec1(f)``
    (module docstring). The trapezoid rule on the Fourier grid ``f = k / N``, the ordinate at
    ``f = 0`` included (``K_j(0) = tau_j^2 / 16``) as in the covariance of the WV."""
    levels = c.shape[0]
    tau = scales(levels)
    big_m = n - tau + 1.0
    w_m = big_m - jnp.concatenate([big_m[1:], jnp.zeros(1)])  # M_m - M_{m+1}
    k_max = (n - 1) // 2
    n_chunks = max(-(-(k_max + 1) // chunk), 1)
    k = jnp.arange(n_chunks * chunk, dtype=jnp.float64).reshape(n_chunks, chunk)

    def body(acc, k_c):
        f = k_c / n
        weight = jnp.where(k_c == 0, 1.0, jnp.where(k_c <= k_max, 2.0, 0.0)) / n
        sf2 = jnp.square(jnp.sin(jnp.pi * f))
        zero = sf2 == 0.0
        safe = jnp.where(zero, 1.0, sf2)
        rows, sn2 = [], sf2
        for _ in range(levels):  # sin^2(pi f m), m = 2^(j-1), by doubling (as integrate_kernels)
            rows.append(sn2)
            sn2 = 4.0 * sn2 * (1.0 - sn2)
        kern = jnp.square(jnp.stack(rows, axis=1) / safe[:, None]) / jnp.square(tau)[None, :]
        kern = jnp.where(zero[:, None], jnp.square(tau)[None, :] / 16.0, kern)  # [chunk, J]
        base = kern * (c / big_m)[None, :]
        p0 = jnp.cumsum(base * spec0(f)[:, None], axis=1)
        p1 = jnp.cumsum(base * spec1(f)[:, None], axis=1)
        terms = jnp.stack(
            [
                jnp.square(p0),
                2.0 * p0 * p1,
                jnp.square(p1),
                p0**3,
                3.0 * jnp.square(p0) * p1,
                3.0 * p0 * jnp.square(p1),
                p1**3,
            ]
        )  # [7, chunk, J]
        return acc + jnp.einsum("pkj,k,j->p", terms, weight, w_m), None

    acc, _ = jax.lax.scan(body, jnp.zeros(7), k)
    return 2.0 * acc[:3], 8.0 * acc[3:]


def pearson_cdf(x, skew):
    """The CDF at ``x`` of the standardised three-moment (Pearson type III) law of skewness
    ``skew``: ``(chi2_nu - nu) / sqrt(2 nu)``, ``nu = 8 / skew^2``, mirrored for a negative skew,
    the standard normal for ``|skew| < 1e-3`` (where the two differ by less than 1e-4)."""
    g = jnp.abs(skew)
    small = g < 1e-3
    nu = 8.0 / jnp.square(jnp.where(small, 1.0, g))
    xs = jnp.where(skew < 0, -x, x)
    arg = jnp.maximum(0.5 * (nu + xs * jnp.sqrt(2.0 * nu)), 0.0)
    up = jax.scipy.special.gammainc(0.5 * nu, arg)
    val = jnp.where(skew < 0, 1.0 - up, up)
    return jnp.where(small, jax.scipy.special.ndtr(x), val)
