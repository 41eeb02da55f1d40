"""Inference for GMWM fits: confidence intervals (asymptotic and parametric bootstrap) and a
bootstrap goodness-of-fit test.

Every interval is built on a *link* scale on which the parameter is unbounded, then mapped back,
so that an interval never leaves the parameter's domain:

    positive parameters (sigma2, gamma2, q2, |mu|, sqrt_q, tau, omega, Q):  l = log(theta),
    the AR(1) coefficient 0 < phi < 1:                                      l = log(beta dt) = log(-log phi).

Gauss-Markov terms are reported in their Kalman-filter parameters ``sqrt_q`` and ``tau``; their
links are computed from the optimiser's ``log(beta dt)`` directly (``log tau = -log(beta dt) -
log f``), never through ``phi``, which rounds to 1 for long correlation times.

Asymptotic (delta method). With ``u`` the unconstrained parameters, ``G = d nu / d u`` (exact, by
forward-mode autodiff), the whitening ``W`` of the weighting (``Omega = W^T W``) and ``V`` the
covariance of nu_hat, the GMWM sandwich covariance is

    Var(u_hat) = (G^T Omega G)^-1 G^T Omega V Omega G (G^T Omega G)^-1 = A^+ (W V W^T) A^+^T,  A = W G,

which reduces to ``(G^T V^-1 G)^-1`` for the efficient weighting. ``V`` is the model covariance of
nu_hat at the fitted parameters (:func:`estimator.covariance.model_wv_covariance`). For a link
``l(u)`` with Jacobian ``L = dl/du``: ``Var(l_hat) = L Var(u_hat) L^T`` and the interval is
``l_hat -/+ z_{(1+level)/2} sd(l_hat)``, mapped back.

Parametric bootstrap. ``B`` series are simulated from the fitted model, turned into wavelet
variances and refitted as one vmapped batch (the estimator's own core, pilot weighting included),
all inside one compiled function; the interval is ``l_hat -/+ z sd*(l)`` with ``sd*`` the standard
deviation of the B refitted links (``method="normal"``), or the percentile or basic interval of
the refitted links. The bootstrap goodness of fit is ``p = (1 + #{Q*_b >= Q}) / (B + 1)``.

A component at its boundary (not supported by the data) gets, from the asymptotic method, the
one-sided interval ``[0, upper]`` of its amplitude (and of the KF parameter of a one-parameter
process): the Feldman-Cousins interval of the linearised, constrained problem
(:mod:`estimator.boundary`), which also widens the interval of an amplitude less than
``FC_SIGNIFICANCE`` standard errors above zero; its other entries (a GM's correlation time) and
every bootstrap interval of it are NaN (no interval).
"""

from __future__ import annotations

import math
from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, PRNGKeyArray

from sim.imu_models import Link, NoiseModel

from .boundary import amplitude_intervals, boundary_bounds
from .core import COV_FLOOR, floor_cov, lane_chunk, map_in_chunks, masked_wv, scales  # noqa: F401  (COV_FLOOR, masked_wv re-exported)
from .covariance import model_wv_covariance, model_wv_covariances
from .gmwm import GMWMFit, finish_fit, fit_core, pilot_start, solve_submodels, whitening
from .layout import Layout, layout_of
from .trend import trend_covariance, trend_kernels
from .wavelet_variance import tuning_of, wv_core, wv_from_nu

BOOTSTRAP_METHODS = ("normal", "percentile", "basic")
SIM_SAMPLES_PER_BATCH = 2**23
"""The bootstrap simulates ``max(1, SIM_SAMPLES_PER_BATCH // N)`` series at a time (a vmapped
chunk inside ``lax.map``): about 64 MB per temporary array at any N."""


# ---------------------------------------------------------------------------------------------
# link coordinates


def link_names(layout: Layout) -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
    """``(estimated, kf)``: the (component index, parameter name) of every entry of the link
    vectors returned by :func:`links`, in the order of the model's components."""
    est, kf = [], []
    for i, cls in enumerate(layout.classes):
        est += [(i, name) for name in cls.param_names]
        kf += [(i, name) for name in cls.kf_units]
    return est, kf


