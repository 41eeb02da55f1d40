"""Model selection by the Wavelet Information Criterion (WIC).

For a candidate model M fitted by GMWM with the weighting Omega, the WIC estimates the expected
objective on an independent copy nu~ of the wavelet variance (the prediction error):

    WIC(M) = Q(M) + optimism(M),   optimism = E[|nu~ - nu(theta_hat)|^2_Omega - |nu_hat - nu(theta_hat)|^2_Omega]
                                            = 2 tr(Omega Cov(nu(theta_hat), nu_hat)),

(the covariance-penalty form of the optimism, Efron 2004; its GMWM form is the criterion of the
GMWM model-selection literature, e.g. Guerrier, Molinari et al.). Two estimates of the covariance:

* asymptotic: ``Cov(nu(theta_hat), nu_hat) = G (d theta_hat / d nu_hat) V``, with ``G = dnu/dtheta``
  and, by the implicit-function theorem on the first-order condition of the objective,
  ``d theta_hat / d nu_hat = -(d^2Q/dtheta^2)^+ d^2Q/(dtheta dnu_hat)`` (exact Hessians by
  autodiff, the second-order term of the residual included). With the efficient weighting
  ``Omega = V^-1`` and a well-specified model the optimism is ``2 p`` (an AIC);
* bootstrap: B series simulated from the fit of the largest candidate (the union of all
  candidates), every candidate refitted on each, and ``Cov`` the sample covariance of
  ``nu(theta*_b)`` and ``nu*_b`` over the B replications.

All candidates are sub-models of their union, and the GMWM fit of the union fits every one of its
sub-models (in order of size, each started also from the fits one term smaller), so one call of
the estimator's core fits the whole candidate set as a batch, under one common weighting (the
criteria are then comparable). A candidate with k GM terms is the best of the union's sub-models
with those kinds (e.g. WN+GM from GM_1, GM_2 or GM_3 of the union).

Two rules keep the criterion honest:

* a parameter the fit cannot determine (a component at its boundary, where the Hessian loses
  rank) is charged a full 2, as if it were free: the optimism is ``2 tr(...) + 2 (p - rank)``;
* a candidate dominated by another (more parameters and a strictly larger objective) never ranks
  above it: taking the candidates by increasing p,
  ``WIC(M) = max(Q(M) + optimism(M), max{WIC(M') : p(M') < p(M), Q(M') < Q(M)})``, the smallest
  increase of the criterion that enforces it (ties go to fewer parameters). A blunter envelope,
  the optimism made non-decreasing in p over the whole set, let a grossly misfitting model's
  noisy bootstrap optimism raise every larger model's penalty and erase their differences.

The ranking is by WIC, ties broken by fewer parameters, then by the model string: deterministic.

The WIC is an AIC: it prices each effective parameter at 2 and adds spurious terms at every length.
``criterion="hq"`` (the default) or ``"bic"`` price it at ``2 log log N`` or ``log N``, consistent
criteria (:mod:`estimator.criteria`; which one finds the true model most often is measured by
``python -m validation.study_selection``, ``results/selection.md``). The ``wic`` field then holds
that criterion's value.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from functools import partial

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, PRNGKeyArray

from sim.imu_models import PROCESSES, Link, NoiseModel, check_freq, parse_model

from .core import BOUNDARY_SHARE, at_boundary, masked_wv, scales
from .criteria import BOOTSTRAP_OPTIMISM, DEFAULT_CRITERION, criterion_values, rw_in_disguise
from .criteria import CRITERIA as CRITERIA
from .gmwm import WEIGHTINGS, fit_core
from .gof import gof_p_value
from .inference import (
    asymptotic_links,
    link_names,
    model_covariances,
    refit_wv,
    simulate_wv,
)
from .layout import Layout, layout_of
from .robust import DEFAULT_EFF
from .starts import subsets
from .wavelet_variance import WaveletVariance, check_levels, check_series, robust_constants, tuning_of, wavelet_variance

MAX_GM = 3
HESSIAN_RCOND = 1e-10
"""Eigenvalues of the objective's Hessian below this fraction of the largest are dropped (the
directions of absent or boundary components)."""


MIN_GM_TAU_SAMPLES = 2.0
"""A GM whose fitted correlation time is below this many sampling intervals is white noise in disguise
(its spectrum is flat up to 1 / (2 pi tau), above the Nyquist frequency): a candidate holding one is
not eligible ahead of any candidate without (issue 15: the ADIS16405's 5 ms GMs stood for WN)."""


SELECT_LM = "fused"
"""The Levenberg-Marquardt of the union's sub-model fits (:data:`estimator.gmwm.LM_SOLVERS`) where the union
has at least :data:`SELECT_LM_MIN_COMPONENTS` components (issue 18: ``select``'s 63 default candidates, a
7-component union of 127 sub-models and ~1,900 LM lanes, spent most of its time in optimistix's
per-step kernels; the fused LM takes the same steps in a few fused operations, 5-8x faster there on the
CPU). A sub-model that converges has the same optimum to ~1e-12 relative; one that neither LM converges on
within ``max_steps`` (a slow walk, e.g. of a GM towards a clamp) stops at another point of its walk."""
SELECT_LM_MIN_COMPONENTS = 5
"""Smaller unions (e.g. ``QN+WN+RW``: 7 sub-models, a second's work) keep optimistix, the LM of
``gmwm fit``: their fits, and so their figures, are bit for bit those of before."""


def select_lm(layout: Layout) -> str:
    """The Levenberg-Marquardt implementation ``select`` runs on the union ``layout``'s sub-models:
    :data:`SELECT_LM` for a union of at least :data:`SELECT_LM_MIN_COMPONENTS` components, else optimistix."""
    return SELECT_LM if layout.n_components >= SELECT_LM_MIN_COMPONENTS else "optimistix"


def default_candidates(max_gm: int = MAX_GM) -> list[tuple[str, ...]]:
    """Every non-empty model with at most one each of the kinds that may not repeat (WN, QN, RW,
    DR) and up to ``max_gm`` of each kind that may (GM): 63 models for ``max_gm = 3``, in
    canonical order of kinds, sorted by number of parameters then name. The kinds are those of
    the registry (:data:`sim.imu_models.PROCESSES`)."""
    ranges = [
        (range(max_gm + 1) if cls.repeatable else range(2)) if cls.in_default_candidates else range(1)
        for cls in PROCESSES.values()
    ]
    out = []
    for counts in itertools.product(*ranges):
        kinds = tuple(k for k, c in zip(PROCESSES, counts, strict=True) for _ in range(c))
        if kinds:
            out.append(kinds)
    return sorted(out, key=lambda k: (count_params(k), "+".join(k)))


def parse_candidates(specs) -> list[tuple[str, ...]]:
    """Model strings (e.g. ``["WN+RW", "WN+GM+RW"]`` or one comma-separated string) to kinds,
    duplicates (the same terms in another order) removed, order kept."""
    if isinstance(specs, str):
        specs = [s for s in specs.split(",")]
    out: list[tuple[str, ...]] = []
    for s in specs:
        kinds = parse_model(s)
        if kinds not in out:
            out.append(kinds)
    if not out:
        raise ValueError("no candidate models given")
    return out


def count_params(kinds) -> int:
    """p, the number of parameters of the model with these kinds."""
    return sum(PROCESSES[k].n_params for k in kinds)


def union_of(candidates) -> tuple[str, ...]:
    """The smallest model that contains every candidate: each kind as often as its largest count."""
    order = list(PROCESSES)
    kinds = []
    for k in order:
        kinds += [k] * max(c.count(k) for c in candidates)
    return tuple(kinds)


def equivalent_masks(union: tuple[str, ...], candidates) -> tuple[tuple[int, ...], ...]:
    """For each candidate, the indices (in :func:`subsets` order) of the union's sub-models with
    exactly its kinds, padded by repetition to a common width."""
    masks = subsets(len(union))
    rows = []
    for cand in candidates:
        want = sorted(cand)
        rows.append([i for i, m in enumerate(masks) if sorted(k for k, b in zip(union, m, strict=True) if b) == want])
    width = max(len(r) for r in rows)
    return tuple(tuple(r + [r[0]] * (width - len(r))) for r in rows)


def _boundary(layout: Layout, u, tau, mask):
    """Per component of the union: at its boundary within the sub-model ``mask`` (the fit's rule,
    :func:`estimator.core.at_boundary`, on the sub-model's WV); False outside the sub-model."""
    return at_boundary(layout, u, mask[:, None] * layout.component_wv(u, tau)) & (mask > 0)


def _negligible(layout: Layout, u, tau, mask):
    """Per component of the union: in the sub-model ``mask`` and below ``BOUNDARY_SHARE`` of its WV at
    every scale (the share part of :func:`estimator.core.at_boundary`, without the GM clamp rule):
    the components that may be dropped from the sub-model's fit without changing its WV."""
    comp = mask[:, None] * layout.component_wv(u, tau)
    share = jnp.max(comp / jnp.sum(comp, axis=0)[None, :], axis=1)
    return (share < BOUNDARY_SHARE) & (mask > 0)


def objective_sensitivity(layout: Layout, u, mask, nu_hat, tau, whiten):
    """``(d theta_hat / d nu_hat, rank)``: ``-(d^2Q/du^2)^+ d^2Q/(du dnu_hat)`` at the optimum ``u`` of
    ``Q(u, nu_hat) = |W (nu_hat - nu_mask(u))|^2``, the pseudo-inverse on the Hessian's
    eigenvalues above ``HESSIAN_RCOND`` of the largest (implicit-function theorem)."""

    def q(v, nu):
        r = whiten @ (nu - masked_wv(layout, v, tau, mask))
        return r @ r

    hess = jax.hessian(q, argnums=0)(u, nu_hat)
    cross = jax.jacfwd(jax.grad(q, argnums=0), argnums=1)(u, nu_hat)  # p x J
    hess = 0.5 * (hess + hess.T)
    w, vec = jnp.linalg.eigh(hess)
    keep = w > jnp.max(w) * HESSIAN_RCOND
    inv = jnp.where(keep, 1.0 / jnp.where(keep, w, 1.0), 0.0)
    return -(vec * inv[None, :]) @ vec.T @ cross, jnp.sum(keep)


@dataclasses.dataclass(frozen=True)
class Selection:
    """The ranking of a candidate set.

    Attributes:
        candidates: the model strings, in the order given (or of :func:`default_candidates`).
        n_params: p of each candidate.
        objective: its GMWM objective under the common weighting.
        optimism: its estimated optimism (asymptotic or bootstrap, with the rank charge);
            ``penalty = wic - objective``, larger than the optimism only for a dominated candidate.
        p_value: its goodness of fit (Satterthwaite-calibrated chi-square, J - p dof for the
            efficient weighting), under the covariance of nu_hat at the union's fit.
        degenerate: whether one of its components is at its boundary.
        order: candidate indices from best to worst; ``best`` the chosen model.
        components: per candidate, per component ``{"kind", "estimated", "kf", "units", "ci",
            "estimated_ci", "at_boundary"}`` (asymptotic 95% intervals; None at the boundary).
    """

    candidates: list[str]
    n_params: list[int]
    objective: list[float]
    optimism: list[float]
    penalty: list[float]
    wic: list[float]
    p_value: list[float | None]
    degenerate: list[bool]
    order: list[int]
    components: list[list[dict]]
    criterion: str
    union: str
    freq: float
    n: int
    levels: int
    weighting: str
    robust: bool
    b: int | None
    white_in_disguise: list[bool] = dataclasses.field(default_factory=list)
    """Per candidate: it has a GM (not at its boundary) with a correlation time below two sampling
    intervals, white noise in disguise (or an output filter's smoothing of it): such a candidate
    is ranked after every candidate without one, whatever its WIC (see :data:`MIN_GM_TAU_SAMPLES`)."""
    rw_in_disguise: list[bool] = dataclasses.field(default_factory=list)
    """Per candidate: it has a GM (not at its boundary) too slow for the recording to tell from a random
    walk (:func:`estimator.criteria.rw_in_disguise`, ``tau > T / 26``): ranked after every candidate
    with neither kind of disguise."""

    @property
    def best(self) -> str:
        return self.candidates[self.order[0]]

    def to_dict(self) -> dict:
        """The JSON object of ``gmwm select --json``: the ranking, best first."""
        rank = []
        for r, i in enumerate(self.order, start=1):
            rank.append(
                {
                    "rank": r,
                    "model": self.candidates[i],
                    "wic": _num(self.wic[i]),
                    "objective": _num(self.objective[i]),
                    "penalty": _num(self.penalty[i]),
                    "optimism": _num(self.optimism[i]),
                    "n_params": self.n_params[i],
                    "p_value": self.p_value[i],
                    "degenerate": self.degenerate[i],
                    "components": self.components[i],
                }
            )
            if self.white_in_disguise and self.white_in_disguise[i]:  # a key only when there is something to say
                rank[-1]["white_in_disguise"] = True
            if self.rw_in_disguise and self.rw_in_disguise[i]:
                rank[-1]["rw_in_disguise"] = True
        return {
            "best": self.best,
            "criterion": self.criterion,
            "B": self.b,
            "union": self.union,
            "freq": self.freq,
            "n": self.n,
            "levels": self.levels,
            "weighting": self.weighting,
            "robust": self.robust,
            "ranking": rank,
        }


def _kind_counts(layout: Layout, mask) -> Array:
    """How many components of each kind of ``PROCESSES`` the sub-model ``mask`` has."""
    kinds = list(PROCESSES)
    onehot = jnp.asarray([[float(k == kind) for kind in kinds] for k in layout.kinds])  # K x 5
    return mask @ onehot


def pick_fits(layout: Layout, u_all, obj_all, nu_hat, tau, whiten, eq, counts):
    """The fit of every candidate among the union's sub-model fits: the best objective over its
    own sub-models (exactly its kinds) and over the sub-models that, once their boundary
    components are dropped, have exactly its kinds (a component at its boundary contributes under
    1e-6 of the WV at every scale, so dropping it leaves a fit of the smaller model: this finds a
    candidate's optimum also where its own sub-model fit stopped in a worse local minimum). Where
    an own sub-model wins with a component at its boundary, the candidate is degenerate.

    Only a component whose share of the sub-model's WV is below ``BOUNDARY_SHARE`` at every scale
    is dropped: a GM at its ``log(beta dt)`` clamp is at its boundary too, but may still carry
    WV (a 5 ms GM at 100 Hz stands for WN), and dropping it would list a fit the smaller model's
    optimum is not. Every objective returned is ``Q`` recomputed from the returned ``u`` and mask, so
    that the three describe one fit."""
    masks = jnp.asarray(subsets(layout.n_components), dtype=nu_hat.dtype)
    negligible = jax.vmap(lambda u, m: _negligible(layout, u, tau, m))(u_all, masks)
    eff = masks * (~negligible)

    def q(u, m):
        r = whiten @ (nu_hat - masked_wv(layout, u, tau, m))
        return r @ r

    q_eff = jax.vmap(q)(u_all, eff)
    q_own = jax.vmap(q)(u_all, masks)
    obj_all = jnp.where(jnp.isfinite(obj_all) & jnp.isfinite(q_own), q_own, jnp.inf)
    q_eff = jnp.where(jnp.isfinite(q_eff), q_eff, jnp.inf)
    match = jnp.all(jax.vmap(lambda m: _kind_counts(layout, m))(eff)[None, :, :] == counts[:, None, :], axis=-1)
    cand_q = jnp.where(match, q_eff[None, :], jnp.inf)  # C x M
    best = jnp.argmin(cand_q, axis=1)
    own = eq[jnp.arange(eq.shape[0]), jnp.argmin(obj_all[eq], axis=1)]
    found = jnp.min(cand_q, axis=1) < obj_all[own]
    idx = jnp.where(found, best, own)
    mask = jnp.where(found[:, None], eff[idx], masks[idx])
    obj = jnp.where(found, q_eff[idx], obj_all[idx])
    return u_all[idx], obj, mask


@partial(jax.jit, static_argnames=("layout", "eq", "counts", "n", "eff", "level"))
def candidates_core(u_all, obj_all, nu_hat, tau, whiten, freq, layout, eq, counts, n, eff, level):
    u_c, obj_c, mask_c = pick_fits(layout, u_all, obj_all, nu_hat, tau, whiten, jnp.asarray(eq), jnp.asarray(counts))
    full = jnp.ones(layout.n_components)
    # the union's covariance and every candidate's own, all in one pass over the frequencies; the
    # trend term (a J x (N + 1) kernel) only for the candidates with a DR, and the union (last row)
    trend = tuple(
        i
        for i, cnt in enumerate(counts)
        if any(c and PROCESSES[k].linear_trend for k, c in zip(PROCESSES, cnt, strict=True))
    )
    us, masks = jnp.vstack([u_c, u_all[-1:]]), jnp.vstack([mask_c, full[None, :]])
    covs = model_covariances(layout, us, masks, nu_hat, n, eff, trend_rows=trend + (len(counts),))
    cov_union = covs[-1]
    return candidate_criteria(u_c, obj_c, mask_c, covs[:-1], cov_union, nu_hat, tau, whiten, freq, layout, level)


def candidate_criteria(u_c, obj_c, mask_c, own_covs, cov_union, nu_hat, tau, whiten, freq, layout: Layout, level):
    """Per candidate (fits ``u_c``, objectives, masks, own covariances ``own_covs``): its goodness of fit
    under the union's ``cov_union``, the optimism's trace ``2 tr(Omega G (d theta_hat / d nu_hat) V)``,
    the rank charge ``2 (p - rank)``, boundary flags and asymptotic links. Traceable; ``nu_hat``,
    ``tau``, ``whiten`` and the covariances may be a stack of replicates (block-diagonal), as in
    :func:`estimator.replicates_select.select_replicates`."""
    omega = whiten.T @ whiten

    def per_candidate(args):
        u, obj, mask, own_cov = args
        jac = jax.jacfwd(lambda v: masked_wv(layout, v, tau, mask))(u)
        p_value, _ = gof_p_value(obj, jac, whiten, cov_union)
        sens, rank = objective_sensitivity(layout, u, mask, nu_hat, tau, whiten)
        p = jnp.sum(mask[jnp.asarray(layout.owner)])
        trace = 2.0 * jnp.trace(omega @ jac @ sens @ cov_union)
        lk = asymptotic_links(layout, u, mask, tau, whiten, own_cov, freq)
        return p_value, trace, 2.0 * (p - rank), _boundary(layout, u, tau, mask), lk

    p_value, trace, charge, edge, lk = jax.lax.map(per_candidate, (u_c, obj_c, mask_c, own_covs), batch_size=8)
    z = jax.scipy.special.ndtri(0.5 + 0.5 * level)
    return dict(
        u=u_c, objective=obj_c, mask=mask_c, p_value=p_value, trace=trace, charge=charge, at_boundary=edge, links=lk, z=z
    )


@partial(
    jax.jit,
    static_argnames=(
        "layout",
        "eq",
        "counts",
        "weighting",
        "n",
        "levels",
        "robust",
        "eff",
        "b",
        "n_starts",
        "max_steps",
        "rtol",
    ),
)
def _bootstrap_optimism(
    key, u_union, whiten, c, layout, eq, counts, weighting, n, levels, robust, eff, b, n_starts, max_steps, rtol
):
    """``2 tr(Omega Cov*(nu(theta*_M), nu*))`` for every candidate M, from ``b`` series simulated at
    the union's fit and refitted (all sub-models) as one vmapped batch."""
    model = NoiseModel(layout.components(u_union))
    nu_star = simulate_wv(model, jax.random.split(key, b), n, levels, robust, c)
    tau = scales(levels)
    core, _, _ = refit_wv(nu_star, tau, layout, weighting, n, eff, n_starts, max_steps, rtol)
    eq, counts = jnp.asarray(eq), jnp.asarray(counts)

    def fitted(u_all, obj_all, nu):
        u, _, mask = pick_fits(layout, u_all, obj_all, nu, tau, whiten, eq, counts)
        return jax.vmap(lambda uu, m: masked_wv(layout, uu, tau, m))(u, mask)  # C x J

    nu_fit = jax.vmap(fitted)(core.u, core.objective, nu_star)  # b x C x J
    d_fit = nu_fit - jnp.mean(nu_fit, axis=0)
    d_emp = nu_star - jnp.mean(nu_star, axis=0)
    cov = jnp.einsum("bci,bj->cij", d_fit, d_emp) / (b - 1)  # Cov(nu(theta*)_i, nu*_j)
    omega = whiten.T @ whiten
    return 2.0 * jnp.einsum("ji,cij->c", omega, cov)


def select(
    x_or_wv: ArrayLike | WaveletVariance,
    freq: float,
    candidates=None,
    *,
    criterion: str = DEFAULT_CRITERION,
    b: int = 100,
    key: PRNGKeyArray | int = 0,
    max_gm: int = MAX_GM,
    robust: bool = False,
    eff: float = DEFAULT_EFF,
    weighting: str = "diag",
    levels: int | None = None,
    level: float = 0.95,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    chain=None,
    scales=None,
    progress=None,
    lm: str | None = None,
) -> Selection:
    """Rank ``candidates`` (model strings; default every subset of {WN, QN, RW, DR, up to
    ``max_gm`` GM}) fitted to a series (or its wavelet variance) by ``criterion`` (one of
    :data:`estimator.criteria.CRITERIA`: ``"hq"``, the default, and ``"bic"`` are consistent;
    ``"asymptotic"`` is the WIC); see the module docstring. ``criterion="bootstrap"`` is the WIC with
    the optimism from ``b`` parametric-bootstrap replications of the union (seeded by ``key``: the
    result is reproducible).

    ``chain`` (as in :func:`estimator.fit`: a ``sim.chain.Chain``, a chain block of an IMU spec or
    truth.json, or a ``ChainOperator``) takes every candidate's theoretical WV, weighting and
    intervals through the declared signal chain (:mod:`estimator.chain`), and ``scales``
    (``"JMIN:JMAX"`` or a pair) ranks on the levels JMIN..JMAX only. A GM faster than two sampling
    intervals is still white noise in disguise and ranked after every other candidate. The
    bootstrap criterion is not available with either (its replications are drawn without the chain).
    ``lm``: the Levenberg-Marquardt of the union's sub-model fits (:data:`estimator.gmwm.LM_SOLVERS`;
    default :func:`select_lm`). ``progress`` (a callable taking a line, e.g. a :class:`faces.progress.Stages` bar's ``step``)
    hears each of the three stages: the union's fit, the candidates' criteria, and (bootstrap only) the replications."""
    check_freq(freq)
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if not isinstance(max_gm, int) or not 0 <= max_gm <= 6:
        raise ValueError(f"max_gm must be an integer in 0..6, got {max_gm!r}")
    cands = default_candidates(max_gm) if candidates is None else parse_candidates(candidates)
    if isinstance(x_or_wv, WaveletVariance):
        wv = x_or_wv
        c = tuning_of(wv)
    else:
        x = check_series(x_or_wv)
        levels = check_levels(x.shape[0], levels)
        c, _ = robust_constants(robust, eff, None)
        wv = wavelet_variance(x, robust=robust, eff=eff, levels=levels)
    union = union_of(cands)
    layout = layout_of(union)
    if chain is not None or scales is not None:
        if criterion == "bootstrap":
            raise ValueError(
                "criterion 'bootstrap' is not available with a chain or a scale range (its replications are "
                "simulated without the chain): use criterion 'asymptotic'"
            )
        from .chain import chain_layout, parse_scales, slice_wv

        jmin, jmax = (1, wv.levels) if scales is None else parse_scales(scales, wv.levels)
        wv = slice_wv(wv, jmin, jmax)
        layout = chain_layout(union, float(freq), chain, jmin)
    if layout.n_params > wv.levels:
        raise ValueError(
            f"the union of the candidates, {'+'.join(union)}, has {layout.n_params} parameters but the wavelet "
            f"variance has only {wv.levels} scales: give fewer candidates (or fewer GM terms) or a longer recording"
        )
    if criterion in BOOTSTRAP_OPTIMISM and (not isinstance(b, int) or b < 2):
        raise ValueError(f"the number of bootstrap replications B must be an integer >= 2, got {b!r}")
    eq = equivalent_masks(union, cands)
    f = jnp.asarray(freq, dtype=jnp.float64)
    counts = tuple(tuple(float(cand.count(k)) for k in PROCESSES) for cand in cands)
    say = progress if progress is not None else (lambda line: None)
    say(f"fitting the union {'+'.join(union)} ({2**layout.n_components - 1} sub-models), N = {wv.n}")
    # the union's fit (all its sub-models) is the estimator's own compiled core, shared with gmwm fit
    lm = select_lm(layout) if lm is None else lm
    core, whiten, _ = fit_core(wv.nu2, wv.scales, layout, weighting, n_starts, max_steps, rtol, wv.n, wv.eff, lm)
    say(f"criteria of {len(cands)} candidates")
    out = candidates_core(core.u, core.objective, wv.nu2, wv.scales, whiten, f, layout, eq, counts, wv.n, wv.eff, level)
    trace = out["trace"]
    if criterion in BOOTSTRAP_OPTIMISM:
        if isinstance(key, int):
            key = jax.random.key(key)
        say(f"bootstrap optimism, {b} replications")
        trace = _bootstrap_optimism(
            key,
            core.u[-1],
            whiten,
            c,
            layout,
            eq,
            counts,
            weighting,
            wv.n,
            wv.levels,
            wv.robust,
            wv.eff,
            b,
            n_starts,
            max_steps,
            rtol,
        )
    optimism = trace + out["charge"]
    boot = b if criterion in BOOTSTRAP_OPTIMISM else None
    return _rank(cands, out, optimism, criterion, union, float(freq), wv, weighting, boot)


def dominance_wic(p, objective, optimism) -> list[float]:
    """``WIC(M) = max(Q(M) + optimism(M), max{WIC(M') : p(M') < p(M), Q(M') < Q(M)})``, the candidates
    taken by increasing p: no candidate with more parameters and a strictly larger objective than
    another gets a smaller WIC (with ties ranked by fewer parameters it never ranks above it)."""
    wic = [q + o for q, o in zip(objective, optimism, strict=True)]
    for i in sorted(range(len(p)), key=lambda k: p[k]):
        dominating = [wic[j] for j in range(len(p)) if p[j] < p[i] and objective[j] < objective[i]]
        if dominating:
            wic[i] = max(wic[i], max(dominating))
    return wic


def rank_candidates(cands, out, optimism, criterion, union, freq, wv, weighting, b) -> Selection:
    """The :class:`Selection` of ``cands`` from their criteria's terms ``out`` (:func:`candidate_criteria`
    plus the fits) and ``optimism``; ``wv`` gives ``n``, ``levels`` and ``robust`` (for replicates: the
    total sample count and the stacked scale count)."""
    return _rank(cands, out, optimism, criterion, union, freq, wv, weighting, b)


def _rank(cands, out, optimism, criterion, union, freq, wv, weighting, b) -> Selection:
    names = ["+".join(c) for c in cands]
    p = [count_params(c) for c in cands]
    opt = [float(v) for v in optimism]
    obj = [float(v) for v in out["objective"]]
    wic = criterion_values(criterion, p, obj, opt, wv.n)  # the WIC (Q + optimism) for asymptotic / bootstrap
    pen = [w - o for w, o in zip(wic, obj, strict=True)]
    order = sorted(range(len(cands)), key=lambda i: (wic[i], p[i], names[i]))  # re-sorted below
    pv = [float(v) if math.isfinite(float(v)) else None for v in out["p_value"]]
    layout = layout_of(union)
    est_names, kf_names = link_names(layout)
    l_est, se_est, l_kf, se_kf = (jnp.asarray(a) for a in out["links"])
    z = float(out["z"])
    comps_all = []
    degenerate = []
    for ci in range(len(cands)):
        mask = [bool(m) for m in out["mask"][ci].tolist()]
        u = out["u"][ci]
        model_comps = layout.components(u)
        edge = [bool(e) for e in out["at_boundary"][ci].tolist()]
        degenerate.append(any(e for e, m in zip(edge, mask, strict=True) if m))
        comps = []
        for k, comp in enumerate(model_comps):
            if not mask[k]:
                continue
            entry = {
                "kind": comp.kind,
                "estimated": {},
                "kf": {},
                "units": dict(comp.kf_units),
                "at_boundary": edge[k],
                "ci": {},
                "estimated_ci": {},
            }
            for j, (owner, name) in enumerate(est_names):
                if owner == k:
                    entry["estimated"][name] = float(getattr(comp, name))
                    link = comp.param_link(name)
                    entry["estimated_ci"][name] = _interval(l_est[ci, j], se_est[ci, j], z, edge[k], link)
            for j, (owner, name) in enumerate(kf_names):
                if owner == k:
                    link = comp.kf_link(name)
                    entry["kf"][name] = float(link.inverse(l_kf[ci, j]))
                    entry["ci"][name] = _interval(l_kf[ci, j], se_kf[ci, j], z, edge[k], link)
            comps.append(entry)
        comps_all.append(comps)
    # A GM faster than two sampling intervals only fits the first (filtered) scales: never preferred
    disguised = [
        any(c["kind"] == "GM" and not c["at_boundary"] and c["kf"]["tau"] < MIN_GM_TAU_SAMPLES / freq for c in comps)
        for comps in comps_all
    ]
    # A GM slower than the recording resolves is a random walk in disguise: after every candidate with neither
    rw = [
        any(c["kind"] == "GM" and not c["at_boundary"] and rw_in_disguise(c["kf"]["tau"], wv.n, freq) for c in comps)
        for comps in comps_all
    ]
    order = sorted(order, key=lambda i: (disguised[i], rw[i]))  # stable: the WIC order within each group
    return Selection(
        candidates=names,
        n_params=p,
        objective=obj,
        optimism=opt,
        penalty=pen,
        wic=wic,
        p_value=pv,
        degenerate=degenerate,
        order=order,
        components=comps_all,
        criterion=criterion,
        union="+".join(union),
        freq=freq,
        n=wv.n,
        levels=wv.levels,
        weighting=weighting,
        robust=wv.robust,
        b=b,
        white_in_disguise=disguised,
        rw_in_disguise=rw,
    )


def _num(v: float) -> float | None:
    """JSON has no inf or NaN: a non-finite figure (a failed fit) is written as null."""
    return v if math.isfinite(v) else None


def _interval(lk, se, z, edge, link: Link):
    """``l -/+ z se`` mapped back by the parameter's link (bounds swapped where it decreases, as
    phi = exp(-exp(l)), which stays in (0, 1) whatever the se); an upper bound beyond float64 (an se
    so large that it overflows) is null: the interval is unbounded above."""
    lk, se = float(lk), float(se)
    if edge or not (math.isfinite(lk) and math.isfinite(se)):
        return None
    lo, hi = link.inverse_float(lk - z * se), link.inverse_float(lk + z * se)
    return [hi, lo] if link.decreasing else [lo, hi]
