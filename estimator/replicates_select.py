"""Model selection on replicates: rank candidate models fitted jointly to several recordings of one
sensor, then test the chosen model's agreement across the runs.

The candidates are ranked exactly as :func:`estimator.selection.select` ranks them on one
recording, with the stack of the runs' wavelet variances in place of one:

* the union of the candidates is fitted jointly by :func:`estimator.replicates.fit_replicates_nu`
  (the joint pilot's block-diagonal weighting ``W = diag(W_1, ..., W_R)``, every sub-model of the
  union fitted in the same batch), so every candidate is a sub-model of one joint fit under one
  common weighting and the criteria are comparable;
* each candidate's criterion is ``Q(M) + c(N) o(M) / 2`` (:mod:`estimator.criteria`), with the
  optimism ``o(M) = 2 tr(Omega G (d theta_hat / d nu_hat) V) + 2 (p - rank)`` on the stack and
  ``V = diag(V_1, ..., V_R)`` the runs' model covariances at the union's joint fit (the runs are
  independent); ``N = sum_r N_r``, the total sample count, prices a parameter (the information on it
  grows with the total length);
* the dominance and white-in-disguise rules and the tie-breaks are the single selection's
  (:func:`estimator.selection.rank_candidates`).

The chosen model is then fitted jointly on its own (:func:`estimator.replicates.fit_replicates`,
exactly ``gmwm fit FILES --model BEST``), and its agreement test (Bonferroni over the runs' p_r) is
reported with the ranking: a run that departs from the others is flagged, whichever model wins.

The bootstrap criterion is not offered here (its replications would need joint refits of every
candidate); ``"asymptotic"``, ``"hq"`` and ``"bic"`` are.
"""

from __future__ import annotations

import dataclasses
import types
from functools import partial

import jax
import jax.numpy as jnp

from sim.imu_models import PROCESSES, check_freq

from .criteria import DEFAULT_CRITERION
from .gmwm import WEIGHTINGS
from .inference import model_covariances
from .layout import Layout, layout_of
from .replicates import JointFit, fit_replicates, fit_replicates_nu, replicate_wvs
from .robust import DEFAULT_EFF
from .selection import (
    MAX_GM,
    Selection,
    candidate_criteria,
    default_candidates,
    equivalent_masks,
    parse_candidates,
    pick_fits,
    rank_candidates,
    union_of,
)
from .wavelet_variance import WaveletVariance

REPLICATE_CRITERIA = ("asymptotic", "hq", "bic")
"""The criteria :func:`select_replicates` offers (the bootstrap one is not: see the module docstring)."""


@dataclasses.dataclass(frozen=True)
class ReplicateSelection:
    """The ranking of a candidate set on replicates (:func:`select_replicates`).

    Attributes:
        selection: the :class:`estimator.selection.Selection` (``n`` = total samples, ``levels`` =
            the stacked scale count).
        fit: the chosen model's joint :class:`estimator.replicates.JointFit`, with its agreement test.
    """

    selection: Selection
    fit: JointFit

    @property
    def best(self) -> str:
        return self.selection.best

    def to_dict(self, names: list[str] | None = None) -> dict:
        """The JSON object of ``gmwm select FILE1 FILE2 ... --json``: the single selection's keys, plus
        the chosen model's ``"joint_p_value"``, ``"agreement"`` and ``"replicates"`` (the keys of
        ``gmwm fit FILE1 FILE2 ... --json``)."""
        fit = self.fit.to_dict(names)
        return self.selection.to_dict() | {
            "joint_p_value": fit["joint_p_value"],
            "agreement": fit["agreement"] | {"model": fit["model"], "fit_p_value": fit["p_value"]},
            "replicates": fit["replicates"],
        }


def _taus(sizes) -> list:
    return [2.0 ** jnp.arange(1, j + 1) for j in sizes]


