"""The fast path of the parametric bootstrap (:func:`estimator.inference.bootstrap`): series of
the same law drawn more cheaply, a cheaper way to the same refits.

Simulation, innovations form (:func:`simulate_wv_innovations`, used where the model has a WN term
and a GM or RW term). The WN + GM + RW part is a linear Gaussian state space, and its law
factorises as ``p(x) = prod_k p(x_k | x_<k)``, each factor ``N(H m_k, S_k)`` with the Kalman
filter's predicted mean ``m_k`` and innovation variance ``S_k``. Those variances and gains depend on
the model only (:func:`innovation_gains`: one Riccati recursion per bootstrap, stopped at its
steady state), so each series needs one normal per sample and two AR(1) recurrences
(:func:`simulate_innovations`), instead of one normal per sample and component: at N = 1e6 the
threefry normals were most of a bootstrap's CPU time. The law is exact (tested against the
closed-form covariance); the draws are not those of :meth:`NoiseModel.simulate`.

Simulation, components' own draws (:func:`simulate_wv_blocked`, the fallback). Each series is the
model's own draw (:meth:`sim.imu_models.NoiseModel.simulate`: one subkey per component, the same
normal draws), but the two recurrences that dominated the CPU time after the draws are computed by blocks:

    GM:  x_k = phi x_{k-1} + b_k,   RW:  x_k = x_{k-1} + eta_{k-1}   (phi = 1),

split into blocks of ``L`` samples. Inside a block the recurrence from a zero start is one
matrix product with the ``L x L`` lower-triangular ``T_ij = phi^(i-j)`` (i >= j); the value at
the end of every block then obeys the same recurrence with ``phi^L`` on N / L samples (solved the
same way, recursively), and each block adds ``phi^(i+1)`` times the previous block's end. The
values are those of the sequential recurrence up to rounding (each output is a sum of at most
``L log_L N`` products, against the ``2 log2 N`` levels of ``jax.lax.associative_scan``), with
``phi^k = exp(-k beta dt)`` exact also for phi near 1. Other processes use their own ``simulate``.

Refit (:func:`warm_refit`). A parametric bootstrap refits each replication's wavelet variance
with the estimator's own weighting (the pilot fit and its model covariance, per replication, as
:func:`estimator.gmwm.fit_core`), but the optimum of a replication lies near the fit it was
simulated from: two Levenberg-Marquardt runs of the full model, started at ``u_hat`` and at the
best grid point, replace the grid + sub-model starts (54 runs for WN+GM+RW). A replication where
either run does not converge, the two end at different objectives, a component ends at its
boundary (where the sub-model starts matter) or a grid start does better, is refitted by the
full estimator (:func:`estimator.gmwm.solve_submodels`, every start), one at a time, so that the
answer is the global estimator's wherever the warm start could differ from it.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from sim.imu_models import NoiseModel

from .core import COV_FLOOR, at_boundary, floor_cov, map_in_chunks, masked_wv, scales
from .covariance import kernel_chunks, model_wv_covariances
from .gmwm import STATIONARY_TOL, pilot_start, solve_submodels, whitening
from .layout import Layout
from .starts import grid_starts
from .wavelet_variance import wv_core

BLOCK = 32
"""Samples per block of the blocked recurrence: ``2 BLOCK`` flops per sample in one matrix product."""
SIM_SAMPLES_PER_CHUNK = 2**23
"""Series simulated at a time (``max(1, SIM_SAMPLES_PER_CHUNK // N)``, vmapped inside a ``lax.map``)."""


def _powers(phi, beta_dt, k):
    """``phi^k`` for integer-valued ``k >= 0``: ``exp(-k beta_dt)`` for phi > 0 (exact near 1),
    ``sign(phi)^k |phi|^k`` otherwise."""
    sign = jnp.where((phi < 0.0) & (jnp.mod(k, 2.0) == 1.0), -1.0, 1.0)
    value = jnp.where(phi > 0.0, jnp.exp(-k * jnp.where(phi > 0.0, beta_dt, 0.0)), sign * jnp.abs(phi) ** k)
    return jnp.where(k == 0.0, 1.0, value)


def ar1_recurrence(b, phi, beta_dt, block: int = BLOCK):
    """``x_k = phi x_{k-1} + b_k`` along the last axis of ``b`` (``x_{-1} = 0``), ``beta_dt =
    -log(phi)`` for phi > 0 (``phi = 1, beta_dt = 0``: the cumulative sum), by blocks (see the
    module docstring)."""
    n = b.shape[-1]
    m = -(-n // block)
    bp = jnp.pad(b, [(0, 0)] * (b.ndim - 1) + [(0, m * block - n)]).reshape(b.shape[:-1] + (m, block))
    i = jnp.arange(block, dtype=b.dtype)
    lag = i[:, None] - i[None, :]
    t_mat = jnp.where(lag >= 0, _powers(phi, beta_dt, jnp.maximum(lag, 0.0)), 0.0)  # T_ij = phi^(i-j)
    y = bp @ t_mat.T  # each block from a zero start
    if m > 1:
        # the value at the end of every block: the same recurrence with phi^L
        phi_l = _powers(phi, beta_dt, float(block))
        beta_l = jnp.where(phi > 0.0, block * beta_dt, -jnp.log(jnp.abs(phi_l)))  # -log(phi^L), phi^L >= 0
        ends = ar1_recurrence(y[..., -1], phi_l, beta_l, block)
        prev = jnp.concatenate([jnp.zeros_like(ends[..., :1]), ends[..., :-1]], axis=-1)
        y = y + prev[..., None] * _powers(phi, beta_dt, i + 1.0)
    return y.reshape(b.shape[:-1] + (m * block,))[..., :n]


def simulate_blocked(model: NoiseModel, key, n: int):
    """:meth:`NoiseModel.simulate` (the same subkeys and normal draws) with the GM and RW
    recurrences by blocks (:func:`ar1_recurrence`); equal to it up to rounding."""
    keys = jax.random.split(key, len(model.components))
    out = []
    for c, k in zip(model.components, keys, strict=True):
        if c.kind == "GM" and math.prod(jnp.shape(c.phi)) == 1:
            dtype = c.sigma2.dtype
            z = jax.random.normal(k, (n,), dtype=dtype)
            b = (jnp.sqrt(c.sigma2) * z).at[0].set(jnp.sqrt(c.stationary_variance) * z[0])
            out.append(ar1_recurrence(b, c.phi, c.beta_dt))
        elif c.kind == "RW" and math.prod(jnp.shape(c.gamma2)) == 1:
            eta = jnp.sqrt(c.gamma2) * jax.random.normal(k, (n - 1,), dtype=c.gamma2.dtype)
            walk = ar1_recurrence(eta, jnp.ones((), eta.dtype), jnp.zeros((), eta.dtype))
            out.append(jnp.concatenate([jnp.zeros((1,), eta.dtype), walk]))
        else:
            out.append(c.simulate(k, n))
    return sum(out)


INNOVATION_CHUNK = 4096
"""Riccati steps per chunk of :func:`innovation_gains` (the recursion stops once a chunk ends converged)."""
INNOVATION_SAMPLES_PER_CHUNK = 2**20
"""Series simulated at a time by :func:`simulate_wv_innovations` (``max(1, this // N)``, vmapped inside a
``lax.map``): at N = 1e6 one series at a time, which measured ~10% less CPU than 8 vmapped."""
WV_BLOCKED_FROM = 2**18
"""From this N on, the bootstrap's wavelet variances take the blocked pyramid (:mod:`estimator.wv_blocked`,
the same block sums, the squares added in another order), below the estimator's own threshold: at N = 1e6 it
measured 31 against 57 ms of CPU per series on the loaded 2-core machine (39 against 41 in a quieter run;
``validation/bench_bootstrap_sim_parts``)."""
RICCATI_RTOL = 1e-14
"""The Riccati recursion counts as converged when a step moves ``P`` by at most this, relative."""


def state_space(model: NoiseModel):
    """The WN + GM + RW part of ``model`` as a linear Gaussian state space, or None.

    States ``s = (g_1, ..., g_m, r)`` (each GM, and the sum of the RWs), observed as
    ``x_k = H s_k + w_k`` with ``H = (1, ..., 1)`` and ``w_k ~ N(0, r2)`` (``r2``: the sum of the WN
    ``sigma2``); ``s_{k+1} = F s_k + q_k``, ``F = diag(phi_1, ..., phi_m, 1)``, ``q_k ~ N(0, diag(Q))``
    with ``Q = (sigma2_1, ..., sigma2_m, gamma2)``; ``s_0 ~ N(0, diag(P0))``, ``P0`` the GM stationary
    variances and 0 for the walk (``r_0 = 0``, as :class:`sim.imu_models.RandomWalk`).

    Returns ``(f, beta_dt, q, p0, r2, others)`` (``beta_dt = -log f``, 0 for the walk; ``others``: the
    remaining components, simulated by their own ``simulate``), or None where the innovations form
    does not apply: no WN term (``r2 > 0`` keeps every innovation variance positive), no GM or RW
    term, or a batched parameter.
    """
    f, beta, q, p0, r2, rw, others = [], [], [], [], [], [], []
    for c in model.components:
        shapes = [math.prod(jnp.shape(getattr(c, a))) for a in ("sigma2", "phi", "gamma2") if hasattr(c, a)]
        if any(s != 1 for s in shapes):
            return None
        if c.kind == "WN":
            r2.append(c.sigma2)
        elif c.kind == "GM":
            f.append(c.phi)
            beta.append(c.beta_dt)
            q.append(c.sigma2)
            p0.append(c.stationary_variance)
        elif c.kind == "RW":
            rw.append(c.gamma2)
        else:
            others.append(c)
    if not r2 or not (f or rw):
        return None
    if rw:
        f.append(jnp.ones(()))
        beta.append(jnp.zeros(()))
        q.append(sum(rw))
        p0.append(jnp.zeros(()))
    arr = [jnp.stack([jnp.asarray(v, jnp.float64).reshape(()) for v in a]) for a in (f, beta, q, p0)]
    return (*arr, jnp.asarray(sum(r2), jnp.float64).reshape(()), tuple(others))


def innovation_gains(f, q, p0, r2, n: int, chunk: int = INNOVATION_CHUNK):
    """The Kalman filter of :func:`state_space` run on its covariances only (no data): for k < n,

        S_k = H P_k H^T + r2,   K_k = P_k H^T / S_k,
        P_k^+ = (I - K_k H) P_k (I - K_k H)^T + r2 K_k K_k^T   (Joseph form),
        P_{k+1} = F P_k^+ F^T + diag(Q),   P_0 = diag(P0).

    Returns ``w`` [n] (``r2 / sqrt(S_k)``) and ``coef`` [d, n] (``K_k sqrt(S_k)``), the coefficients
    of :func:`innovations_series`. They depend on
    the model only, not on the draws, so one recursion serves every replication. It runs in chunks
    of ``chunk`` steps and stops after the first chunk whose last step moves ``P`` by at most
    :data:`RICCATI_RTOL` (relative): the steady state, whose values fill the rest."""
    d = f.shape[0]
    m = -(-n // chunk)

    def step(p, _):
        h = jnp.sum(p, axis=1)  # P H^T
        s = jnp.sum(h) + r2
        k = h / s
        a = jnp.eye(d) - k[:, None]
        p_plus = a @ p @ a.T + r2 * jnp.outer(k, k)
        p_next = f[:, None] * p_plus * f[None, :] + jnp.diag(q)
        root = jnp.sqrt(s)
        return p_next, (r2 / root, k * root, p_next)

    def body(state):
        i, p, _, roots, coefs = state
        p_end, (root, coef, ps) = jax.lax.scan(step, p, None, length=chunk)
        roots = jax.lax.dynamic_update_slice(roots, root, (i * chunk,))
        coefs = jax.lax.dynamic_update_slice(coefs, coef.T, (jnp.int32(0), i * chunk))
        moved = jnp.max(jnp.abs(ps[-1] - ps[-2])) <= RICCATI_RTOL * jnp.max(jnp.abs(ps[-1]))
        return i + 1, p_end, moved, roots, coefs

    init = (jnp.int32(0), jnp.diag(p0), jnp.bool_(False), jnp.zeros(m * chunk), jnp.zeros((d, m * chunk)))
    i, _, _, roots, coefs = jax.lax.while_loop(lambda s: (s[0] < m) & ~s[2], body, init)
    last = i * chunk - 1
    idx = jnp.arange(m * chunk)
    roots = jnp.where(idx > last, roots[last], roots)
    coefs = jnp.where((idx > last)[None, :], coefs[:, last][:, None], coefs)
    return roots[:n], coefs[:, :n]


def innovations_series(gains, e, f, beta):
    """``x_k = H a_k + (r2 / sqrt(S_k)) e_k`` with the filtered means ``a_k = E[s_k | x_0..x_k]``,
    ``a_k = F a_{k-1} + K_k sqrt(S_k) e_k`` (``a_{-1} = 0``): the innovations form of
    :func:`simulate_innovations` written with the filtered instead of the predicted mean (``m_k =
    F a_{k-1}``, ``1 - H K_k = r2 / S_k``), so that no array is shifted by a sample. Each coordinate of
    ``a`` is an AR(1) recurrence (``F`` is diagonal), by blocks (:func:`ar1_recurrence`)."""
    w, coef = gains
    return w * e + jnp.sum(jax.vmap(ar1_recurrence)(coef * e, f, beta), axis=0)


def simulate_innovations(space, gains, key, n: int):
    """One series of the model of :func:`state_space` from its innovations: ``e_k ~ N(0, 1)``,

        x_k = H m_k + sqrt(S_k) e_k,   m_{k+1} = F (m_k + K_k sqrt(S_k) e_k),   m_0 = 0,

    with ``m_k = E[s_k | x_0..x_{k-1}]`` and the gains of :func:`innovation_gains`
    (computed as :func:`innovations_series`).
    This is the factorisation ``p(x) = prod_k p(x_k | x_<k)`` of the same Gaussian law as
    :meth:`NoiseModel.simulate` (exact, not an approximation), from ``n`` normals instead of one
    per sample and component (``3 n`` for WN+GM+RW): the normal draws were most of a bootstrap's
    CPU time. The draws differ from ``simulate``'s. Other components (QN, ...) are added from
    their own ``simulate``."""
    f, beta, _, _, _, others = space
    keys = jax.random.split(key, 1 + len(others))
    x = innovations_series(gains, jax.random.normal(keys[0], (n,), dtype=jnp.float64), f, beta)
    for c, k in zip(others, keys[1:], strict=True):
        x = x + c.simulate(k, n)
    return x


def simulate_wv_innovations(model: NoiseModel, keys, n: int, levels: int, robust: bool, c, blocked=None):
    """The wavelet variances of ``len(keys)`` series of ``n`` samples from ``model`` by
    :func:`simulate_innovations` (the same law as :func:`simulate_wv_blocked`, other draws), or by
    :func:`simulate_wv_blocked` where :func:`state_space` does not apply. ``blocked``: as
    :func:`estimator.wavelet_variance.wv_core`; None: from N = :data:`WV_BLOCKED_FROM` on."""
    space = state_space(model)
    if space is None:
        return simulate_wv_blocked(model, keys, n, levels, robust, c)
    blocked = n >= WV_BLOCKED_FROM if blocked is None else blocked
    f, _, q, p0, r2, _ = space
    gains = innovation_gains(f, q, p0, r2, n)

    def one(k):
        return wv_core(simulate_innovations(space, gains, k, n), levels, robust, c, jnp.float64, blocked)

    # one series at a time: on the CPU a vmapped chunk of series was ~10% slower (memory traffic)
    chunk = max(1, min(keys.shape[0], INNOVATION_SAMPLES_PER_CHUNK // n))
    return jax.lax.map(one, keys, batch_size=chunk if chunk > 1 else None)


def simulate_wv_blocked(model: NoiseModel, keys, n: int, levels: int, robust: bool, c):
    """The wavelet variances of ``len(keys)`` series of ``n`` samples (:func:`simulate_blocked`),
    as :func:`estimator.inference.simulate_wv` (same draws; equal up to rounding)."""

    def one(k):
        return wv_core(simulate_blocked(model, k, n), levels, robust, c, jnp.float64)

    chunk = max(1, min(keys.shape[0], SIM_SAMPLES_PER_CHUNK // n))
    return jax.lax.map(one, keys, batch_size=chunk)


def model_wv_variances(difference_spectra, n: int, levels: int, eff: float = 1.0, chunk: int = 2**13):
    """The diagonal of :func:`estimator.covariance.model_wv_covariances` (C x J): the same trapezoid
    sum on the same grid, ``Var(nu_hat_j) = 2 (2 / N) sum_f K_j(f)^2 S_d(f)^2 / M_j / eff`` plus the
    f = 0 ordinate, without the J (J - 1) / 2 off-diagonal products, which the diagonal weighting
    never reads (a ninth of the flops at J = 18). Equal to that diagonal up to rounding."""
    k_max, k, kerns = kernel_chunks(n, levels, chunk)
    tau = scales(levels)

    def body(acc, xs):
        k_c, kern = xs
        s = jnp.where((k_c <= k_max)[None, :], difference_spectra(k_c / n), 0.0)  # [C, chunk]
        return acc + jnp.square(kern).T @ jnp.square(s).T, None

    n_models = difference_spectra(jnp.zeros(1)).shape[0]
    acc, _ = jax.lax.scan(body, jnp.zeros((levels, n_models)), (k, kerns))
    g0 = jnp.square(tau)[None, :] / 16.0 * difference_spectra(jnp.zeros(1))[:, :1]  # [C, J]: the f = 0 ordinate
    c_diag = 2.0 * acc.T / n + jnp.square(g0) / n
    return 2.0 * c_diag / (n - tau + 1.0) / eff


def _full_residual(u, args):
    """``W (nu_hat - nu(max(u, lower)))`` of the full model (as the estimator's residual)."""
    layout, nu_hat, whiten, tau, lower = args
    return whiten @ (nu_hat - masked_wv(layout, jnp.maximum(u, lower), tau, jnp.ones(layout.n_components)))


def warm_refit(
    nu_star,
    u_hat,
    tau,
    layout: Layout,
    weighting: str,
    n: int,
    eff: float,
    n_starts=4,
    max_steps=64,
    rtol=1e-8,
    batch_size=4,
):
    """Refits of the B wavelet variances ``nu_star`` (B x J) for the bootstrap: the estimator's
    pilot weighting of each (the B pilot integrals in one pass, as
    :func:`estimator.inference.refit_wv`), then one Levenberg-Marquardt run of the full model
    from ``u_hat``; where it does not converge or ends above the full model's best grid start,
    the full estimator (every sub-model and start). Returns ``(u, objective, converged, warm)``
    of the full model (``warm``: the warm run was kept)."""
    import optimistix as optx  # imported when traced (as estimator.gmwm)

    u0 = jax.vmap(lambda nu: pilot_start(layout, nu, tau, n, eff))(nu_star)

    def spectra(f):
        return jax.vmap(lambda u: NoiseModel(layout.components(u)).difference_spectrum(f))(u0)

    if weighting == "diag":  # W = diag(V)^-1/2 reads the variances only
        var = model_wv_variances(spectra, n, tau.shape[0], eff) + jnp.square(COV_FLOOR * nu_star)
        whitens = jax.vmap(jnp.diag)(1.0 / jnp.sqrt(var))
    else:
        covs = jax.vmap(floor_cov)(model_wv_covariances(spectra, n, tau.shape[0], eff), nu_star)
        whitens = jax.vmap(lambda c: whitening(c, weighting))(covs)
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=rtol)
    amp = jnp.asarray(layout.amplitude)

    def warm(args):
        nu, whiten = args
        grid_u, grid_obj, template = grid_starts(layout, nu, whiten, tau, 1)
        # the estimator's lower bound on the amplitudes (1e-6 of the floor: see solve_submodels)
        lower = jnp.full(layout.n_params, -jnp.inf).at[amp].set(template[-1, amp] - jnp.log(1e6))
        fargs = (layout, nu, whiten, tau, lower)

        def run(u0):
            sol = optx.least_squares(
                _full_residual, solver, jnp.maximum(u0, lower), args=fargs, max_steps=max_steps, throw=False
            )
            u = layout.clamp(jnp.maximum(sol.value, lower))
            r = _full_residual(u, fargs)
            obj = jnp.where(jnp.all(jnp.isfinite(r)), r @ r, jnp.inf)
            # converged: LM's own test, or first-order optimality (as the estimator's stationary test)
            jac = jax.jacfwd(_full_residual)(u, fargs)
            left, sv, _ = jnp.linalg.svd(jac, full_matrices=False)
            decrement = jnp.sum(jnp.where(sv > sv[0] * 1e-12, left.T @ r, 0.0) ** 2)
            conv = (sol.result == optx.RESULTS.successful) | (decrement <= STATIONARY_TOL * (1.0 + r @ r))
            return u, obj, conv

        # two starts, the fit and the best grid point of the full model: kept where both reach the
        # same interior optimum (no component at its boundary) and no grid start does better
        us, objs, convs = jax.vmap(run)(jnp.stack([u_hat, grid_u[-1, 0]]))
        u, obj, conv = us[0], objs[0], convs[0]
        agree = jnp.abs(objs[1] - objs[0]) <= 1e-7 * (1.0 + objs[0])
        interior = ~jnp.any(at_boundary(layout, u, layout.component_wv(u, tau)))
        keep = conv & convs[1] & agree & interior & (obj <= grid_obj[-1, 0] * (1.0 + 1e-10))
        return layout.sort_gm(u), obj, conv, keep

    u_w, obj_w, conv_w, keep = map_in_chunks(warm, (nu_star, whitens), batch_size)

    def settle(args):
        nu, whiten, u, obj, conv, ok = args

        def full():
            core = solve_submodels(nu, tau, whiten, layout, n_starts, max_steps, rtol)
            return core.u[-1], core.objective[-1], core.converged[-1]

        return jax.lax.cond(ok, lambda: (u, obj, conv), full)

    u, obj, conv = jax.lax.map(settle, (nu_star, whitens, u_w, obj_w, conv_w, keep))
    return u, obj, conv, keep
