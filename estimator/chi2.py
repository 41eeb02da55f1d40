"""Chi-square quantiles in JAX (jax.scipy has the CDF but no inverse)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.scipy.special import gammainc, gammaln, ndtri
from jaxtyping import Array, ArrayLike

_NEWTON_STEPS = 60


@jax.jit
def chi2_ppf(p: ArrayLike, df: ArrayLike) -> Array:
    """The p-quantile x of the chi-square law with ``df`` (real, > 0) degrees of freedom:
    ``P(df/2, x/2) = p`` with P the regularized lower incomplete gamma function.

    Newton's method on y = log x (where the CDF is smooth and monotone also in the far lower
    tail of small ``df``), started from the Wilson-Hilferty approximation; ``_NEWTON_STEPS``
    fixed steps make it jit- and vmap-friendly, and converge to float64 precision.
    """
    p = jnp.asarray(p, dtype=jnp.float64)
    df = jnp.asarray(df, dtype=jnp.float64)
    p, df = jnp.broadcast_arrays(p, df)
    k = 0.5 * df
    z = ndtri(p)
    wh = df * (1.0 - 2.0 / (9.0 * df) + z * jnp.sqrt(2.0 / (9.0 * df))) ** 3
    # Lower-tail start for small df: P(k, x/2) ~ (x/2)^k / Gamma(k + 1).
    tail = 2.0 * jnp.exp((jnp.log(p) + gammaln(k + 1.0)) / k)
    y = jnp.log(jnp.where(wh > 0.5 * df, wh, tail))

    def step(_, y):
        x = jnp.exp(y)
        cdf = gammainc(k, 0.5 * x)
        # d cdf / d y = x * pdf(x), pdf of chi2(df) in log form for stability
        log_dens = (k - 1.0) * jnp.log(0.5 * x) - 0.5 * x - gammaln(k) + jnp.log(0.5 * x)
        dy = (cdf - p) / jnp.exp(log_dens)
        return y - jnp.clip(dy, -2.0, 2.0)

    y = jax.lax.fori_loop(0, _NEWTON_STEPS, step, y)
    return jnp.exp(y)
