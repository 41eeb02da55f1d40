"""Deterministic, global starting values: a grid over the GM correlation times, and an exact
non-negative least-squares solve for every amplitude at each grid point.

With the GM factors ``beta dt`` fixed, the theoretical wavelet variance is linear in the
amplitudes (sigma2 of WN and GM, q2, gamma2, mu^2):

    nu(theta) = U(beta) a,    a >= 0,

so the weighted objective ``|W (nu_hat - U a)|^2`` is a convex non-negative least-squares
problem. Its solution is the unconstrained least-squares solution on its support, so for few
components it is found exactly by solving the least-squares problem on every support
``S`` (2^K of them) and keeping the best feasible one; the same enumeration solves it for
every sub-model (a sub-model's optimum is the best feasible support inside it). For models
without GM terms this is the exact global optimum; with GM terms the grid places each GM
where it explains the data best, and Levenberg-Marquardt refines from the best grid points.
"""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from sim.imu_models import ar1_haar_wv

from .layout import Layout

MAX_GRID_POINTS = 512
"""At most this many grid points (combinations of GM correlation times) are tried."""
FLOOR = 1e-10
"""A component absent from a start is given an amplitude at which its wavelet variance is this
fraction of the empirical one at every scale (so that the start's objective is the sub-model's)."""


def subsets(k: int) -> list[tuple[bool, ...]]:
    """All non-empty subsets of ``k`` components as boolean masks, ordered by size, then
    lexicographically (so the full model is last)."""
    masks = [m for m in itertools.product((False, True), repeat=k) if any(m)]
    return sorted(masks, key=lambda m: (sum(m), tuple(not b for b in m)))


def gm_grid(layout: Layout, tau: Float[Array, " J"]) -> tuple[Array, int]:
    """Combinations of GM ``log(beta dt)`` values, shape (n_points, n_gm).

    Each GM's wavelet variance peaks near ``tau = 1.89 / beta dt``; the grid puts those peaks on
    the dyadic scales (thinned so that there are at most ``MAX_GRID_POINTS`` combinations of
    strictly increasing correlation times).
    """
    g = len(layout.gm)
    levels = tau.shape[0]
    if g == 0:
        return jnp.zeros((1, 0)), 1
    n = levels
    while n > g and math.comb(n, g) > MAX_GRID_POINTS:
        n -= 1
    n = max(n, g)
    pick = [round(i * (levels - 1) / max(n - 1, 1)) for i in range(n)]
    log_b = jnp.log(1.89 / tau[jnp.asarray(pick)])
    combos = jnp.asarray(list(itertools.combinations(range(n), g)))
    return log_b[combos], combos.shape[0]


def unit_wv(layout: Layout, log_b: Float[Array, " n_gm"], tau: Float[Array, " J"]) -> Float[Array, "K J"]:
    """Each component's wavelet variance at unit amplitude, GM terms at ``exp(log_b)``."""
    if layout.chain is not None:  # through a declared chain: the layout's own WV at log-amplitude 0
        u = jnp.zeros(layout.n_params)
        if layout.gm:
            u = u.at[jnp.asarray(layout.gm_log_beta_dt)].set(log_b)
        return layout.component_wv(u, tau)
    rows = []
    gm_pos = {c: i for i, c in enumerate(layout.gm)}
    for k, cls in enumerate(layout.classes):
        if k in gm_pos:
            rows.append(ar1_haar_wv(jnp.exp(-jnp.exp(log_b[gm_pos[k]])), 1.0, tau, jnp.exp(log_b[gm_pos[k]])))
        else:
            rows.append(cls.from_unconstrained(jnp.zeros(cls.n_params)).theoretical_wv(tau))
    return jnp.stack(rows)