def links(layout: Layout, u: Float[Array, " p"], freq) -> tuple[Float[Array, " p"], Float[Array, " k"]]:
    """The link coordinates of the estimated and of the KF parameters at ``u``: each process's
    :meth:`~sim.imu_models.NoiseProcess.link_values`, e.g.

    WN  ``log sigma2 = u``;               KF ``log sqrt_q = (u - log f) / 2``
    QN  ``log q2 = u``;                   KF ``log Q = u / 2``
    GM  ``log(beta dt) = u_0`` (phi's link), ``log sigma2 = u_1``;
        KF ``log tau = -u_0 - log f``, ``log sqrt_q = (log 2 + u_0 + log f + u_1 - log(1 - exp(-2 beta dt))) / 2``
        (from ``q = 2 beta sigma2 / (1 - exp(-2 beta dt))``)
    RW  ``log gamma2 = u``;               KF ``log sqrt_q = (u + log f) / 2``   (q = gamma2 f)
    DR  ``log |mu| = u / 2`` (u = log mu^2); KF ``log omega = u / 2 + log f``
    """
    u = layout.clamp(u)
    log_f = jnp.log(freq)
    est, kf = [], []
    for cls, (a, b) in zip(layout.classes, layout.slices, strict=True):
        e, k = cls.link_values(u[a:b], log_f)
        est += e
        kf += k
    return jnp.stack(est), jnp.stack(kf)


def link_objects(layout: Layout) -> tuple[list[Link], list[Link]]:
    """The :class:`~sim.imu_models.Link` of every entry of the estimated and of the KF link vectors."""
    est, kf = link_names(layout)
    return ([layout.classes[i].param_link(name) for i, name in est], [layout.classes[i].kf_link(name) for i, name in kf])


def _decreasing(layout: Layout) -> Array:
    """Where the estimated parameter decreases with its link (phi = exp(-exp(l)))."""
    return jnp.asarray([link.decreasing for link in link_objects(layout)[0]])


def _inverse(links_: list[Link], lk: Array) -> Array:
    """Each entry of the link vector ``lk`` (leading batch dimensions allowed) mapped back by its
    own link: every link's inverse over the whole vector, picked by ``where`` (elementwise, so the
    values are those of each inverse alone)."""
    out = None
    for link in dict.fromkeys(links_):
        value = link.inverse(lk)
        out = value if out is None else jnp.where(jnp.asarray([x == link for x in links_]), value, out)
    return out


def _from_est_links(layout: Layout, lk: Array) -> Array:
    return _inverse(link_objects(layout)[0], lk)


def _from_kf_links(layout: Layout, lk: Array) -> Array:
    return _inverse(link_objects(layout)[1], lk)


def _param_owner(layout: Layout, which: str) -> Array:
    """The component of every estimated (``which="est"``, the same as ``layout.owner``) or KF link."""
    est, kf = link_names(layout)
    return jnp.asarray([i for i, _ in (est if which == "est" else kf)])


# ---------------------------------------------------------------------------------------------
# results


class Intervals(eqx.Module):
    """Confidence intervals of the estimated and of the KF parameters of one fit (or, with a
    leading batch dimension, of a batch of fits).

    Attributes:
        est, est_low, est_high: the estimated (discrete) parameters and their interval, in the
            order of :func:`link_names` (phi, not its link).
        kf, kf_low, kf_high: the same for the Kalman-filter parameters.
        est_se, kf_se: the standard error on the link scale (log, or log(beta dt) for phi).
        valid: per component, False where it is at its boundary (its interval is NaN, except
            the one-sided ``[0, upper]`` of its amplitude from :mod:`estimator.boundary`).
    """

    est: Float[Array, "*b p"]
    est_low: Float[Array, "*b p"]
    est_high: Float[Array, "*b p"]
    est_se: Float[Array, "*b p"]
    kf: Float[Array, "*b k"]
    kf_low: Float[Array, "*b k"]
    kf_high: Float[Array, "*b k"]
    kf_se: Float[Array, "*b k"]
    valid: Bool[Array, "*b K"]
    layout: Layout = eqx.field(static=True)
    level: float = eqx.field(static=True)
    method: str = eqx.field(static=True)

    def table(self) -> list[dict[str, dict[str, tuple[float, float] | None]]]:
        """Per component ``{"estimated": {name: (lo, hi)}, "kf": {name: (lo, hi)}}`` (a single fit);
        ``None`` where there is no interval (NaN: a component at its boundary, but for the ``(0, hi)``
        of its amplitude); an upper bound beyond float64 is ``None`` (unbounded above)."""
        est_names, kf_names = link_names(self.layout)
        out = [{"estimated": {}, "kf": {}} for _ in self.layout.kinds]
        for group, names, lo, hi in (
            ("estimated", est_names, self.est_low, self.est_high),
            ("kf", kf_names, self.kf_low, self.kf_high),
        ):
            for (i, name), a, b in zip(names, lo.tolist(), hi.tolist(), strict=True):
                ok = math.isfinite(a) and not math.isnan(b)  # NaN where there is no interval
                out[i][group][name] = (a, b if math.isfinite(b) else None) if ok else None
        return out


