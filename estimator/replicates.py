"""One noise model from several recordings of one sensor, and a test that the recordings agree.

Joint fit. ``R`` independent recordings ``x_1..x_R`` of lengths ``N_r`` each give an empirical
Haar wavelet variance ``nu_hat_r`` at their own scales ``tau_{r,j} = 2^j``, ``j = 1..J_r`` (a longer
run reaches larger scales). One parameter vector ``theta`` is fitted to all of them by GMWM on
the stacked vector ``nu_hat = (nu_hat_1, ..., nu_hat_R)``:

    theta_hat = argmin sum_r (nu_hat_r - nu_r(theta))^T Omega_r (nu_hat_r - nu_r(theta)),

``nu_r(theta)`` the model's WV at run r's scales and ``Omega_r = V_r^-1`` (or its diagonal) the
inverse of run r's own covariance: the runs are independent, so the covariance of the stack is
block-diagonal, ``V = diag(V_1, ..., V_R)``, and so are the weighting and its whitening ``W``.
``V_r`` is the model covariance of ``nu_hat_r`` for ``N_r`` samples
(:func:`estimator.covariance.model_wv_covariance`) at one *joint* pilot: the best grid point of
the full model on the stack under the chi-square variances ``2 nu_hat^2 / eta`` (the two-step GMM
estimator of a single fit, :func:`estimator.gmwm.pilot_covariance`, with the runs pooled so that
a short run's weights come from all the data). The starts (grid over the GM correlation times on
the longest run's scales, exact NNLS amplitudes, every sub-model nested), the Levenberg-Marquardt
solver and the goodness of fit (:func:`estimator.gof.gof_p_value`, Satterthwaite on
``sum J_r - p`` nominal degrees of freedom) are the single fit's, on the stack.

Agreement. Linearised at the optimum the whitened residual is ``r = (I - H) W e``, ``e ~ N(0, V)``,
``H`` the projector on the columns of ``W G`` (:mod:`estimator.gof`), so ``Cov(r) = B =
(I - H) W V W^T (I - H)``. Run r's share of the objective, ``Q_r = |r_(r)|^2`` (its block; ``W`` is
block-diagonal, so ``Q_r = d_r^T Omega_r d_r`` with ``d_r = nu_hat_r - nu_r(theta_hat)``), has

    E[Q_r] = tr(B_rr),     Var[Q_r] = 2 |B_rr|_F^2,

and is referred to Satterthwaite's ``g_r chi-square(h_r)``: a run whose WV departs from the
pooled model more than noise explains gets a small ``p_r``. The joint test is Bonferroni's over
the runs, ``p = min(1, R min_r p_r)``: it holds its level whenever the per-run laws do, and keeps
the power of the one run that departs. ``V`` here is ``V(theta_hat)``, each run's model covariance at
the joint fit (:func:`agreement_covariance`), not the weighting's pilot V: measured at N = 2^18 the
test then holds its size (5.4% at 5%, see ``ETA_MIN``), where the pilot's V gave 13%.
:func:`joint_bootstrap` calibrates the same statistics by simulation instead.
(The sum ``Q_S = sum_r Q_r``, with the same law from the
whole of ``B``, the runs being correlated through the common fit, is reported too.) All use the scales with
``eta_j >= ETA_MIN`` only; the goodness of fit ``p_value`` uses all, as a single fit's.
:func:`joint_bootstrap` calibrates ``Q_S`` and the ``Q_r`` by simulation instead. Per scale, ``d = K e`` with
``K = I - G (W G)^+ W``, and ``z_{r,j} = d_{r,j} / sd(d_{r,j})`` (``Cov(d) = K V K^T``) names the
scales where a run disagrees (``worst_scales``: the largest ``|z|``).

The statistic cannot tell a run that differs from the others from a model that is wrong for all
runs alike: both raise ``Q``. The per-run p-values and ``z`` separate the two cases (one run out,
or every run out at the same scales).
"""

from __future__ import annotations

from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, PRNGKeyArray

from sim.imu_models import NoiseModel, check_freq