def _support_ls(a: Float[Array, "J K"], b: Float[Array, " J"], s: Bool[Array, " K"]):
    """Least squares restricted to the support ``s``: ``(z, feasible, |b - A z|^2)``."""
    sf = s.astype(a.dtype)
    gram = (a.T @ a) * (sf[:, None] * sf[None, :]) + jnp.diag(1.0 - sf)
    rhs = (a.T @ b) * sf
    import lineax as lx  # imported when traced (see estimator.gmwm.whitening)

    op = lx.MatrixLinearOperator(gram, lx.positive_semidefinite_tag)
    z = lx.linear_solve(op, rhs, lx.Cholesky(), throw=False).value * sf
    feasible = jnp.all(jnp.where(s, z > 0.0, True)) & jnp.all(jnp.isfinite(z))
    resid = b - a @ z
    return z, feasible, resid @ resid


def nnls_all_submodels(a: Float[Array, "J K"], b: Float[Array, " J"]) -> tuple[Float[Array, "M K"], Float[Array, " M"]]:
    """``min_{z >= 0, supp z in M} |b - A z|^2`` for every non-empty sub-model ``M`` (masks in
    the order of :func:`subsets`), exact, by enumeration of the supports."""
    k = a.shape[1]
    masks = jnp.asarray(subsets(k))
    norms = jnp.sqrt(jnp.sum(a * a, axis=0))
    norms = jnp.where(norms > 0.0, norms, 1.0)
    an = a / norms  # columns of unit norm: the Gram matrix is then well scaled
    z, feasible, obj = jax.vmap(_support_ls, in_axes=(None, None, 0))(an, b, masks)
    obj = jnp.where(feasible, obj, jnp.inf)
    # support S is admissible for model M when S is a subset of M
    inside = jnp.all(~masks[None, :, :] | masks[:, None, :], axis=-1)  # [M, S]
    cand = jnp.where(inside, obj[None, :], jnp.inf)
    best = jnp.argmin(cand, axis=1)
    return z[best] / norms, cand[jnp.arange(masks.shape[0]), best]


def grid_starts(
    layout: Layout,
    nu_hat: Float[Array, " J"],
    whiten: Float[Array, "J J"],
    tau: Float[Array, " J"],
    n_best: int,
    grid_tau: Float[Array, " G"] | None = None,
) -> tuple[Float[Array, "M S p"], Float[Array, "M S"], Float[Array, "M p"]]:
    """The ``n_best`` best grid starts of every sub-model, with their objectives, and for every
    sub-model a template whose absent components sit at the floor amplitude (see ``FLOOR``).
    ``grid_tau`` (default ``tau``): the scales the GM grid is laid on, when ``tau`` stacks the
    scales of several recordings (and so repeats them)."""
    log_b, n_points = gm_grid(layout, tau if grid_tau is None else grid_tau)
    bw = whiten @ nu_hat

    def per_point(lb):
        u_wv = unit_wv(layout, lb, tau)
        z, obj = nnls_all_submodels(whiten @ u_wv.T, bw)
        floor = FLOOR * jnp.min(nu_hat[None, :] / u_wv, axis=1)  # [K]
        amp = jnp.where(z > 0.0, z, floor[None, :])  # [M, K]
        u = jnp.zeros((z.shape[0], layout.n_params))
        u = u.at[:, jnp.asarray(layout.amplitude)].set(jnp.log(amp))
        if layout.gm:
            u = u.at[:, jnp.asarray(layout.gm_log_beta_dt)].set(lb[None, :])
        template = u.at[:, jnp.asarray(layout.amplitude)].set(jnp.log(floor)[None, :])
        return u, obj, template

    u, obj, template = jax.vmap(per_point)(log_b)  # [P, M, p], [P, M]
    n_best = min(n_best, n_points)
    neg, idx = jax.lax.top_k(-obj.T, n_best)  # [M, S]
    u_best = jnp.take_along_axis(jnp.swapaxes(u, 0, 1), idx[..., None], axis=1)
    template_best = jnp.swapaxes(template, 0, 1)[jnp.arange(idx.shape[0]), idx[:, 0]]
    return u_best, -neg, template_best