def make_intervals(layout, l_est, se_est, l_kf, se_kf, valid, level, method, lo_hi=None, entry_valid=None) -> Intervals:
    """Map ``l -/+ z se`` (or given link-scale bounds ``lo_hi``) back to the parameters; the entries
    of a component that is not ``valid`` are NaN, unless ``entry_valid = (est, kf)`` keeps them."""
    z = jax.scipy.special.ndtri(0.5 + 0.5 * level)
    if lo_hi is None:
        lo_e, hi_e, lo_k, hi_k = l_est - z * se_est, l_est + z * se_est, l_kf - z * se_kf, l_kf + z * se_kf
    else:
        lo_e, hi_e, lo_k, hi_k = lo_hi
    own_e = valid[..., _param_owner(layout, "est")]
    own_k = valid[..., _param_owner(layout, "kf")]
    if entry_valid is not None:
        own_e, own_k = own_e | entry_valid[0], own_k | entry_valid[1]
    nan = jnp.nan
    dec = _decreasing(layout)
    a, b = _from_est_links(layout, lo_e), _from_est_links(layout, hi_e)
    est_low = jnp.where(own_e, jnp.where(dec, b, a), nan)
    est_high = jnp.where(own_e, jnp.where(dec, a, b), nan)
    return Intervals(
        est=_from_est_links(layout, l_est),
        est_low=est_low,
        est_high=est_high,
        est_se=jnp.where(own_e, se_est, nan),
        kf=_from_kf_links(layout, l_kf),
        kf_low=jnp.where(own_k, _from_kf_links(layout, lo_k), nan),
        kf_high=jnp.where(own_k, _from_kf_links(layout, hi_k), nan),
        kf_se=jnp.where(own_k, se_kf, nan),
        valid=valid,
        layout=layout,
        level=level,
        method=method,
    )


# ---------------------------------------------------------------------------------------------
# asymptotic intervals


QN_CUMULANT = -1.2
"""``144 kappa_4(Y)`` for Y ~ U(0, 1) (``kappa_4 = -1/120``): see :func:`model_covariance`."""


def model_covariance(layout: Layout, u, mask, nu_hat, n: int, eff: float) -> Float[Array, "J J"]:
    """``V``: the covariance of nu_hat under the sub-model ``mask`` at the parameters ``u``, floored
    at ``(COV_FLOOR nu_hat)^2`` on the diagonal like the fit's weighting (:func:`estimator.core.floor_cov`).

    The Gaussian part is :func:`estimator.covariance.model_wv_covariance`. Quantization noise is
    not Gaussian: with ``W_{j,t} = sum_k a_{j,k} Y_{t-k}`` its wavelet coefficients, the fourth
    cumulant of the uniform Y adds ``kappa_4 sum_lag sum_k a_{i,k}^2 a_{j,k+lag}^2 / M =
    kappa_4 |a_i|^2 |a_j|^2 / M`` to ``Cov(nu_hat_i, nu_hat_j)``, and ``|a_j|^2 = 12 nu_j^QN``, so

        V_ij += 144 kappa_4(Y) nu_i^QN nu_j^QN / max(M_i, M_j) = -1.2 nu_i^QN nu_j^QN / max(M_i, M_j)

    (the other processes are Gaussian and independent, so only QN's cumulant enters). Without it
    the QN intervals were 20% too wide (coverage 98.6% for a nominal 95%). A linear trend (DR) adds
    its cross term with the stochastic part, :func:`estimator.trend.trend_covariance` (without it a
    drift's interval was 100 times too narrow). Both are applied to the classic estimator only
    (``eff == 1``, no chain, all scales from the first); the robust estimator's influence function differs.
    """
    comps = layout.components(u)

    def spectrum(f):
        return sum(m * c.difference_spectrum(f) for m, c in zip(mask, comps, strict=True))

    levels = nu_hat.shape[0]
    if layout.chain is not None or layout.first_level != 1:  # a chain-aware and/or scale-range fit
        first = layout.first_level - 1
        cov = model_wv_covariance(layout.difference_spectrum(u, mask), n, levels + first, eff)[first:, first:]
        return cov + jnp.diag(jnp.square(COV_FLOOR * nu_hat))
    return _non_gaussian_and_floor(layout, u, mask, model_wv_covariance(spectrum, n, levels, eff), nu_hat, n, eff)


