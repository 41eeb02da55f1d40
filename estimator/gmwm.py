"""The Generalized Method of Wavelet Moments: fit a noise model to an empirical wavelet variance.

    theta_hat = argmin_theta (nu_hat - nu(theta))^T Omega (nu_hat - nu(theta)),

with ``nu(theta) = sum_k nu_k(theta_k)`` the model's theoretical Haar WV at scales 2^1..2^J and
``Omega = V^-1`` the inverse of the asymptotic covariance of ``nu_hat`` (its diagonal only with
``weighting="diag"``), computed from the spectrum of a pilot fit (:func:`pilot_covariance`).
The objective is written as ``|W (nu_hat - nu(theta))|^2`` with
``Omega = W^T W`` and minimised by Levenberg-Marquardt (optimistix) on the whitened residuals,
in the unconstrained parameters of each process (log variances, ``log(beta dt)`` for GM), with
exact Jacobians by forward-mode autodiff.

Global and deterministic by construction:

1. Starting values come from the data (:mod:`estimator.starts`): a grid over the GM correlation
   times with an exact non-negative least-squares solve for all amplitudes at each point.
2. Every sub-model (each non-empty subset of the components) is fitted too, in order of size,
   and the fit of each sub-model with one component fewer is a start of the larger one, its
   missing component at a negligible amplitude. Levenberg-Marquardt never accepts a step that
   raises the objective, so a model never ends worse than any model it contains.
3. All starts of a size run as one vmapped batch; the best is kept. GM terms are reported in
   order of increasing correlation time, and the model string's order does not matter.
"""

from __future__ import annotations

import math
from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from sim.imu_models import NoiseModel, check_freq

from .core import BOUNDARY_SHARE, at_boundary, components_json, floor_cov, lane_chunk, map_in_chunks, masked_wv  # noqa: F401  (BOUNDARY_SHARE re-exported)
from .covariance import model_wv_covariance
from .gof import gof_p_value
from .layout import Layout, layout_of
from .robust import DEFAULT_EFF
from .starts import grid_starts, subsets
from .wavelet_variance import (
    WaveletVariance,
    assemble_wv,
    check_levels,
    check_series,
    robust_constants,
)

WEIGHTINGS = ("diag", "full")
LM_SOLVERS = ("optimistix", "fused", "fused_scan")
STATIONARY_TOL = 1e-8
"""A fit counts as converged when a Gauss-Newton step would lower its objective by less than this
(relative to 1 + objective), or when Levenberg-Marquardt met its own tolerance."""

SUBMODEL_LANE_CHUNK = 32
"""On the CPU, :func:`solve_submodels` runs a level's Levenberg-Marquardt lanes as a loop over vmapped
chunks of this many real lanes (issue 18: ``select``'s union, 7 components). A vmapped LM batch runs
every lane until its slowest one stops, and the levels' lane tables are padded to the widest level
(1,960 lanes for 949 real ones at k = 7): in chunks, only the real lanes run (1,024 lane slots at
k = 7), and a chunk stops with its own slowest lane. Used only where the chunks hold fewer lane slots
than the padded levels (k >= 5: ``gmwm fit`` of WN+GM+RW, k = 3, keeps one batch of 18 lanes a level).
The lanes are independent, so the fits are those of the whole batch. On an accelerator (where the
lanes run in parallel) the whole level is one batch."""


def submodel_lane_chunk() -> int | None:
    """:data:`SUBMODEL_LANE_CHUNK` on the CPU, None (the whole level at once) on an accelerator."""
    return SUBMODEL_LANE_CHUNK if jax.default_backend() == "cpu" else None