from .core import COV_FLOOR, at_boundary  # the single fit's covariance floor and boundary rule
from .covariance import model_wv_covariance
from .gmwm import WEIGHTINGS, FitBase, solve_submodels, whitening
from .gof import gof_p_value
from .inference import (
    BOOTSTRAP_METHODS,
    Intervals,
    links,
    make_intervals,
    model_covariance,
    pinv_columns,
    simulate_wv,
)
from .layout import Layout, layout_of
from .starts import grid_starts
from .wavelet_variance import WaveletVariance, check_levels, wavelet_variance, wv_from_nu

N_WORST = 3
"""How many scales ``worst_scales`` names per run."""
ETA_MIN = 8.0
"""The agreement statistic uses the scales with ``eta_j = M_j / 2^j >= ETA_MIN`` only (by default all
but the 3 largest of each run, where nu_hat is a chi-square on 1-7 degrees of freedom, far from the
Gaussian of the linearisation). Measured at N = 2^18, R = 3 (WN+RW, 800 agreeing sets, 5% level, the
residuals referred to ``V(theta_hat)``, :func:`agreement_covariance`): Bonferroni's joint test rejected
5.4% (MC SE 0.8%) with ETA_MIN = 8, 7.9% with all scales (ETA_MIN = 1). With the pilot's V instead it
rejected 13% (results/replicates_agreement.md)."""


# ---------------------------------------------------------------------------------------------
# the compiled core: stacked WVs, block-diagonal weighting, the single fit's solver


def _taus(sizes: tuple[int, ...]) -> list[Array]:
    return [2.0 ** jnp.arange(1, j + 1) for j in sizes]


def joint_pilot_covariances(layout: Layout, nus, ns: tuple[int, ...], eff: float) -> list[Array]:
    """Each run's ``V_r``: the model covariance of its WV for ``N_r`` samples at the joint pilot (the
    best grid point of the full model on the stack, chi-square weights ``eta / (2 nu_hat^2)``)."""
    taus = _taus(tuple(nu.shape[0] for nu in nus))
    nu, tau = jnp.concatenate(nus), jnp.concatenate(taus)
    eta = jnp.concatenate([jnp.maximum((n - t + 1.0) / t, 1.0) * eff for n, t in zip(ns, taus, strict=True)])
    grid_tau = max(taus, key=lambda t: t.shape[0])
    grid_u, _, _ = grid_starts(layout, nu, jnp.diag(jnp.sqrt(eta / 2.0) / nu), tau, 1, grid_tau)
    pilot = NoiseModel(layout.components(grid_u[-1, 0]))
    return [
        model_wv_covariance(pilot.difference_spectrum, n, v.shape[0], eff) + jnp.diag(jnp.square(COV_FLOOR * v))
        for n, v in zip(ns, nus, strict=True)
    ]


def _joint_core(nus, layout: Layout, ns, weighting, n_starts, max_steps, rtol, eff):
    """The stacked fit: (core of every sub-model, block-diagonal whitening W, block-diagonal V)."""
    taus = _taus(tuple(nu.shape[0] for nu in nus))
    covs = joint_pilot_covariances(layout, nus, ns, eff)
    whiten = jax.scipy.linalg.block_diag(*[whitening(c, weighting) for c in covs])
    cov = jax.scipy.linalg.block_diag(*covs)
    grid_tau = max(taus, key=lambda t: t.shape[0])
    nu, tau = jnp.concatenate(nus), jnp.concatenate(taus)
    core = solve_submodels(nu, tau, whiten, layout, n_starts, max_steps, rtol, grid_tau)
    return core, whiten, cov


def _satterthwaite(q, b_ss):
    """``(p, h)``: ``P[g chi2(h) > q]`` for ``q = r_S^T r_S`` with ``Cov(r_S) = b_ss``."""
    mean = jnp.trace(b_ss)
    var = 2.0 * jnp.sum(b_ss * b_ss)
    g, h = var / (2.0 * mean), 2.0 * mean * mean / var
    ok = mean > 0.0
    return jnp.where(ok, jax.scipy.special.gammaincc(0.5 * h, 0.5 * q / g), jnp.nan), jnp.where(ok, h, 0.0)