def _non_gaussian_and_floor(layout: Layout, u, mask, cov, nu_hat, n: int, eff: float, trend_kern=None):
    """The Gaussian covariance ``cov`` plus QN's fourth-cumulant term and the floor (see :func:`model_covariance`).
    ``trend_kern``: the sub-model's :func:`estimator.trend.trend_kernel` when already computed (for
    many sub-models at once, :func:`model_covariances`); by default it is computed here."""
    comps = layout.components(u)

    def spectrum(f):
        return sum(m * c.difference_spectrum(f) for m, c in zip(mask, comps, strict=True))

    if eff == 1.0:
        tau = scales(nu_hat.shape[0])
        n_coef = n - tau + 1.0
        for m, c in zip(mask, comps, strict=True):  # each non-Gaussian process (QN) by its own cumulant
            if c.wv_fourth_cumulant is not None:
                nu_c = m * c.theoretical_wv(tau)
                cov = cov + c.wv_fourth_cumulant * jnp.outer(nu_c, nu_c) / jnp.maximum(n_coef[:, None], n_coef[None, :])
        for m, c in zip(mask, comps, strict=True):  # a linear trend's cross term with the stochastic part
            if c.linear_trend and trend_kern is None:
                cov = cov + trend_covariance(m * c.theoretical_wv(tau), spectrum, n)
            elif c.linear_trend:  # the same term, sqrt(nu_i^DR nu_j^DR) trend_kernel_ij
                root = jnp.sqrt(m * c.theoretical_wv(tau))
                cov = cov + jnp.outer(root, root) * trend_kern
    return floor_cov(cov, nu_hat)


def model_covariances(layout: Layout, us, masks, nu_hat, n: int, eff: float, trend_rows=None) -> Float[Array, "C J J"]:
    """:func:`model_covariance` of C sub-models (``us`` C x p, ``masks`` C x K) at once: the spectral
    integrals of all C in one pass over the frequencies (:func:`estimator.covariance.model_wv_covariances`),
    and, with a linear trend (DR) in the layout, the trend's kernels of all C in one more pass
    (:func:`estimator.trend.trend_kernels`), equal to C calls up to rounding. ``trend_rows`` (static,
    optional): the rows whose sub-model may hold the DR; the others' trend term is zero (their DR
    mask is 0) and is not computed (``select`` knows it from each candidate's kinds). A chain-aware
    or scale-range layout takes C calls."""
    if layout.chain is not None or layout.first_level != 1:
        return jax.lax.map(lambda a: model_covariance(layout, a[0], a[1], nu_hat, n, eff), (us, masks))

    def spectra_of(us_, masks_):
        def spectra(f):
            def one(u, mask):
                return sum(m * c.difference_spectrum(f) for m, c in zip(mask, layout.components(u), strict=True))

            return jax.vmap(one)(us_, masks_)

        return spectra

    levels = nu_hat.shape[0]
    gauss = model_wv_covariances(spectra_of(us, masks), n, levels, eff)
    kern = jnp.zeros_like(gauss)
    if eff == 1.0 and any(cls.linear_trend for cls in layout.classes):
        rows = jnp.arange(us.shape[0]) if trend_rows is None else jnp.asarray(trend_rows, dtype=jnp.int32)
        if rows.shape[0]:
            kern = kern.at[rows].set(trend_kernels(spectra_of(us[rows], masks[rows]), n, levels))
    return jax.vmap(lambda u, m, c, k: _non_gaussian_and_floor(layout, u, m, c, nu_hat, n, eff, k))(us, masks, gauss, kern)


def pinv_columns(a: Float[Array, "J p"], rcond: float = 1e-10) -> Float[Array, "p J"]:
    """The Moore-Penrose pseudo-inverse by SVD, singular values below ``rcond * s_max`` dropped
    (the zero columns of absent components, or a parameter the WV does not move)."""
    left, s, vt = jnp.linalg.svd(a, full_matrices=False)
    keep = s > s[0] * rcond
    inv = jnp.where(keep, 1.0 / jnp.where(keep, s, 1.0), 0.0)
    return (vt.T * inv[None, :]) @ left.T


