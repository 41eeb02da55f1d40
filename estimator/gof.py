"""Goodness of fit from the GMWM objective, calibrated for any weighting matrix.

Linearised at the optimum, the whitened residual is ``r = (I - H) W e`` with ``e ~ N(0, V)``
the error of the empirical wavelet variance, ``W`` the whitening (``Omega = W^T W``), ``G`` the
Jacobian of the theoretical WV and ``H`` the orthogonal projector on the columns of ``W G``.
The objective ``Q = r^T r`` is then the quadratic form ``e^T A e``, ``A = W^T (I - H) W``, with

    E[Q] = tr(A V),     Var[Q] = 2 tr((A V)^2).

With the efficient weighting ``Omega = V^-1`` the matrix ``A V`` is a projector of rank J - p,
so Q is exactly chi-square(J - p). With a diagonal weighting it is a weighted sum of chi-squares,
approximated by Satterthwaite's ``g chi-square(h)``, ``g = Var / (2 E)``, ``h = 2 E^2 / Var``
(the moments match), which reduces to the former for the efficient weighting.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


def gof_p_value(
    objective: Float[Array, ""],
    jac: Float[Array, "J p"],
    whiten: Float[Array, "J J"],
    cov: Float[Array, "J J"],
) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """``(p_value, h)``: ``P[g chi2(h) > Q]`` and the effective degrees of freedom ``h``.

    ``jac`` is the Jacobian of the theoretical WV with respect to the parameters; columns of
    parameters at a boundary (zero columns) lower the rank and are handled by the SVD.
    """
    wg = whiten @ jac
    u, s, _ = jnp.linalg.svd(wg, full_matrices=False)
    keep = s > s[0] * 1e-10 * max(wg.shape)
    u = u * keep[None, :]
    proj = jnp.eye(wg.shape[0]) - u @ u.T
    av = whiten.T @ proj @ whiten @ cov
    mean = jnp.trace(av)
    var = 2.0 * jnp.sum(av * av.T)
    g = var / (2.0 * mean)
    h = 2.0 * mean * mean / var
    p = jax.scipy.special.gammaincc(0.5 * h, 0.5 * objective / g)
    ok = mean > 0.0
    return jnp.where(ok, p, jnp.nan), jnp.where(ok, h, 0.0)