def agreement_scales(ns: tuple[int, ...], sizes: tuple[int, ...]) -> Array:
    """The stacked scales the agreement statistic uses: ``eta_j = (N_r - 2^j + 1) / 2^j >= ETA_MIN``."""
    return jnp.concatenate(
        [
            (n - 2.0 ** jnp.arange(1, j + 1) + 1.0) / 2.0 ** jnp.arange(1, j + 1) >= ETA_MIN
            for n, j in zip(ns, sizes, strict=True)
        ]
    )


def agreement_covariance(layout: Layout, u, wvs) -> Array:
    """The block-diagonal ``V(theta_hat) = diag(V_1(theta_hat), ..., V_R(theta_hat))``: each run's model
    covariance of its WV at the joint fit (:func:`estimator.inference.model_covariance`), the law the
    agreement test refers the residuals to.

    Why not the weighting's ``V`` (the pilot's): the pilot is a grid point fitted under the
    chi-square weights ``eta / (2 nu_hat^2)``, which favour the scales where nu_hat fell low, so its
    RW amplitude is biased low and its variances at the RW-dominated scales were 24% below
    ``V(theta_hat)`` (WN+RW, N = 2^18). The residuals were then divided by too small a variance:
    the test rejected 13% of agreeing sets at 5%. With ``V(theta_hat)`` it holds its size
    (``validation/agreement_calibration.py``, results/replicates_agreement.md). The weighting itself is
    unchanged (a fixed function of the data, as for a single fit)."""
    mask = jnp.ones(layout.n_components)
    return jax.scipy.linalg.block_diag(*[model_covariance(layout, u, mask, wv.nu2, wv.n, wv.eff) for wv in wvs])


def agreement(jac, resid, whiten, cov, sizes: tuple[int, ...], keep):
    """``(Q_r, p_r, h_r)`` per run, ``(Q_S, p, h)`` of their sum, and ``z`` per stacked scale (see
    the module docstring), the statistics on the scales ``keep`` only.

    ``jac`` = dnu/du on the stack, ``resid`` = nu_hat - nu(theta_hat), ``whiten``/``cov`` the
    block-diagonal W and V of the fit. The runs' ``r`` are correlated through the fitted
    parameters (``H`` spans all runs), so the sum's variance includes the off-diagonal blocks."""
    a = whiten @ jac
    a_pinv = pinv_columns(a)
    k = jnp.eye(jac.shape[0]) - jac @ a_pinv @ whiten  # d = K e
    cov_d = k @ cov @ k.T
    z = resid / jnp.sqrt(jnp.maximum(jnp.diagonal(cov_d), 1e-300))
    keep = keep.astype(resid.dtype)
    r = whiten @ resid * keep
    b = whiten @ cov_d @ whiten.T * keep[:, None] * keep[None, :]  # Cov(r_S), (I - H) W V W^T (I - H) on S
    q, p, h = [], [], []
    start = 0
    for size in sizes:
        sl = slice(start, start + size)
        start += size
        qr = jnp.sum(r[sl] ** 2)
        pr, hr = _satterthwaite(qr, b[sl, sl])
        q.append(qr)
        p.append(pr)
        h.append(hr)
    q_s = jnp.sum(r**2)
    p_sum, h_s = _satterthwaite(q_s, b)
    p = jnp.stack(p)
    p_s = jnp.minimum(1.0, len(sizes) * jnp.min(p))  # Bonferroni over the runs (see ETA_MIN)
    return jnp.stack(q), p, jnp.stack(h), q_s, p_s, h_s, z, p_sum