def sandwich(layout: Layout, u, mask, tau, whiten, cov) -> Float[Array, "p p"]:
    """``Var(u_hat) = A^+ (W V W^T) A^+^T`` with ``A = W dnu/du`` (exact Jacobian, forward mode)."""
    jac = jax.jacfwd(lambda v: masked_wv(layout, v, tau, mask))(u)
    a_pinv = pinv_columns(whiten @ jac)
    return a_pinv @ (whiten @ cov @ whiten.T) @ a_pinv.T


def asymptotic_links(layout: Layout, u, mask, tau, whiten, cov, freq):
    """Link values and their delta-method standard errors."""
    var_u = sandwich(layout, u, mask, tau, whiten, cov)
    l_est, l_kf = links(layout, u, freq)
    j_est, j_kf = jax.jacfwd(lambda v: links(layout, v, freq))(u)
    se_est = jnp.sqrt(jnp.maximum(jnp.einsum("ip,pq,iq->i", j_est, var_u, j_est), 0.0))
    se_kf = jnp.sqrt(jnp.maximum(jnp.einsum("ip,pq,iq->i", j_kf, var_u, j_kf), 0.0))
    return l_est, se_est, l_kf, se_kf


@partial(jax.jit, static_argnames=("layout", "weighting", "n", "eff", "level"))
def _asymptotic_core(u, nu_hat, tau, pilot_cov, at_boundary, freq, layout, weighting, n, eff, level):
    mask = jnp.ones(layout.n_components)
    whiten = whitening(pilot_cov, weighting)
    cov = model_covariance(layout, u, mask, nu_hat, n, eff)
    l_est, se_est, l_kf, se_kf = asymptotic_links(layout, u, mask, tau, whiten, cov, freq)
    cov_at = partial(model_covariance, layout, mask=mask, nu_hat=nu_hat, n=n, eff=eff)
    return boundary_aware(
        layout,
        u,
        mask,
        nu_hat,
        tau,
        whiten,
        cov,
        at_boundary,
        freq,
        level,
        l_est,
        se_est,
        l_kf,
        se_kf,
        cov_at,
        weighting,
        n=n,
        eff=eff,
    )


def boundary_aware(
    layout,
    u,
    mask,
    nu_hat,
    tau,
    whiten,
    cov,
    at_boundary,
    freq,
    level,
    l_est,
    se_est,
    l_kf,
    se_kf,
    cov_at,
    weighting,
    n=None,
    eff=1.0,
):
    """The delta-method intervals ``l -/+ z se``, with the amplitude of a component at (or within
    ``FC_SIGNIFICANCE`` standard errors of) its boundary given its Feldman-Cousins interval
    (:mod:`estimator.boundary`): ``[0, upper]`` at the boundary, the hull of both above it."""
    z_a, se_a, lo_a, hi_a = amplitude_intervals(
        layout, u, mask, nu_hat, tau, whiten, cov, cov_at, weighting, level, n, eff, at_boundary=at_boundary
    )
    use_e, use_k, flo_e, fhi_e, flo_k, fhi_k, hull_e, hull_k, zero_e, zero_k = boundary_bounds(
        layout, u, at_boundary, z_a, se_a, lo_a, hi_a, freq
    )
    z = jax.scipy.special.ndtri(0.5 + 0.5 * level)

    def merge(l_hat, se, flo, fhi, use, hull):
        lo, hi = l_hat - z * se, l_hat + z * se
        lo = jnp.where(use, jnp.where(hull, jnp.minimum(lo, flo), flo), lo)
        hi = jnp.where(use, jnp.where(hull, jnp.maximum(hi, fhi), fhi), hi)
        return lo, hi

    lo_e, hi_e = merge(l_est, se_est, flo_e, fhi_e, use_e, hull_e)
    lo_k, hi_k = merge(l_kf, se_kf, flo_k, fhi_k, use_k, hull_k)
    out = make_intervals(
        layout, l_est, se_est, l_kf, se_kf, ~at_boundary, level, "asymptotic", (lo_e, hi_e, lo_k, hi_k), (use_e, use_k)
    )
    return eqx.tree_at(
        lambda i: (i.est_low, i.kf_low),
        out,
        (jnp.where(use_e & zero_e, 0.0, out.est_low), jnp.where(use_k & zero_k, 0.0, out.kf_low)),
    )


