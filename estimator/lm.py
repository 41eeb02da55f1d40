"""A Levenberg-Marquardt solver for many small least-squares problems at once (one per vmapped lane).

It takes the same steps as optimistix's ``LevenbergMarquardt`` (damped Gauss-Newton with a
classical trust region on the damping, Cauchy termination), but each step is a handful of plain
array operations on the lane's own ``J x p`` Jacobian:

    (J^T J + lambda I) delta = J^T r,      u_eval = u - delta,

solved by a Cholesky factorisation of the ``p x p`` normal matrix, unrolled over ``p`` (no library
call). The trust region: the step is accepted when the actual reduction of ``0.5 |r|^2`` is at least
0.01 of the predicted ``0.5 (|r + J d|^2 - |r|^2)``; the step size ``1 / lambda`` is multiplied by
3.5 when the ratio exceeds 0.99 and by 0.25 when the step is rejected; it starts at 1. The solve
stops on an accepted step with ``max_i |du_i| / (atol + rtol |u_i|) < 1`` and
``max_j |dr_j| / (atol + rtol |r_j|) < 1`` (both, as optimistix's ``cauchy_termination``).

Why: on a GPU, optimistix's step (a ``FunctionLinearOperator``, lineax's QR of the stacked
``[J; sqrt(lambda) I]``, a ``cond`` on acceptance that vmap turns into both branches) is dozens of
small kernels per step for every lane of a batch, and a vmapped while loop runs them for all lanes
until the slowest stops: a batch of fits is bound by kernel launches, not arithmetic. Here a step
is a few fused elementwise kernels over all lanes. The normal equations square the condition number
of ``J``, which only perturbs the length of a step, not its fixed point ``J^T r = 0``: the optimum
is the same and is found to the same tolerance (tested against optimistix in
``tests/estimator/test_lm.py``). A non-finite step (a singular normal matrix) is rejected like a
step that raises the objective, which enlarges lambda.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

HIGH_CUTOFF, LOW_CUTOFF = 0.99, 0.01
HIGH_CONSTANT, LOW_CONSTANT = 3.5, 0.25
LOOPS = ("while", "scan")


def cholesky_solve(a, b):
    """``a^-1 b`` for a symmetric positive-definite ``p x p`` matrix ``a`` (last two axes) and ``b``
    (last axis), by an unrolled Cholesky factorisation ``a = L L^T`` and two triangular solves:
    about ``p^3 / 3`` scalar operations that XLA fuses into one kernel (``p`` is small and static)."""
    p = a.shape[-1]
    low = [[None] * p for _ in range(p)]
    for j in range(p):
        d = a[..., j, j] - sum(low[j][k] ** 2 for k in range(j))
        low[j][j] = jnp.sqrt(d)
        for i in range(j + 1, p):
            low[i][j] = (a[..., i, j] - sum(low[i][k] * low[j][k] for k in range(j))) / low[j][j]
    y = [None] * p
    for i in range(p):
        y[i] = (b[..., i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [None] * p
    for i in reversed(range(p)):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, p))) / low[i][i]
    return jnp.stack(x, axis=-1)


def _residual_and_jac(fn, u, args):
    """``(r, dr/du)`` at ``u``: one forward-mode pass with ``p`` tangents."""
    jac, r = jax.jacfwd(lambda v: (fn(v, args),) * 2, has_aux=True)(u)
    return r, jac


def least_squares(fn, u0, args, *, max_steps: int, rtol: float, atol: float, loop: str = "while"):
    """Minimise ``0.5 |fn(u, args)|^2`` from ``u0`` (one lane; vmap for a batch).

    Args:
        fn: the residual ``(u [p], args) -> r [J]``.
        max_steps: at most this many evaluations (optimistix's count: the first evaluates ``u0``).
        rtol, atol: the Cauchy termination tolerances (see the module docstring).
        loop: ``"while"`` stops when the lane (under vmap: every lane) has terminated; ``"scan"``
            always runs ``max_steps`` iterations, a terminated lane frozen (a fixed trip count).
    Returns ``(u, converged, num_steps)``: the last accepted point, whether the termination test
    was met within ``max_steps``, and the number of evaluations made.
    """
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {LOOPS}, got {loop!r}")
    u0 = jnp.asarray(u0, dtype=jnp.float64)
    p = u0.shape[0]
    r0 = jax.eval_shape(lambda v: fn(v, args), u0)
    zero_r = jnp.zeros(r0.shape, r0.dtype)
    # (u, r, jac, u_eval, step_size, first, done, n)
    zero_jac = jnp.zeros(r0.shape + (p,), r0.dtype)
    init = (u0, zero_r, zero_jac, u0, jnp.float64(1.0), jnp.bool_(True), jnp.bool_(False), jnp.int32(0))
    eye = jnp.eye(p, dtype=u0.dtype)
    eps = jnp.finfo(u0.dtype).eps
    big = jnp.finfo(u0.dtype).max

    def step(state):
        u, r, jac, u_eval, step_size, first, done, n = state
        r_e, jac_e = _residual_and_jac(fn, u_eval, args)
        f = 0.5 * (r @ r)
        f_e = 0.5 * (r_e @ r_e)
        f_e = jnp.where(jnp.isfinite(f_e), f_e, jnp.inf)
        d = u_eval - u
        jd = jac @ d + r
        pred = 0.5 * (jd @ jd) - f
        diff = f_e - f
        accept = (diff <= LOW_CUTOFF * pred) | first
        good = (diff < HIGH_CUTOFF * pred) & (pred < 0) & ~first
        step_size = step_size * jnp.where(accept, jnp.where(good, HIGH_CONSTANT, 1.0), LOW_CONSTANT)
        y_ok = jnp.max(jnp.abs(d) / (atol + rtol * jnp.abs(u_eval))) < 1
        f_ok = jnp.max(jnp.abs(r_e - r) / (atol + rtol * jnp.abs(r_e))) < 1
        terminate = accept & y_ok & f_ok & ~first
        u, r, jac = (jnp.where(accept, new, old) for new, old in ((u_eval, u), (r_e, r), (jac_e, jac)))
        lm = jnp.where(step_size > eps, 1.0 / jnp.where(step_size > eps, step_size, 1.0), big)
        delta = cholesky_solve(jac.T @ jac + lm * eye, jac.T @ r)
        u_next = u - delta
        # a non-finite step is evaluated as an infinite objective: rejected, lambda grows
        u_next = jnp.where(jnp.all(jnp.isfinite(u_next)), u_next, u + jnp.inf)
        return (u, r, jac, u_next, step_size, jnp.bool_(False), terminate, n + 1)

    def frozen_step(state):
        new = step(state)
        live = ~state[6]
        return jax.tree.map(lambda a, b: jnp.where(live, a, b), new, state)

    if loop == "while":
        out = jax.lax.while_loop(lambda s: ~s[6] & (s[7] < max_steps), step, init)
    else:
        out, _ = jax.lax.scan(lambda s, _: (frozen_step(s), None), init, None, length=max_steps)
    u, _, _, _, _, _, done, n = out
    return u, done, n