class JointFit(FitBase):
    """One model fitted to several recordings (:func:`fit_replicates`): the attributes of
    :class:`estimator.gmwm.FitBase` on the stacked scales (``run_slices``; ``objective`` the joint
    ``Q = sum_r Q_r``, ``dof = sum_r J_r - p``; ``cov`` the block-diagonal V of the weighting, at the
    pilot), and:

    Attributes:
        wvs: each run's empirical :class:`WaveletVariance` (its own N and scales).
        residual_z: the standardised residuals ``z`` on the stacked scales.
        run_objective, run_p_value, run_effective_dof: ``Q_r``, its p-value and ``h_r`` (on the
            agreement scales, ``eta_j >= ETA_MIN``).
        agreement_p_value: the agreement test's p-value, ``min(1, R min_r p_r)`` (Bonferroni over the
            runs; the joint p-value of ``gmwm fit FILES``).
        agreement_objective, agreement_effective_dof, agreement_sum_p_value: ``Q_S = sum_r Q_r``, its
            h and its Satterthwaite p-value.
        whiten: the block-diagonal W; the agreement test uses :func:`agreement_covariance` (V at the
            joint fit) instead of ``cov``.
    """

    wvs: tuple[WaveletVariance, ...]
    residual_z: Float[Array, " L"]
    run_objective: Float[Array, " R"]
    run_p_value: Float[Array, " R"]
    run_effective_dof: Float[Array, " R"]
    agreement_objective: Float[Array, ""]
    agreement_p_value: Float[Array, ""]
    agreement_effective_dof: Float[Array, ""]
    agreement_sum_p_value: Float[Array, ""]
    whiten: Float[Array, "L L"]

    @property
    def n_runs(self) -> int:
        return len(self.wvs)

    @property
    def run_slices(self) -> list[slice]:
        """Where each run's scales sit in the stacked vectors."""
        out, start = [], 0
        for wv in self.wvs:
            out.append(slice(start, start + wv.levels))
            start += wv.levels
        return out

    def worst_scales(self, run: int, k: int = N_WORST) -> list[dict[str, float]]:
        """The ``k`` scales of run ``run`` with the largest ``|z|``: ``{"tau": seconds, "z": z,
        "nu2": empirical, "nu2_model": joint fit}``, by decreasing ``|z|``."""
        sl = self.run_slices[run]
        z = self.residual_z[sl].tolist()
        wv = self.wvs[run]
        tau = (wv.scales / self.freq).tolist()
        order = sorted(range(len(z)), key=lambda j: -abs(z[j]))[:k]
        return [
            {"tau": tau[j], "z": z[j], "nu2": float(wv.nu2[j]), "nu2_model": float(self.theoretical_wv[sl][j])}
            for j in order
        ]

    def to_dict(self, names: list[str] | None = None) -> dict:
        """The JSON object of ``gmwm fit FILE1 FILE2 ... --json``: the single fit's keys (``n`` is the
        total sample count, ``levels`` the stacked scale count) plus ``"replicates"``."""
        names = names or [f"run {i + 1}" for i in range(self.n_runs)]
        ap = float(self.agreement_p_value)
        reps = []
        for i, (name, wv) in enumerate(zip(names, self.wvs, strict=True)):
            p = float(self.run_p_value[i])
            reps.append(
                {
                    "file": name,
                    "n": wv.n,
                    "levels": wv.levels,
                    "objective": float(self.run_objective[i]),
                    "effective_dof": float(self.run_effective_dof[i]),
                    "p_value": p if p == p else None,
                    "worst_scales": self.worst_scales(i),
                }
            )
        total = self.fit_dict(sum(wv.n for wv in self.wvs), sum(wv.levels for wv in self.wvs), self.wvs[0].robust)
        return total | {
            "joint_p_value": ap if ap == ap else None,
            "agreement": {
                "method": "bonferroni over runs",
                "sum_p_value": float(self.agreement_sum_p_value),
                "objective": float(self.agreement_objective),
                "effective_dof": float(self.agreement_effective_dof),
                "eta_min": ETA_MIN,
                "covariance": "model covariance at the joint fit",
            },
            "replicates": reps,
        }