def asymptotic_intervals(res: GMWMFit, level: float = 0.95, layout: Layout | None = None) -> Intervals:
    """Delta-method intervals of every estimated and KF parameter of ``res`` (a :func:`fit`
    result, or a :func:`fit_many` batch: the intervals then have its leading batch dimension).

    ``Var(u_hat)`` is the GMWM sandwich ``(G^T Omega G)^-1 G^T Omega V Omega G (G^T Omega G)^-1``
    with the fit's own weighting Omega and V the model covariance of nu_hat at the fit; each
    interval is ``l_hat -/+ z sd(l_hat)`` on its link scale (see the module docstring).
    """
    _check_level(level)
    layout = layout_of(res.kinds) if layout is None else layout  # a chain-aware fit passes its ChainLayout
    args = (res.u, res.wv.nu2, res.wv.scales, res.cov, res.at_boundary, res.freq)
    static = dict(layout=layout, weighting=res.weighting, n=res.wv.n, eff=res.wv.eff, level=level)
    if res.objective.ndim == 0:
        return _asymptotic_core(*args, **static)
    # the boundary intervals evaluate the WV covariance 3K + 1 times per fit, the trend term holds a
    # J x (N/2) kernel: a batch runs in vmapped chunks (lax.map), so that memory stays bounded
    freq = jnp.broadcast_to(res.freq, res.objective.shape)
    chunk = TREND_INTERVAL_CHUNK if any(cls.linear_trend for cls in layout.classes) else INTERVAL_CHUNK
    return _batch_intervals(*args[:5], freq, chunk=chunk, **static)


@partial(jax.jit, static_argnames=("layout", "weighting", "n", "eff", "level", "chunk"))
def _batch_intervals(u, nu_hat, tau, pilot_cov, at_boundary, freq, layout, weighting, n, eff, level, chunk):
    """:func:`_asymptotic_core` over a batch of fits, in vmapped chunks of ``chunk`` (one ``lax.map``).
    Compiled once per layout, length and chunk: the ``lax.map`` of a fresh closure, outside a jit,
    was traced and compiled anew at every call (a blocked coverage study paid it once per block: two
    calls on the same drift batch at N = 2^19 took the same 112 s on the loaded 2-core CPU)."""
    static = dict(layout=layout, weighting=weighting, n=n, eff=eff, level=level)
    args = (u, nu_hat, tau, pilot_cov, at_boundary, freq)
    return jax.lax.map(lambda a: _asymptotic_core(*a, **static), args, batch_size=chunk)


INTERVAL_CHUNK = 16
"""Fits per vmapped chunk of :func:`asymptotic_intervals` on a batch."""
TREND_INTERVAL_CHUNK = None
"""With a drift (DR) the fits of a batch run one at a time (``lax.map`` without vmap): the trend term
holds a J x (N + 1) kernel (70 MB at N = 2^19), and, unvmapped, the ``lax.cond`` of
:func:`estimator.boundary.amplitude_intervals` skips the hypotheses' covariances of a fit that needs
no boundary interval (under vmap it would evaluate both branches)."""


# ---------------------------------------------------------------------------------------------
# parametric bootstrap


class Bootstrap(eqx.Module):
    """A parametric bootstrap of a GMWM fit.

    Attributes:
        intervals: the bootstrap :class:`Intervals` (``method`` as asked).
        p_value: the bootstrap goodness of fit ``(1 + #{Q*_b >= Q}) / (B + 1)``.
        objective: the B refitted objectives ``Q*_b``.
        est_links, kf_links: the B refitted link vectors (B x p, B x k).
        nu_star: the B simulated wavelet variances (B x J).
        converged: per replication, whether its refit converged.
    """

    intervals: Intervals
    p_value: Float[Array, ""]
    objective: Float[Array, " B"]
    est_links: Float[Array, "B p"]
    kf_links: Float[Array, "B k"]
    nu_star: Float[Array, "B J"]
    converged: Bool[Array, " B"]