def whitening(cov: Float[Array, "J J"], weighting: str) -> Float[Array, "J J"]:
    """``W`` with ``W^T W = Omega``: ``diag(V)^-1/2`` or ``L^-1`` for ``V = L L^T``."""
    if weighting == "diag":
        return jnp.diag(1.0 / jnp.sqrt(jnp.diagonal(cov)))
    import lineax as lx  # imported when traced: a one-shot gmwm process that loads its program never needs it

    chol = jnp.linalg.cholesky(cov)
    op = lx.MatrixLinearOperator(chol, lx.lower_triangular_tag)
    solve = lambda e: lx.linear_solve(op, e, lx.Triangular(), throw=False).value  # noqa: E731
    return jax.vmap(solve, out_axes=1)(jnp.eye(cov.shape[0]))


def _residual(u, args):
    layout, nu_hat, whiten, tau, mask, lower = args
    u = jnp.maximum(u, lower)
    return whiten @ (nu_hat - masked_wv(layout, u, tau, mask))


def _level_lists(k: int):
    """:func:`_level_tables` as Python lists (static: usable while tracing)."""
    masks = subsets(k)
    index = {m: i for i, m in enumerate(masks)}
    levels = [[i for i, m in enumerate(masks) if sum(m) == size] for size in range(1, k + 1)]
    width = max(len(lv) for lv in levels)
    lv_idx, lv_sub = [], []
    for lv in levels:
        lv = lv + [lv[-1]] * (width - len(lv))
        lv_idx.append(lv)
        rows = []
        for i in lv:
            m = masks[i]
            subs = [index.get(tuple(b and j != c for j, b in enumerate(m)), -1) if m[c] else -1 for c in range(k)]
            rows.append(subs)
        lv_sub.append(rows)
    return masks, lv_idx, lv_sub


def _level_tables(k: int):
    masks, lv_idx, lv_sub = _level_lists(k)
    return jnp.asarray(masks), jnp.asarray(lv_idx), jnp.asarray(lv_sub)