def _finish(core, whiten, cov, wvs, layout: Layout, freq, weighting: str) -> JointFit:
    u = core.u[-1]
    sizes = tuple(wv.levels for wv in wvs)
    tau = jnp.concatenate(_taus(sizes))
    nu_hat = jnp.concatenate([wv.nu2 for wv in wvs])
    comp_wv = layout.component_wv(u, tau)
    total = jnp.sum(comp_wv, axis=0)
    jac = jax.jacfwd(lambda v: jnp.sum(layout.component_wv(v, tau), axis=0))(u)
    p_value, h = gof_p_value(core.objective[-1], jac, whiten, cov)
    keep = agreement_scales(tuple(wv.n for wv in wvs), sizes)
    cov_fit = agreement_covariance(layout, u, wvs)
    q_r, p_r, h_r, q_s, p_s, h_s, z, p_sum = agreement(jac, nu_hat - total, whiten, cov_fit, sizes, keep)
    return JointFit(
        model=NoiseModel(layout.components(u)),
        wvs=tuple(wvs),
        freq=freq,
        objective=core.objective[-1],
        p_value=p_value,
        effective_dof=h,
        converged=core.converged[-1],
        num_steps=core.num_steps[-1],
        at_boundary=at_boundary(layout, u, comp_wv),  # a single fit's rule (CLAMP_TOL, BOUNDARY_SHARE)
        theoretical_wv=total,
        component_wv=comp_wv,
        residual_z=z,
        run_objective=q_r,
        run_p_value=p_r,
        run_effective_dof=h_r,
        agreement_objective=q_s,
        agreement_p_value=p_s,
        agreement_effective_dof=h_s,
        agreement_sum_p_value=p_sum,
        submodel_objective=core.objective,
        u=u,
        submodel_u=core.u,
        cov=cov,
        whiten=whiten,
        dof=tau.shape[0] - layout.n_params,
        weighting=weighting,
    )


@partial(jax.jit, static_argnames=("layout", "ns", "robust", "eff", "weighting", "n_starts", "max_steps", "rtol"))
def fit_replicates_nu(
    nus,
    freq,
    layout: Layout,
    ns: tuple[int, ...],
    robust: bool,
    eff: float,
    weighting: str,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
) -> JointFit:
    """The joint fit of given wavelet variances ``nus`` (a tuple, run r with ``N_r = ns[r]`` samples
    and its own J_r): traceable and vmappable over a batch of stacks (the Monte Carlo studies)."""
    core, whiten, cov = _joint_core(tuple(nus), layout, ns, weighting, n_starts, max_steps, rtol, eff)
    wvs = [wv_from_nu(nu, n, robust, eff) for nu, n in zip(nus, ns, strict=True)]
    return _finish(core, whiten, cov, wvs, layout, freq, weighting)


# ---------------------------------------------------------------------------------------------
# the public entry points


def _check(model, freq, weighting, n_starts, sizes) -> Layout:
    check_freq(freq)
    layout = layout_of(model)
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if not isinstance(n_starts, int) or n_starts < 1:
        raise ValueError(f"n_starts must be a positive integer, got {n_starts!r}")
    if sizes and layout.n_params > sum(sizes):
        raise ValueError(
            f"model {'+'.join(layout.kinds)} has {layout.n_params} parameters but the replicates have only "
            f"{sum(sizes)} scales together: a GMWM fit needs at least as many scales as parameters"
        )
    return layout


def replicate_wvs(
    xs, *, robust: bool = False, eff: float = 0.6, levels: int | None = None, names: list[str] | None = None
) -> list[WaveletVariance]:
    """Each recording's wavelet variance (its own default J, or ``levels`` for all). Every recording
    is checked before any WV is computed; an error names the recording (``names[i]``, default
    ``replicate i+1``) that is too short for the scales asked or not a finite 1-D series."""
    if isinstance(xs, (str, bytes)) or not hasattr(xs, "__len__") or len(xs) < 1:
        raise ValueError("fit_replicates expects a non-empty list of series (one per recording)")
    names = names or [f"replicate {i + 1}" for i in range(len(xs))]
    if len(names) != len(xs):
        raise ValueError(f"{len(names)} names for {len(xs)} recordings")
    arrays = []
    for name, x in zip(names, xs, strict=True):
        arr = jnp.asarray(x, dtype=jnp.float64)
        if arr.ndim != 1:
            raise ValueError(f"{name}: the series must be one-dimensional, got shape {tuple(arr.shape)}")
        bad = ~jnp.isfinite(arr)
        if bool(jnp.any(bad)):
            k = int(jnp.argmax(bad))
            raise ValueError(f"{name}: the series has a non-finite value {arr[k].item()!r} at index {k}")
        try:
            check_levels(arr.shape[0], levels)
        except ValueError as err:
            raise ValueError(f"{name}: {err}") from None
        arrays.append(arr)
    return [wavelet_variance(x, robust=robust, eff=eff, levels=levels) for x in arrays]