def simulate_wv(model: NoiseModel, keys: PRNGKeyArray, n: int, levels: int, robust: bool, c) -> Float[Array, "B J"]:
    """The wavelet variances of ``len(keys)`` series of ``n`` samples simulated from ``model``:
    a ``lax.map`` over chunks of vmapped simulations (no Python loop, memory bounded by
    ``SIM_SAMPLES_PER_BATCH``)."""

    def one(k):
        return wv_core(model.simulate(k, n), levels, robust, c, jnp.float64)

    chunk = max(1, min(keys.shape[0], SIM_SAMPLES_PER_BATCH // n))
    return jax.lax.map(one, keys, batch_size=chunk)


def refit_batch_size(b: int) -> int:
    """How many refits run as one vmapped chunk: :func:`estimator.core.lane_chunk` (all B on an
    accelerator; 4 on the CPU, where a vmapped Levenberg-Marquardt batch buys no parallelism)."""
    return lane_chunk(b)


def refit_wv(
    nu_star,
    tau,
    layout: Layout,
    weighting: str,
    n: int,
    eff: float,
    n_starts=4,
    max_steps=64,
    rtol=1e-8,
    batch_size: int | None = None,
):
    """The estimator's core (:func:`estimator.gmwm.fit_core`: pilot weighting, grid + NNLS
    starts, every sub-model, Levenberg-Marquardt) over a batch of wavelet variances: vmapped,
    in chunks of ``batch_size`` (default :func:`refit_batch_size`) inside one ``lax.map``."""
    size = refit_batch_size(nu_star.shape[0]) if batch_size is None else batch_size
    if layout.chain is not None or layout.first_level != 1:

        def one(nu):
            return fit_core(nu, tau, layout, weighting, n_starts, max_steps, rtol, n, eff)

        return map_in_chunks(one, nu_star, size)
    # fit_core's pilot weighting, with the B spectral integrals in one pass over the frequencies
    # (estimator.covariance.model_wv_covariances): at N = 1e6 a one-model integral is a large part of a refit
    u0 = jax.vmap(lambda nu: pilot_start(layout, nu, tau, n, eff))(nu_star)

    def spectra(f):
        return jax.vmap(lambda u: NoiseModel(layout.components(u)).difference_spectrum(f))(u0)

    covs = jax.vmap(floor_cov)(model_wv_covariances(spectra, n, tau.shape[0], eff), nu_star)

    def solve(args):
        nu, cov = args
        whiten = whitening(cov, weighting)
        return solve_submodels(nu, tau, whiten, layout, n_starts, max_steps, rtol), whiten, cov

    return map_in_chunks(solve, (nu_star, covs), size)


def fits_of_wv(
    nu_star, layout: Layout, freq, weighting: str, n: int, robust: bool, eff: float, n_starts=4, max_steps=64, rtol=1e-8
) -> GMWMFit:
    """Full :class:`GMWMFit` results (boundary flags, p-values, ...) of a batch of wavelet
    variances (B x J), the estimator's core vmapped: what ``fit_many`` returns for the series."""
    tau = scales(nu_star.shape[-1])

    def one(nu):
        core, whiten, cov = fit_core(nu, tau, layout, weighting, n_starts, max_steps, rtol, n, eff)
        return finish_fit(core, whiten, cov, wv_from_nu(nu, n, robust, eff), layout, freq, weighting)

    return jax.vmap(one)(nu_star)


@partial(
    jax.jit,
    static_argnames=("layout", "weighting", "n", "levels", "robust", "eff", "b", "n_starts", "max_steps", "rtol", "fast"),
)
def bootstrap_core(key, u, freq, c, layout, weighting, n, levels, robust, eff, b, n_starts, max_steps, rtol, fast=True):
    """The B replications: simulate, WV, refit. ``fast`` (default): the series in the innovations
    form where it applies (the same law, other draws; else the same draws with the blocked
    recurrences), and the refits warm-started at ``u`` with the full estimator as fallback
    (:mod:`estimator.bootstrap_fast`); ``fast=False``: every refit by the full estimator."""
    model = NoiseModel(layout.components(u))
    keys = jax.random.split(key, b)
    tau = scales(levels)
    if fast and layout.chain is None and layout.first_level == 1:
        from .bootstrap_fast import simulate_wv_innovations, warm_refit

        nu_star = simulate_wv_innovations(model, keys, n, levels, robust, c)
        size = refit_batch_size(b)
        u_star, obj, conv, _ = warm_refit(nu_star, u, tau, layout, weighting, n, eff, n_starts, max_steps, rtol, size)
        l_est, l_kf = jax.vmap(lambda v: links(layout, v, freq))(u_star)
        return l_est, l_kf, obj, conv, nu_star
    nu_star = simulate_wv(model, keys, n, levels, robust, c)
    core, _, _ = refit_wv(nu_star, tau, layout, weighting, n, eff, n_starts, max_steps, rtol)
    u_star = core.u[:, -1]
    l_est, l_kf = jax.vmap(lambda v: links(layout, v, freq))(u_star)
    return l_est, l_kf, core.objective[:, -1], core.converged[:, -1], nu_star


def bootstrap_intervals(layout, l_hat_est, l_hat_kf, l_est, l_kf, valid, level, method):
    """Bootstrap intervals from the B refitted links (finite ones only)."""

    def stats(lb, lh):
        ok = jnp.isfinite(lb)
        cnt = jnp.sum(ok, axis=0)
        mean = jnp.sum(jnp.where(ok, lb, 0.0), axis=0) / cnt
        sd = jnp.sqrt(jnp.sum(jnp.where(ok, (lb - mean) ** 2, 0.0), axis=0) / (cnt - 1))
        alpha = 0.5 - 0.5 * level
        lo = jnp.nanquantile(jnp.where(ok, lb, jnp.nan), alpha, axis=0)
        hi = jnp.nanquantile(jnp.where(ok, lb, jnp.nan), 1.0 - alpha, axis=0)
        return sd, lo, hi

    sd_e, lo_e, hi_e = stats(l_est, l_hat_est)
    sd_k, lo_k, hi_k = stats(l_kf, l_hat_kf)
    if method == "normal":
        bounds = None
    elif method == "percentile":
        bounds = (lo_e, hi_e, lo_k, hi_k)
    else:  # basic: the law of l* - l_hat stands for that of l_hat - l_true
        bounds = (2 * l_hat_est - hi_e, 2 * l_hat_est - lo_e, 2 * l_hat_kf - hi_k, 2 * l_hat_kf - lo_k)
    return make_intervals(layout, l_hat_est, sd_e, l_hat_kf, sd_k, valid, level, f"bootstrap-{method}", bounds)


def bootstrap(
    res: GMWMFit,
    key: PRNGKeyArray | int = 0,
    b: int = 100,
    *,
    level: float = 0.95,
    method: str = "normal",
    n_starts: int = 4,
    max_steps: int = 64,
    rtol: float = 1e-8,
    fast: bool = True,
) -> Bootstrap:
    """Parametric bootstrap of a single fit ``res``: ``b`` series simulated from ``res.model``,
    their wavelet variances (same J, same estimator, classic or robust) and their refits (same
    weighting, same starts), as one compiled, vmapped computation.

    ``fast`` (default): each refit is one Levenberg-Marquardt run of the full model from the fit,
    under the replication's own pilot weighting, with the full estimator (every start) where that
    run does not converge or a grid start does better (:mod:`estimator.bootstrap_fast`); the series
    of a WN + GM + RW model (QN etc. added from their own draws) are drawn in the innovations form,
    one normal per sample (the same Gaussian law as ``res.model.simulate``, other draws).
    ``fast=False``: the components' own draws, every refit by the full estimator.

    ``method``: ``"normal"`` (``l_hat -/+ z sd*``, default), ``"percentile"`` (the quantiles of
    ``l*``) or ``"basic"`` (``2 l_hat - q*``), on the link scale.
    """
    _check_level(level)
    if method not in BOOTSTRAP_METHODS:
        raise ValueError(f"bootstrap method must be one of {BOOTSTRAP_METHODS}, got {method!r}")
    if not isinstance(b, int) or b < 2:
        raise ValueError(f"the number of bootstrap replications B must be an integer >= 2, got {b!r}")
    if res.objective.ndim != 0:
        raise ValueError("bootstrap takes a single fit, not a fit_many batch")
    if isinstance(key, int):
        key = jax.random.key(key)
    layout = layout_of(res.kinds)
    wv = res.wv
    c = tuning_of(wv)
    l_est, l_kf, obj, conv, nu_star = bootstrap_core(
        key,
        res.u,
        res.freq,
        c,
        layout,
        res.weighting,
        wv.n,
        wv.levels,
        wv.robust,
        wv.eff,
        b,
        n_starts,
        max_steps,
        rtol,
        fast=fast,
    )
    l_hat_est, l_hat_kf = links(layout, res.u, res.freq)
    intervals = bootstrap_intervals(layout, l_hat_est, l_hat_kf, l_est, l_kf, ~res.at_boundary, level, method)
    p_value = (1.0 + jnp.sum(obj >= res.objective)) / (b + 1.0)
    return Bootstrap(intervals, p_value, obj, l_est, l_kf, nu_star, conv)


def _check_level(level) -> None:
    if not (isinstance(level, float) and 0.0 < level < 1.0):
        raise ValueError(f"the confidence level must be a float in (0, 1), got {level!r}")