def _lane_tables(k: int, n_grid: int, chunk: int | None = None):
    """Which Levenberg-Marquardt runs each level of :func:`solve_submodels` needs, as static tables.

    A level's sub-models (``W`` of them, padded by repeating the last) each have ``n_grid`` grid
    starts and one start per component whose removal leaves a sub-model (the ``s`` components of a
    size-``s`` sub-model; none at size 1). The other slots of the ``[W, n_grid + k]`` start table are
    copies of the first grid start and give the same run, so only the distinct runs ("lanes") are
    solved: ``lanes[level] = [(w, slot), ...]`` padded to a common length by repeating the first,
    and ``slot_lane[level][w][slot]`` the lane that holds each slot (a copy points at its original).
    For ``k = 7`` (``select``'s union) this is 1,960 lanes for 2,695 slots; for ``k = 3``, 54 for 63.
    Returns ``(lane_w, lane_slot, slot_lane)`` of shapes ``[L, n_lanes]``, ``[L, n_lanes]``,
    ``[L, W, n_grid + k]``. With ``chunk``, the lanes of each level are padded to whole chunks of
    ``chunk`` and a fourth table, ``n_chunks`` (shape ``[L]``), counts each level's chunks of real lanes
    (:data:`SUBMODEL_LANE_CHUNK`)."""
    masks, lv_idx, lv_sub = _level_lists(k)
    lanes, slot_lane = [], []
    for idx, subs in zip(lv_idx, lv_sub, strict=True):
        real = len(dict.fromkeys(idx))  # the padding repeats the level's last sub-model
        lane, table = [], []
        for w in range(len(idx)):
            if w >= real:  # a padded copy of the last sub-model: its original's lanes
                table.append(list(table[real - 1]))
                continue
            row = []
            for slot in range(n_grid + k):
                if slot < n_grid or subs[w][slot - n_grid] >= 0:
                    lane.append((w, slot))
                    row.append(len(lane) - 1)
                else:
                    row.append(row[0])  # a copy of the first grid start
            table.append(row)
        assert all(sum(masks[i]) == sum(masks[idx[0]]) for i in idx)
        lanes.append(lane)
        slot_lane.append(table)
    width = max(len(lane) for lane in lanes)
    if chunk is not None:  # whole chunks of lanes: the last chunk of a level is padded
        width = -(-width // chunk) * chunk
    n_real = [len(lane) for lane in lanes]
    lanes = [lane + [lane[0]] * (width - len(lane)) for lane in lanes]
    lane_w = jnp.asarray([[w for w, _ in lane] for lane in lanes], dtype=jnp.int32)
    lane_slot = jnp.asarray([[slot for _, slot in lane] for lane in lanes], dtype=jnp.int32)
    if chunk is not None:
        n_chunks = tuple(-(-r // chunk) for r in n_real)  # Python ints: compared while tracing
        return lane_w, lane_slot, jnp.asarray(slot_lane, dtype=jnp.int32), n_chunks
    return lane_w, lane_slot, jnp.asarray(slot_lane, dtype=jnp.int32)


class _Core(eqx.Module):
    """Fitted unconstrained parameters of every sub-model and the diagnostics of the full one."""

    u: Float[Array, "M p"]
    objective: Float[Array, " M"]
    converged: Bool[Array, " M"]
    num_steps: Int[Array, " M"]


def pilot_start(layout: Layout, nu_hat, tau, n: int, eff: float) -> Float[Array, " p"]:
    """The pilot fit of :func:`pilot_covariance`: the full model's best grid point (unconstrained
    parameters) under the chi-square variances ``2 nu_hat^2 / eta_j``."""
    eta = jnp.maximum((n - tau + 1.0) / tau, 1.0) * eff
    grid_u, _, _ = grid_starts(layout, nu_hat, jnp.diag(jnp.sqrt(eta / 2.0) / nu_hat), tau, 1)
    return grid_u[-1, 0]


def pilot_covariance(layout: Layout, nu_hat, tau, n: int, eff: float) -> Float[Array, "J J"]:
    """The weighting's covariance: the model covariance of nu_hat (:mod:`estimator.covariance`) at a
    pilot fit, the best grid point of the full model under the chi-square variances
    ``2 nu_hat^2 / eta_j`` (the two-step GMM estimator: the weights are a fixed function of the data,
    not of the parameters being fitted)."""
    u0 = pilot_start(layout, nu_hat, tau, n, eff)
    if layout.chain is None and layout.first_level == 1:
        pilot = NoiseModel(layout.components(u0))
        cov = model_wv_covariance(pilot.difference_spectrum, n, tau.shape[0], eff)
    else:  # through the chain's output spectrum, and/or at the scales 2^first_level.. only
        first = layout.first_level - 1
        cov = model_wv_covariance(layout.difference_spectrum(u0), n, tau.shape[0] + first, eff)
        cov = cov[first:, first:]
    return floor_cov(cov, nu_hat)  # finite weights also for a noiseless series (estimator.core.COV_FLOOR)


@partial(jax.jit, static_argnames=("layout", "weighting", "n_starts", "max_steps", "rtol", "n", "eff", "lm"))
def fit_core(
    nu_hat,
    tau,
    layout: Layout,
    weighting: str,
    n_starts: int,
    max_steps: int,
    rtol: float,
    n: int,
    eff: float,
    lm: str = "optimistix",
):
    """The estimator's compiled core: the pilot weighting (:func:`pilot_covariance`), grid + NNLS
    starts and Levenberg-Marquardt on every sub-model of ``layout`` in order of size (see the module
    docstring). Returns ``(core, whiten, cov)``: the fits of all sub-models (``core.u[-1]`` the full
    model's), ``W`` and ``V``. Traceable and vmappable over ``nu_hat``."""
    cov = pilot_covariance(layout, nu_hat, tau, n, eff)
    whiten = whitening(cov, weighting)
    return solve_submodels(nu_hat, tau, whiten, layout, n_starts, max_steps, rtol, lm=lm), whiten, cov


def solve_submodels(
    nu_hat, tau, whiten, layout: Layout, n_starts: int, max_steps: int, rtol: float, grid_tau=None, lm: str = "optimistix"
) -> _Core:
    """Every sub-model fitted under a given whitening ``W`` (grid + NNLS starts, the nested
    sub-model starts, Levenberg-Marquardt; traceable). ``nu_hat`` and ``tau`` may stack several
    recordings' scales (:mod:`estimator.replicates`); ``grid_tau`` (default ``tau``) are the
    distinct dyadic scales on which the GM grid is laid. ``lm``: the Levenberg-Marquardt
    implementation, one of :data:`LM_SOLVERS` (``"fused"``: :mod:`estimator.lm`, the same steps in
    a few fused kernels per step, for batches on an accelerator; ``"fused_scan"``: the same with a
    fixed trip count of ``max_steps``, a terminated lane frozen)."""
    k = layout.n_components
    masks, lv_idx, lv_sub = _level_tables(k)
    owner = jnp.asarray(layout.owner)
    grid_u, _, template = grid_starts(layout, nu_hat, whiten, tau, n_starts, grid_tau)
    lane_w, lane_slot, slot_lane = _lane_tables(k, grid_u.shape[1])
    chunk, n_chunks = submodel_lane_chunk(), jnp.zeros(lane_w.shape[0], jnp.int32)
    if chunk is not None:  # chunks only where they hold fewer lane slots than the padded levels (k >= 5)
        chunked = _lane_tables(k, grid_u.shape[1], chunk)
        if sum(chunked[3]) * chunk < lane_w.size:
            lane_w, lane_slot, slot_lane = chunked[:3]
            n_chunks = jnp.asarray(chunked[3], dtype=jnp.int32)
        else:
            chunk = None
    import optimistix as optx  # imported when traced: a one-shot gmwm process that loads its program never needs it

    solver = optx.LevenbergMarquardt(rtol=rtol, atol=rtol)
    # Amplitudes may not fall below 1e-6 of the start's floor (a share of ~1e-16 of the WV): a
    # component the data do not support then stops there, with a zero gradient, instead of
    # walking towards zero one LM step at a time and holding up the whole vmapped batch.
    amp = jnp.asarray(layout.amplitude)
    lower = jnp.full(layout.n_params, -jnp.inf).at[amp].set(template[-1, amp] - jnp.log(1e6))

    def objective(u, mask):
        r = _residual(u, (layout, nu_hat, whiten, tau, mask, lower))
        return jnp.where(jnp.all(jnp.isfinite(r)), r @ r, jnp.inf)

    def solve(u0, mask):
        if lm != "optimistix":
            from .lm import least_squares

            args = (layout, nu_hat, whiten, tau, mask, lower)
            loop = "scan" if lm == "fused_scan" else "while"
            v, done, steps = least_squares(_residual, u0, args, max_steps=max_steps, rtol=rtol, atol=rtol, loop=loop)
            u = layout.clamp(jnp.maximum(v, lower))
            return u, objective(u, mask), done, steps
        sol = optx.least_squares(
            _residual, solver, u0, args=(layout, nu_hat, whiten, tau, mask, lower), max_steps=max_steps, throw=False
        )
        u = layout.clamp(jnp.maximum(sol.value, lower))
        return u, objective(u, mask), sol.result == optx.RESULTS.successful, sol.stats["num_steps"]

    def stationary(u, mask):
        # First-order optimality, affine-invariant: a full Gauss-Newton step (the projection of
        # r on the columns of dr/du) would lower the objective by at most STATIONARY_TOL of it.
        # Optimistix's LM only stops on an accepted small step; at an exact optimum every step is
        # rounding noise and is rejected, so its own status under-reports convergence.
        args = (layout, nu_hat, whiten, tau, mask, lower)
        r = _residual(u, args)
        jac = jax.jacfwd(_residual)(u, args)
        left, sv, _ = jnp.linalg.svd(jac, full_matrices=False)
        keep = sv > sv[0] * 1e-12
        decrement = jnp.sum(jnp.where(keep, left.T @ r, 0.0) ** 2)
        return decrement <= STATIONARY_TOL * (1.0 + r @ r)

    def level(carry, xs):
        u_fin, obj_fin, conv_fin, steps_fin = carry
        idx, subs, l_w, l_slot, s_lane, n_c = xs
        own = grid_u[idx]  # [W, S, p]
        has_sub = subs >= 0
        sub = jnp.maximum(subs, 0)
        keep = masks[sub][..., owner]  # [W, K, p]: parameter belongs to the sub-model
        emb = jnp.where(keep, u_fin[sub], template[idx][:, None, :])
        emb = jnp.where(has_sub[..., None], emb, own[:, :1, :])
        starts = jnp.concatenate([own, emb], axis=1)
        mask = masks[idx].astype(nu_hat.dtype)
        # only the distinct runs (lanes) are solved, then laid out again as [W, slots] (_lane_tables)
        if chunk is None:
            lanes = jax.vmap(solve)(starts[l_w, l_slot], mask[l_w])
        else:  # the level's n_c chunks of real lanes, one vmapped chunk at a time (SUBMODEL_LANE_CHUNK)

            def one_chunk(c, buf):
                c_w, c_slot = (jax.lax.dynamic_slice_in_dim(a, c * chunk, chunk) for a in (l_w, l_slot))
                out = jax.vmap(solve)(starts[c_w, c_slot], mask[c_w])
                return tuple(jax.lax.dynamic_update_slice_in_dim(b, o, c * chunk, 0) for b, o in zip(buf, out, strict=True))

            shapes = jax.eval_shape(jax.vmap(solve), starts[l_w[:chunk], l_slot[:chunk]], mask[l_w[:chunk]])
            buf = tuple(jnp.zeros((l_w.shape[0],) + a.shape[1:], a.dtype) for a in shapes)
            lanes = jax.lax.fori_loop(0, n_c, one_chunk, buf)
        u, obj, conv, steps = (a[s_lane] for a in lanes)
        obj = jnp.where(jnp.isnan(obj), jnp.inf, obj)
        # among the starts that reach the best objective (to 1e-10), prefer one LM declared converged
        tie = obj <= jnp.min(obj, axis=1, keepdims=True) * (1.0 + 1e-10)
        best = jnp.argmin(jnp.where(tie, jnp.where(conv, 0, 1), 2), axis=1)
        pick = lambda a: jnp.take_along_axis(a, best.reshape((-1,) + (1,) * (a.ndim - 1)), axis=1)[:, 0]  # noqa: E731
        carry = (
            u_fin.at[idx].set(pick(u)),
            obj_fin.at[idx].set(pick(obj)),
            conv_fin.at[idx].set(pick(conv) | jax.vmap(stationary)(pick(u), mask)),
            steps_fin.at[idx].set(pick(steps)),
        )
        return carry, None

    n_masks = masks.shape[0]
    init = (
        jnp.zeros((n_masks, layout.n_params)),
        jnp.full(n_masks, jnp.inf),
        jnp.zeros(n_masks, bool),
        jnp.zeros(n_masks, jnp.int32),
    )
    (u, obj, conv, steps), _ = jax.lax.scan(level, init, (lv_idx, lv_sub, lane_w, lane_slot, slot_lane, n_chunks))
    u = jax.vmap(layout.sort_gm_within)(u, masks)  # within each sub-model: u and mask stay one fit
    return _Core(u, obj, conv, steps)


class FitBase(eqx.Module):
    """What every GMWM fit holds, one recording's (:class:`GMWMFit`) or several recordings' jointly
    (:class:`estimator.replicates.JointFit`).

    Attributes:
        model: the fitted :class:`NoiseModel` (discrete parameters, GM terms by increasing
            correlation time; DR reports ``|mu|``, the WV identifying only mu^2).
        freq: the sampling frequency (Hz) of the KF table.
        objective: ``(nu_hat - nu)^T Omega (nu_hat - nu)`` at the optimum.
        p_value: goodness of fit, ``P[Q > objective]`` under the model (see :mod:`estimator.gof`);
            ``effective_dof`` the Satterthwaite dof of its law.
        converged: Levenberg-Marquardt met its tolerance on the best start.
        num_steps: its number of steps.
        at_boundary: per component, whether it was driven to its boundary (a share of the fitted
            WV below ``estimator.core.BOUNDARY_SHARE`` at every scale, or a GM correlation time at its clamp).
        theoretical_wv, component_wv: the fitted WV and each component's, at the fitted scales.
        submodel_objective: the objective of every sub-model (masks in ``submodel_masks``).
        u, submodel_u: the unconstrained parameters of the full model and of every sub-model.
        cov: V, the covariance of nu_hat that the weighting inverts.
        dof: the number of scales less the number of parameters.
    """

    model: NoiseModel
    freq: Float[Array, ""]
    objective: Float[Array, ""]
    p_value: Float[Array, ""]
    effective_dof: Float[Array, ""]
    converged: Bool[Array, ""]
    num_steps: Int[Array, ""]
    at_boundary: Bool[Array, " K"]
    theoretical_wv: Float[Array, " J"]
    component_wv: Float[Array, "K J"]
    submodel_objective: Float[Array, " M"]
    u: Float[Array, " p"]
    submodel_u: Float[Array, "M p"]
    cov: Float[Array, "J J"]
    dof: int = eqx.field(static=True)
    weighting: str = eqx.field(static=True)

    @property
    def kinds(self) -> tuple[str, ...]:
        return self.model.kinds

    @property
    def submodel_masks(self) -> list[tuple[bool, ...]]:
        return subsets(len(self.kinds))

    def kf(self) -> list[dict[str, Array]]:
        """The Kalman-filter table: one mapping per component (``sqrt_q``, ``tau``, ``omega``, ``Q``)."""
        return self.model.to_continuous(self.freq)

    def fit_dict(self, n: int, levels: int, robust: bool, kf: list[dict] | None = None) -> dict:
        """The keys of ``gmwm fit --json`` common to every fit, in their order; ``n`` samples, ``levels``
        scales and ``robust`` are the fitted wavelet variance's (for replicates: their totals)."""
        comps = components_json(self.model, self.kf() if kf is None else kf, self.at_boundary)
        p_value = float(self.p_value)
        return {
            "model": "+".join(self.kinds),
            "freq": float(self.freq),
            "n": n,
            "levels": levels,
            "robust": robust,
            "weighting": self.weighting,
            "objective": float(self.objective),
            "dof": self.dof,
            "p_value": p_value if math.isfinite(p_value) else None,
            "converged": bool(self.converged),
            "num_steps": int(self.num_steps),
            "components": comps,
        }


class GMWMFit(FitBase):
    """A fitted GMWM model of one recording (the attributes of :class:`FitBase`, and ``wv``, the
    empirical wavelet variance that was fitted; the fitted WVs are at ``wv.scales``, ``dof = J - p``)."""

    wv: WaveletVariance

    def to_dict(self, kf: list[dict] | None = None) -> dict:
        """The JSON object of ``gmwm fit --json`` (a single, unbatched fit). ``kf``: the KF table
        (:meth:`kf`) when it was already computed, e.g. inside the compiled program that made the
        fit (``faces.programs.fit_report``), so that a one-shot process runs no eager JAX operation."""
        return self.fit_dict(self.wv.n, self.wv.levels, self.wv.robust, kf)


def finish_fit(core: _Core, whiten, cov, wv: WaveletVariance, layout: Layout, freq, weighting: str) -> GMWMFit:
    """The :class:`GMWMFit` of the full model from :func:`fit_core`'s output: boundary flags
    (:func:`estimator.core.at_boundary`), goodness of fit, fitted WV. Traceable."""
    u = core.u[-1]
    tau = wv.scales
    comp_wv = layout.component_wv(u, tau)
    total = jnp.sum(comp_wv, axis=0)
    edge = at_boundary(layout, u, comp_wv)
    jac = jax.jacfwd(lambda v: jnp.sum(layout.component_wv(v, tau), axis=0))(u)
    p_value, h = gof_p_value(core.objective[-1], jac, whiten, cov)
    return GMWMFit(
        model=NoiseModel(layout.components(u)),
        wv=wv,
        freq=freq,
        objective=core.objective[-1],
        p_value=p_value,
        effective_dof=h,
        converged=core.converged[-1],
        num_steps=core.num_steps[-1],
        at_boundary=edge,
        theoretical_wv=total,
        component_wv=comp_wv,
        submodel_objective=core.objective,
        u=u,
        submodel_u=core.u,
        cov=cov,
        dof=tau.shape[-1] - layout.n_params,
        weighting=weighting,
    )


def _check_args(model, weighting, levels: int, n_starts: int) -> Layout:
    layout = layout_of(model)
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if layout.n_params > levels:
        raise ValueError(
            f"model {'+'.join(layout.kinds)} has {layout.n_params} parameters but the wavelet variance has only "
            f"{levels} scales: a GMWM fit needs at least as many scales as parameters (use a longer recording, "
            "more levels or a smaller model)"
        )
    if not isinstance(n_starts, int) or n_starts < 1:
        raise ValueError(f"n_starts must be a positive integer, got {n_starts!r}")
    return layout


@eqx.filter_jit
def _fit_wv(wv: WaveletVariance, layout: Layout, freq, weighting, n_starts, max_steps, rtol, lm="optimistix") -> GMWMFit:
    core, whiten, cov = fit_core(wv.nu2, wv.scales, layout, weighting, n_starts, max_steps, rtol, wv.n, wv.eff, lm)
    return finish_fit(core, whiten, cov, wv, layout, freq, weighting)


def _fit_series(
    x, layout, freq, robust, c, delivered, weighting, levels, n_starts, max_steps, rtol, lm="optimistix"
) -> GMWMFit:
    wv = assemble_wv(x, levels, robust, c, delivered, False, jnp.float64)
    return _fit_wv(wv, layout, freq, weighting, n_starts, max_steps, rtol, lm)


_fit_one = eqx.filter_jit(_fit_series)


@eqx.filter_jit
def _fit_batch(
    xs, layout, freq, robust, c, delivered, weighting, levels, n_starts, max_steps, rtol, chunk: int, lm="optimistix"
):
    """``vmap(_fit_series)`` over the rows of ``xs``, in vmapped chunks of ``chunk`` series inside one
    ``lax.map`` (:func:`estimator.core.lane_chunk`: the whole batch on an accelerator)."""

    def one(x):
        return _fit_series(x, layout, freq, robust, c, delivered, weighting, levels, n_starts, max_steps, rtol, lm)

    return map_in_chunks(one, xs, chunk)


def _prepare(model, freq, n, levels, robust, eff, weighting, n_starts):
    """Boundary checks shared by ``fit`` and ``fit_many``: (freq array, layout, J, c, efficiency)."""
    check_freq(freq)
    levels = check_levels(n, levels)
    layout = _check_args(model, weighting, levels, n_starts)
    c, delivered = robust_constants(robust, eff, None)
    return jnp.asarray(freq, dtype=jnp.float64), layout, levels, c, delivered


def fit(
    x_or_wv: ArrayLike | WaveletVariance,
    model: str,
    freq: float,
    *,
    robust: bool = False,
    eff: float = DEFAULT_EFF,
    weighting: str = "diag",
    levels: int | None = None,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    chain=None,
    scales=None,
) -> GMWMFit:
    """Fit ``model`` (e.g. ``"WN+GM+RW"``) to a series sampled at ``freq`` Hz, or to its
    :class:`WaveletVariance`.

    Args:
        chain: a declared linear signal chain (a ``sim.chain.Chain``, a chain block of an IMU spec or
            truth.json, or an ``estimator.chain.ChainOperator``): the model's WV is taken through it
            (:mod:`estimator.chain`); the KF table stays that of the processes themselves.
        scales: ``(jmin, jmax)`` or ``"JMIN:JMAX"``: fit the levels jmin..jmax only.
        robust, eff, levels: how the wavelet variance is computed (see ``wavelet_variance``).
        weighting: ``"diag"`` (Omega = diag(V)^-1) or ``"full"`` (Omega = V^-1).
        n_starts: grid starts per sub-model refined by Levenberg-Marquardt (plus the sub-model fits).
        max_steps, rtol: Levenberg-Marquardt's step limit and tolerance (relative and absolute).
    """
    if chain is not None or scales is not None:
        from .chain import prepare

        check_freq(freq)
        _check_args(model, weighting, 10**6, n_starts)
        wv, layout = prepare(x_or_wv, model, freq, chain, scales, robust=robust, eff=eff, levels=levels)
        return _fit_wv(wv, layout, jnp.asarray(freq, dtype=jnp.float64), weighting, n_starts, max_steps, rtol)
    if isinstance(x_or_wv, WaveletVariance):
        wv = x_or_wv
        f, layout, _, _, _ = _prepare(model, freq, wv.n, wv.levels, False, eff, weighting, n_starts)
        return _fit_wv(wv, layout, f, weighting, n_starts, max_steps, rtol)
    x = check_series(x_or_wv)
    f, layout, levels, c, delivered = _prepare(model, freq, x.shape[0], levels, robust, eff, weighting, n_starts)
    return _fit_one(x, layout, f, robust, c, delivered, weighting, levels, n_starts, max_steps, rtol)


def fit_many(
    xs: ArrayLike,
    model: str,
    freq: float,
    *,
    robust: bool = False,
    eff: float = DEFAULT_EFF,
    weighting: str = "diag",
    levels: int | None = None,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    lm: str = "optimistix",
) -> GMWMFit:
    """:func:`fit` for a batch of series of one length, shape (B, N), as one compiled, vmapped
    computation (on the CPU, vmapped chunks of :data:`estimator.core.CPU_LANE_CHUNK` series in a
    ``lax.map``: a whole-batch vmap waits at every Levenberg-Marquardt step for the batch's slowest
    lane); every field of the result has a leading batch dimension. ``lm="fused"`` runs the
    Levenberg-Marquardt steps of :mod:`estimator.lm` (the same optimum to the same tolerance; on a
    GPU each step is a few fused kernels for the whole batch instead of dozens)."""
    xs = jnp.asarray(xs)
    if xs.ndim != 2:
        raise ValueError(f"fit_many expects a (batch, N) array of series, got shape {tuple(xs.shape)}")
    if not bool(jnp.all(jnp.isfinite(xs))):
        raise ValueError("the batch of series has non-finite values")
    if lm not in LM_SOLVERS:
        raise ValueError(f"lm must be one of {LM_SOLVERS}, got {lm!r}")
    f, layout, levels, c, delivered = _prepare(model, freq, xs.shape[1], levels, robust, eff, weighting, n_starts)
    return _fit_batch(
        xs.astype(jnp.float64),
        layout,
        f,
        robust,
        c,
        delivered,
        weighting,
        levels,
        n_starts,
        max_steps,
        rtol,
        lane_chunk(xs.shape[0]),
        lm,
    )