def fit_replicates(
    xs: list[ArrayLike] | list[WaveletVariance],
    model: str,
    freq: float,
    *,
    robust: bool = False,
    eff: float = 0.6,
    weighting: str = "diag",
    levels: int | None = None,
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    names: list[str] | None = None,
) -> JointFit:
    """Fit one ``model`` to several recordings ``xs`` of one sensor, sampled at ``freq`` Hz, of
    possibly different lengths (or to their :class:`WaveletVariance` s, all classic or all robust
    with one efficiency): GMWM on the stacked WVs with a block-diagonal weighting (module docstring).

    Args:
        robust, eff, levels: how each WV is computed (``levels``: J for every run; default each
            run's own ``floor(log2 N_r) - 1``).
        weighting: ``"diag"`` or ``"full"`` (within each run; across runs V is block-diagonal).
        n_starts, max_steps, rtol: as for :func:`estimator.gmwm.fit`.
        names: the recordings' names used in error messages (e.g. file names).
    """
    if isinstance(xs, (list, tuple)) and xs and all(isinstance(w, WaveletVariance) for w in xs):
        wvs = list(xs)
        if len({(w.robust, w.eff) for w in wvs}) != 1:
            raise ValueError("the replicates' wavelet variances must all be classic, or all robust with one eff")
    else:
        _check(model, freq, weighting, n_starts, ())
        wvs = replicate_wvs(xs, robust=robust, eff=eff, levels=levels, names=names)
    sizes = tuple(w.levels for w in wvs)
    layout = _check(model, freq, weighting, n_starts, sizes)
    return fit_replicates_nu(
        tuple(w.nu2 for w in wvs),
        jnp.asarray(freq, dtype=jnp.float64),
        layout,
        tuple(w.n for w in wvs),
        wvs[0].robust,
        wvs[0].eff,
        weighting,
        n_starts,
        max_steps,
        rtol,
    )


# ---------------------------------------------------------------------------------------------
# intervals


@partial(jax.jit, static_argnames=("layout", "ns", "eff", "level"))
def _asymptotic_joint(u, nus, whiten, at_boundary, freq, layout, ns, eff, level):
    mask = jnp.ones(layout.n_components)
    tau = jnp.concatenate(_taus(tuple(nu.shape[0] for nu in nus)))
    cov = jax.scipy.linalg.block_diag(
        *[model_covariance(layout, u, mask, nu, n, eff) for nu, n in zip(nus, ns, strict=True)]
    )
    jac = jax.jacfwd(lambda v: jnp.sum(layout.component_wv(v, tau), axis=0))(u)
    a_pinv = pinv_columns(whiten @ jac)
    var_u = a_pinv @ (whiten @ cov @ whiten.T) @ a_pinv.T
    l_est, l_kf = links(layout, u, freq)
    j_est, j_kf = jax.jacfwd(lambda v: links(layout, v, freq))(u)
    se_est = jnp.sqrt(jnp.maximum(jnp.einsum("ip,pq,iq->i", j_est, var_u, j_est), 0.0))
    se_kf = jnp.sqrt(jnp.maximum(jnp.einsum("ip,pq,iq->i", j_kf, var_u, j_kf), 0.0))
    return make_intervals(layout, l_est, se_est, l_kf, se_kf, ~at_boundary, level, "asymptotic")


def joint_asymptotic_intervals(res: JointFit, level: float = 0.95) -> Intervals:
    """Delta-method intervals of the joint parameters: the GMWM sandwich
    ``A^+ (W V W^T) A^+^T``, ``A = W G`` on the stack, with the block-diagonal
    ``V = diag(V_1(theta_hat), ..., V_R(theta_hat))`` (each run's model covariance at the joint fit,
    :func:`estimator.inference.model_covariance`) and the fit's own block-diagonal W."""
    if not (isinstance(level, float) and 0.0 < level < 1.0):
        raise ValueError(f"the confidence level must be a float in (0, 1), got {level!r}")
    layout = layout_of(res.kinds)
    nus = tuple(w.nu2 for w in res.wvs)
    return _asymptotic_joint(
        res.u, nus, res.whiten, res.at_boundary, res.freq, layout, tuple(w.n for w in res.wvs), res.wvs[0].eff, level
    )