@partial(jax.jit, static_argnames=("layout", "eq", "counts", "ns", "eff", "level"))
def stacked_candidates_core(u_all, obj_all, nus, whiten, freq, layout: Layout, eq, counts, ns, eff, level):
    """:func:`estimator.selection.candidates_core` on a stack of runs: the candidates' fits among the
    union's joint sub-model fits, and their criteria's terms with the block-diagonal covariances
    (each run's :func:`estimator.inference.model_covariances` for its own ``N_r``)."""
    nu_hat = jnp.concatenate(nus)
    tau = jnp.concatenate(_taus(tuple(nu.shape[0] for nu in nus)))
    u_c, obj_c, mask_c = pick_fits(layout, u_all, obj_all, nu_hat, tau, whiten, jnp.asarray(eq), jnp.asarray(counts))
    us = jnp.vstack([u_c, u_all[-1:]])
    masks = jnp.vstack([mask_c, jnp.ones((1, layout.n_components))])
    blocks = [model_covariances(layout, us, masks, nu, n, eff) for nu, n in zip(nus, ns, strict=True)]
    covs = jax.vmap(lambda *b: jax.scipy.linalg.block_diag(*b))(*blocks)  # (C + 1) x L x L
    return candidate_criteria(u_c, obj_c, mask_c, covs[:-1], covs[-1], nu_hat, tau, whiten, freq, layout, level)


def select_replicates(
    xs,
    freq: float,
    candidates=None,
    *,
    criterion: str = DEFAULT_CRITERION,
    max_gm: int = MAX_GM,
    robust: bool = False,
    eff: float = DEFAULT_EFF,
    weighting: str = "diag",
    levels: int | None = None,
    level: float = 0.95,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    names: list[str] | None = None,
    progress=None,
) -> ReplicateSelection:
    """Rank ``candidates`` (model strings; default :func:`estimator.selection.default_candidates`)
    fitted jointly to the recordings ``xs`` (series, possibly of different lengths, or their
    :class:`WaveletVariance` s) sampled at ``freq`` Hz, by ``criterion`` (one of
    :data:`REPLICATE_CRITERIA`), and fit the chosen model jointly with its agreement test (module
    docstring). ``names`` name the recordings in errors and in the result (e.g. file names);
    ``progress`` hears each stage."""
    check_freq(freq)
    if criterion not in REPLICATE_CRITERIA:
        raise ValueError(
            f"criterion on replicates must be one of {REPLICATE_CRITERIA}, got {criterion!r} (the bootstrap "
            "criterion would refit every candidate jointly on each replication)"
        )
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if not isinstance(max_gm, int) or not 0 <= max_gm <= 6:
        raise ValueError(f"max_gm must be an integer in 0..6, got {max_gm!r}")
    cands = default_candidates(max_gm) if candidates is None else parse_candidates(candidates)
    if isinstance(xs, (list, tuple)) and xs and all(isinstance(w, WaveletVariance) for w in xs):
        wvs = list(xs)
    else:
        wvs = replicate_wvs(xs, robust=robust, eff=eff, levels=levels, names=names)
    if len({(w.robust, w.eff) for w in wvs}) != 1:
        raise ValueError("the replicates' wavelet variances must all be classic, or all robust with one eff")
    union = union_of(cands)
    layout = layout_of(union)
    sizes, ns = tuple(w.levels for w in wvs), tuple(w.n for w in wvs)
    if layout.n_params > sum(sizes):
        raise ValueError(
            f"the union of the candidates, {'+'.join(union)}, has {layout.n_params} parameters but the replicates "
            f"have only {sum(sizes)} scales together: give fewer candidates (or fewer GM terms) or longer recordings"
        )
    say = progress if progress is not None else (lambda line: None)
    f = jnp.asarray(freq, dtype=jnp.float64)
    nus = tuple(w.nu2 for w in wvs)
    say(f"joint fit of the union {'+'.join(union)} ({2**layout.n_components - 1} sub-models), {len(wvs)} runs")
    union_fit = fit_replicates_nu(nus, f, layout, ns, wvs[0].robust, wvs[0].eff, weighting, n_starts, max_steps, rtol)
    say(f"criteria of {len(cands)} candidates")
    eq = equivalent_masks(union, cands)
    counts = tuple(tuple(float(cand.count(k)) for k in PROCESSES) for cand in cands)
    out = stacked_candidates_core(
        union_fit.submodel_u,
        union_fit.submodel_objective,
        nus,
        union_fit.whiten,
        f,
        layout,
        eq,
        counts,
        ns,
        wvs[0].eff,
        level,
    )
    optimism = out["trace"] + out["charge"]
    total = types.SimpleNamespace(n=sum(ns), levels=sum(sizes), robust=wvs[0].robust)
    sel = rank_candidates(cands, out, optimism, criterion, union, float(freq), total, weighting, None)
    say(f"joint fit of the chosen {sel.best} and its agreement test")
    fit = fit_replicates(wvs, sel.best, freq, weighting=weighting, n_starts=n_starts, max_steps=max_steps, rtol=rtol)
    return ReplicateSelection(selection=sel, fit=fit)
