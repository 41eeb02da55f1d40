"""Small pieces of the estimator that several of its modules share, under plain names.

Each was written two or more times before (the scales in a dozen places, the covariance floor in
the fit and in the intervals, the boundary rule in the fit and in the selection, the sub-model WV
in the objective, the sandwich and the criterion); one definition now serves them all, so a
change to a rule is made once. The estimator's compiled engine itself lives where it is used:
:func:`estimator.gmwm.fit_core` (every sub-model fitted) and :func:`estimator.gmwm.finish_fit`,
:func:`estimator.wavelet_variance.wv_core` and :func:`estimator.wavelet_variance.assemble_wv`.

This module imports nothing of the estimator but :mod:`estimator.layout`, so that every other
module may import it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .layout import LOG_BETA_DT_RANGE, Layout

COV_FLOOR = 1e-7
"""The floor ``(COV_FLOOR nu_hat)^2`` added to the variances of nu_hat, in the fit's weighting and
in the intervals' and the criterion's covariance: it keeps the weights finite for a noiseless
series (a pure drift has an exact WV and a zero covariance) and is far below any real noise."""

BOUNDARY_SHARE = 1e-6
"""A component whose share of the fitted WV is below this at every scale is at its boundary
(amplitude zero): the data do not support it."""

CLAMP_TOL = 1e-9
"""A GM term's ``log(beta dt)`` within this of its clamp (:data:`estimator.layout.LOG_BETA_DT_RANGE`)
counts as at the clamp: its correlation time is not determined by the data."""


CPU_LANE_CHUNK = 4
"""On the CPU, batches of fits run as a ``lax.map`` over vmapped chunks of this many (see :func:`lane_chunk`)."""


def lane_chunk(b: int) -> int:
    """How many fits of a batch of ``b`` run as one vmapped chunk (the rest in a ``lax.map`` over the
    chunks, inside the same compiled program): all ``b`` on an accelerator, where the lanes run in
    parallel; :data:`CPU_LANE_CHUNK` on the CPU, where a vmapped Levenberg-Marquardt batch runs every
    lane until its slowest one stops and buys no parallelism (measured at N = 1e6: 0.30 s per refit
    vmapped by 16, 0.22 s one at a time; at N = 2^17 a batch of 200 vmapped whole ran at 0.8x the
    fits per second of a Python loop of single fits)."""
    return b if jax.default_backend() != "cpu" else min(b, CPU_LANE_CHUNK)


def map_in_chunks(fn, xs, size: int):
    """``vmap(fn)(xs)`` computed as a ``lax.map`` over vmapped chunks of ``size`` along the leading
    axis of ``xs`` (an array or a pytree of arrays; the whole batch at once when ``size`` is at least its
    length); the values are those of ``fn`` on each."""
    if size >= jax.tree.leaves(xs)[0].shape[0]:
        return jax.vmap(fn)(xs)
    return jax.lax.map(fn, xs, batch_size=size)


def scales(levels: int) -> Float[Array, " J"]:
    """``tau_j = 2^j``, j = 1..J (samples), as float64: the Haar scales of J = ``levels`` levels."""
    return 2.0 ** jnp.arange(1, levels + 1)


def n_coef(n: int, levels: int) -> Int[Array, " J"]:
    """``M_j = N - 2^j + 1``: the number of non-boundary Haar MODWT coefficients at level j (integers)."""
    return n - 2 ** jnp.arange(1, levels + 1) + 1


def floor_cov(cov: Float[Array, "J J"], nu_hat: Float[Array, " J"]) -> Float[Array, "J J"]:
    """``cov + diag((COV_FLOOR nu_hat)^2)`` (see :data:`COV_FLOOR`)."""
    return cov + jnp.diag(jnp.square(COV_FLOOR * nu_hat))


def masked_wv(layout: Layout, u, tau, mask) -> Float[Array, " J"]:
    """``nu(u) = sum_k mask_k nu_k(u_k)``: the WV of the sub-model ``mask`` of ``layout`` at the scales
    ``tau`` (samples); ``mask`` is 0/1 per component."""
    return jnp.sum(mask[:, None] * layout.component_wv(u, tau), axis=0)


def at_boundary(layout: Layout, u, comp_wv: Float[Array, "K J"]):
    """Per component, whether it is at its boundary: its share ``nu_k / sum_k nu_k`` of the fitted WV
    is below :data:`BOUNDARY_SHARE` at every scale, or (a GM term) its ``log(beta dt)`` sits at its
    clamp. ``comp_wv`` is each component's WV at ``u`` (a zero row for a component left out of a
    sub-model; the caller masks those out of the result)."""
    share = jnp.max(comp_wv / jnp.sum(comp_wv, axis=0)[None, :], axis=1)
    edge = share < BOUNDARY_SHARE
    if layout.gm:
        gm = jnp.asarray(layout.gm)
        lb = u[jnp.asarray(layout.gm_log_beta_dt)]
        clamp = (lb <= LOG_BETA_DT_RANGE[0] + CLAMP_TOL) | (lb >= LOG_BETA_DT_RANGE[1] - CLAMP_TOL)
        edge = edge.at[gm].set(edge[gm] | clamp)
    return edge


def components_json(model, kf: list[dict], at_boundary) -> list[dict]:
    """The ``components`` list of a fit's JSON object (GMWM, maximum likelihood, joint): per
    component its kind, estimated (discrete) and Kalman-filter parameters, KF units and boundary flag."""
    return [
        {
            "kind": comp.kind,
            "estimated": {k: float(v) for k, v in comp.params.items()},
            "kf": {k: float(v) for k, v in table.items()},
            "units": dict(comp.kf_units),
            "at_boundary": bool(edge),
        }
        # an array's flags as Python bools in one transfer (iterating a JAX array runs an eager program)
        for comp, table, edge in zip(
            model.components, kf, at_boundary.tolist() if hasattr(at_boundary, "tolist") else at_boundary, strict=True
        )
    ]