class JointBootstrap(eqx.Module):
    """A parametric bootstrap of a joint fit: ``B`` sets of R recordings (lengths ``N_r``) simulated
    from the pooled model and refitted jointly.

    Attributes:
        intervals: the bootstrap :class:`Intervals` (``"normal"``: ``l_hat -/+ z sd*`` on the links).
        p_value: the bootstrap goodness of fit ``(1 + #{Q*_b >= Q}) / (B + 1)``.
        agreement_p_value: ``(1 + #{Q*_{S,b} >= Q_S}) / (B + 1)``: the agreement test calibrated
            by simulation from the pooled model, not by the Gaussian linearisation.
        run_p_value: per run, ``(1 + #{Q*_{b,r} >= Q_r}) / (B + 1)``.
        objective, run_objective: the refits' joint objectives (B) and per-run shares (B x R).
        est_links, kf_links, converged: the refits' link vectors and convergence.
    """

    intervals: Intervals
    p_value: Float[Array, ""]
    objective: Float[Array, " B"]
    agreement_p_value: Float[Array, ""]
    run_p_value: Float[Array, " R"]
    run_objective: Float[Array, "B R"]
    est_links: Float[Array, "B p"]
    kf_links: Float[Array, "B k"]
    converged: Bool[Array, " B"]


@partial(jax.jit, static_argnames=("layout", "ns", "sizes", "robust", "eff", "weighting", "b"))
def _joint_bootstrap_core(key, u, freq, c, layout, ns, sizes, robust, eff, weighting, b):
    model = NoiseModel(layout.components(u))
    keys = jax.random.split(key, (len(ns), b))
    nus = tuple(simulate_wv(model, keys[r], n, j, robust, c) for r, (n, j) in enumerate(zip(ns, sizes, strict=True)))

    def one(nu_b):
        return fit_replicates_nu(nu_b, freq, layout, ns, robust, eff, weighting)

    fits = jax.lax.map(one, nus)
    l_est, l_kf = jax.vmap(lambda v: links(layout, v, freq))(fits.u)
    return l_est, l_kf, fits.objective, fits.run_objective, fits.agreement_objective, fits.converged


def joint_bootstrap(
    res: JointFit, key: PRNGKeyArray | int = 0, b: int = 100, *, level: float = 0.95, method: str = "normal"
) -> JointBootstrap:
    """Parametric bootstrap from the pooled model (see :class:`JointBootstrap`); the refits use the
    estimator's own joint core (joint pilot weighting, starts, solver), one compiled ``lax.map``."""
    from .inference import bootstrap_intervals
    from .robust import biweight_tuning

    if method not in BOOTSTRAP_METHODS:
        raise ValueError(f"bootstrap method must be one of {BOOTSTRAP_METHODS}, got {method!r}")
    if not isinstance(b, int) or b < 2:
        raise ValueError(f"the number of bootstrap replications B must be an integer >= 2, got {b!r}")
    if isinstance(key, int):
        key = jax.random.key(key)
    layout = layout_of(res.kinds)
    wv0 = res.wvs[0]
    c = biweight_tuning(wv0.eff) if wv0.robust else jnp.float64(jnp.inf)
    ns, sizes = tuple(w.n for w in res.wvs), tuple(w.levels for w in res.wvs)
    l_est, l_kf, obj, q_r, q_s, conv = _joint_bootstrap_core(
        key, res.u, res.freq, c, layout, ns, sizes, wv0.robust, wv0.eff, res.weighting, b
    )
    l_hat_est, l_hat_kf = links(layout, res.u, res.freq)
    intervals = bootstrap_intervals(layout, l_hat_est, l_hat_kf, l_est, l_kf, ~res.at_boundary, level, method)
    p_value = (1.0 + jnp.sum(obj >= res.objective)) / (b + 1.0)
    p_r = (1.0 + jnp.sum(q_r >= res.run_objective[None, :], axis=0)) / (b + 1.0)
    p_s = (1.0 + jnp.sum(q_s >= res.agreement_objective)) / (b + 1.0)
    return JointBootstrap(
        intervals=intervals,
        p_value=p_value,
        objective=obj,
        agreement_p_value=p_s,
        run_p_value=p_r,
        run_objective=q_r,
        est_links=l_est,
        kf_links=l_kf,
        converged=conv,
    )
