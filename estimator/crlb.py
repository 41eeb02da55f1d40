"""The Cramér-Rao lower bound (CRLB) of the noise parameters: how well *any* unbiased estimator can
recover them from N samples at ``freq`` Hz.

Stochastic part (WN, QN, GM, RW), through the Whittle information of the first differences
``d_k = x_k - x_{k-1}`` (M = N - 1 samples, stationary for every process of the family, random
walk included), with ``S(f; u)`` the model's ``difference_spectrum`` and ``u`` the estimator's
unconstrained parameters (:mod:`estimator.layout`)::

    F_ij = 1/2 sum_{l=1}^{M-1} d log S(f_l)/du_i  d log S(f_l)/du_j,    f_l = l / M,

the asymptotic Fisher information of a Gaussian series (Whittle 1953), with the derivatives exact
by forward-mode autodiff. The ordinate f = 0 counts where ``S(0) > 0`` (a random walk, whose
information sits in the lowest ordinates); where ``S(0) = 0`` its log-derivative is 0/0 and it is left
out (one ordinate of M; the mean and the covariance parameters are orthogonal either way).
The sum runs over the Fourier grid in chunks (bounded memory at any N).

Quantization noise is not Gaussian (a difference of uniforms); it is treated here as the Gaussian
process with the same spectrum, ``16 sin^4(pi f) q2`` for the differences. The bound is therefore
the CRLB of the *Gaussian approximation* of the model (the one the Whittle ML estimator,
:mod:`estimator.mle`, also uses); an estimator exploiting the uniform's bounded support could in
principle do better on QN.

Drift (DR) is the mean ``mu`` of the differences. For a Gaussian series the mean and the
covariance parameters are orthogonal in the Fisher sense, so DR is a separate block, with the
asymptotic variance of the best linear estimator of the trend::

    Var(mu_hat) = S(0) / M  +  12 S_y(0) / N^3,

``S(0) = gamma2`` the differences' spectrum at zero (the random walk's; the mean of the differences
is then efficient), and ``S_y(0) = lim_{f->0} S(f) / (4 sin^2 pi f)`` the zero-frequency spectrum of
the stationary part of x (WN: sigma2, GM: sigma2 / (1 - phi)^2, QN: 0), for which the least-squares
slope is efficient (Grenander 1954). Each term is exact in its own limit (no RW; RW dominating);
where both matter the exact bound lies between the larger of the two and their sum (adding noise
never helps), so in that transition this is conservative by at most a factor 2 in variance.

Kalman-filter parameters ``k(u)`` (each process's ``to_continuous``, DR as ``|omega|``) by the delta
method: ``Cov(k) = K F^-1 K^T``, ``K = dk/du`` exact. The relative SD ``sqrt(Cov_ii) / k_i`` is
what :mod:`faces.plan_cmd` and the studies report; a parameter whose relative SD exceeds 50% cannot
be recovered by anyone at that length (``NOT_IDENTIFIABLE_REL_SD``).

:func:`exact_fisher` is the independent reference: the exact Gaussian Fisher information of the
differences from their dense covariance (closed-form autocovariances in the time domain, not the
spectra), ``F_ij = 1/2 tr(S^-1 dS_i S^-1 dS_j) + dm_i^T S^-1 dm_j``, for N up to a few thousand.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from sim.imu_models import NoiseModel, check_freq

from .layout import Layout, layout_of

NOT_IDENTIFIABLE_REL_SD = 0.5
"""A KF parameter whose CRLB relative SD exceeds this cannot be recovered at that length."""
CHUNK = 1 << 15
"""Fourier ordinates per chunk of the information sum."""


def _spectrum(layout: Layout, u, f):
    comps = layout.components(u)
    return sum(c.difference_spectrum(f) for c in comps if c.kind != "DR")


def _stochastic(layout: Layout) -> list[int]:
    return [j for k, (a, b) in zip(layout.kinds, layout.slices, strict=True) if k != "DR" for j in range(a, b)]


def _dr_index(layout: Layout) -> int | None:
    return layout.slices[layout.kinds.index("DR")][0] if "DR" in layout.kinds else None


@partial(jax.jit, static_argnames=("layout",))
def whittle_information(layout: Layout, u: Float[Array, " p"], n) -> Float[Array, "p p"]:
    """``F`` (p x p, in the unconstrained parameters ``u``) for N = ``n`` samples: the Whittle
    information of the differences for the stochastic terms, the drift block
    ``1 / Var(log mu^2)`` from the module docstring, zero elsewhere (the two blocks are orthogonal).
    ``n`` is traced (a loop over the chunks of the grid): one compilation serves every length."""
    n = jnp.asarray(n, jnp.int64)
    m = n - 1
    half = m // 2
    n_chunks = (half + CHUNK - 1) // CHUNK
    idx = jnp.asarray(_stochastic(layout), dtype=jnp.int32)
    u_s = u[idx]
    p_s = idx.shape[0]

    def log_s(v, f):
        return jnp.log(_spectrum(layout, u.at[idx].set(v), f))

    def chunk(i, acc):
        ls = i * CHUNK + jnp.arange(1, CHUNK + 1, dtype=jnp.int64)
        # both halves of the grid: weight 2 for 0 < f < 1/2, 1 for the Nyquist ordinate (M even)
        wc = jnp.where(ls > half, 0.0, jnp.where(2 * ls == m, 1.0, 2.0))
        f = jnp.where(wc > 0, ls.astype(jnp.float64) / m.astype(jnp.float64), 0.25)
        g = jax.jacfwd(log_s)(u_s, f)  # (CHUNK, p_s)
        return acc + (g * wc[:, None]).T @ g

    f_s = jax.lax.fori_loop(0, n_chunks, chunk, jnp.zeros((p_s, p_s)))
    # the f = 0 ordinate, where S(0) > 0 (a random walk): its log-derivative is finite there
    s0 = _spectrum(layout, u, jnp.zeros(1))[0]
    g0 = jax.jacfwd(log_s)(u_s, jnp.where(s0 > 0, jnp.zeros(1), jnp.full(1, 0.25)))
    f_s = f_s + jnp.where(s0 > 0, 1.0, 0.0) * g0.T @ g0
    info = jnp.zeros((layout.n_params, layout.n_params)).at[idx[:, None], idx[None, :]].set(0.5 * f_s)
    j = _dr_index(layout)
    if j is not None:
        mu2 = jnp.exp(layout.clamp(u)[j])
        info = info.at[j, j].set(mu2 / (4.0 * drift_variance(layout, u, n)))
    return info


def drift_variance(layout: Layout, u, n: int) -> Array:
    """``Var(mu_hat) = S(0) / M + 12 S_y(0) / N^3`` (◇^2 per sample^2), see the module docstring."""
    comps = [c for c in layout.components(u) if c.kind != "DR"]
    s0 = sum(c.gamma2 for c in comps if c.kind == "RW") if any(c.kind == "RW" for c in comps) else 0.0
    sy0 = 0.0
    for c in comps:
        if c.kind == "WN":
            sy0 = sy0 + c.sigma2
        elif c.kind == "GM":
            one_m_phi = -jnp.expm1(-c.beta_dt)
            sy0 = sy0 + c.sigma2 / jnp.square(one_m_phi)
    n = jnp.asarray(n, jnp.float64)
    return s0 / (n - 1.0) + 12.0 * sy0 / n**3


def _kf_vector(layout: Layout, u, freq) -> Array:
    vals = []
    for comp in layout.components(u):
        kf = comp.to_continuous(freq)
        vals += [jnp.abs(v) for v in kf.values()]
    return jnp.stack(vals)


def kf_names(layout: Layout) -> list[tuple[int, str]]:
    """The (component index, KF parameter name) of every entry of the KF vectors."""
    return [(i, name) for i, cls in enumerate(layout.classes) for name in cls.kf_units]


class CRLB(eqx.Module):
    """The Cramér-Rao bound of one model at one frequency and length.

    Attributes:
        fisher: ``F`` in the unconstrained parameters ``u`` (log variances, ``log(beta dt)``, ``log mu^2``).
        cov_u: ``F^-1`` (pseudo-inverse where F is singular).
        kf, kf_sd, kf_rel_sd: the KF parameters in the order of :func:`kf_names`, their CRLB standard
            deviation (KF units) and relative SD ``kf_sd / kf``.
    """

    fisher: Float[Array, "p p"]
    cov_u: Float[Array, "p p"]
    kf: Float[Array, " k"]
    kf_sd: Float[Array, " k"]
    kf_rel_sd: Float[Array, " k"]
    freq: Float[Array, ""]
    n: Array
    layout: Layout = eqx.field(static=True)

    @property
    def kinds(self) -> tuple[str, ...]:
        return self.layout.kinds

    def table(self) -> list[dict[str, dict[str, float]]]:
        """Per component ``{name: {"value", "sd", "rel_sd"}}`` (a single, unbatched bound)."""
        out = [{} for _ in self.layout.kinds]
        for (i, name), v, s, r in zip(
            kf_names(self.layout), self.kf.tolist(), self.kf_sd.tolist(), self.kf_rel_sd.tolist(), strict=True
        ):
            out[i][name] = {"value": v, "sd": s, "rel_sd": r}
        return out

    def identifiable(self) -> Array:
        """Per KF parameter: CRLB relative SD <= ``NOT_IDENTIFIABLE_REL_SD``."""
        return self.kf_rel_sd <= NOT_IDENTIFIABLE_REL_SD


@partial(jax.jit, static_argnames=("layout",))
def crlb_u(layout: Layout, u: Float[Array, " p"], freq, n) -> CRLB:
    """The bound at the unconstrained parameters ``u`` (jit, vmappable over ``u``, ``freq`` and ``n``)."""
    info = whittle_information(layout, u, n)
    cov_u = jnp.linalg.pinv(info, hermitian=True, rtol=1e-13)
    jac = jax.jacfwd(_kf_vector, argnums=1)(layout, u, freq)
    kf = _kf_vector(layout, u, freq)
    sd = jnp.sqrt(jnp.maximum(jnp.diagonal(jac @ cov_u @ jac.T), 0.0))
    return CRLB(info, cov_u, kf, sd, sd / kf, jnp.asarray(freq, jnp.float64), jnp.asarray(n), layout)


def _unconstrained(model: NoiseModel) -> Array:
    return jnp.concatenate([c.to_unconstrained() for c in model.components])


def crlb(
    model: NoiseModel | str,
    freq: float,
    n: int,
    kf: Sequence[Mapping[str, ArrayLike]] | None = None,
) -> CRLB:
    """The CRLB for N = ``n`` samples at ``freq`` Hz of ``model`` (a :class:`NoiseModel`, or a model
    string with its KF table ``kf``, as in ``NoiseModel.from_continuous``)."""
    check_freq(freq)
    if not isinstance(n, int) or n < 8:
        raise ValueError(f"n must be an integer number of samples >= 8, got {n!r}")
    if isinstance(model, str):
        if kf is None:
            raise ValueError("a model string needs its KF table (kf=[{...}, ...])")
        model = NoiseModel.from_continuous(model, kf, freq)
    layout = layout_of(model.kinds)
    return crlb_u(layout, _unconstrained(model), jnp.asarray(freq, jnp.float64), jnp.asarray(n, jnp.int64))


# ---------------------------------------------------------------------------------------------
# the exact reference (dense covariance, small N)


def difference_autocov(comp, lags: Array) -> Array:
    """Closed-form autocovariance of the differences of one process at integer ``lags`` >= 0."""
    h = lags
    if comp.kind == "WN":  # d = w_k - w_{k-1}
        return comp.sigma2 * jnp.where(h == 0, 2.0, jnp.where(h == 1, -1.0, 0.0))
    if comp.kind == "RW":  # d = eta (x_0 = 0)
        return comp.gamma2 * jnp.where(h == 0, 1.0, 0.0)
    if comp.kind == "QN":  # second difference of white noise of variance q2
        return comp.q2 * jnp.where(h == 0, 6.0, jnp.where(h == 1, -4.0, jnp.where(h == 2, 1.0, 0.0)))
    if comp.kind == "GM":
        # 2 g(h) - g(h - 1) - g(h + 1) with g(h) = sigma2 phi^|h| / (1 - phi^2), without cancellation:
        # 2 sigma2 / (1 + phi) at h = 0, -sigma2 (1 - phi) phi^(h - 1) / (1 + phi) for h >= 1
        one_m_phi = -jnp.expm1(-comp.beta_dt)
        tail = -comp.sigma2 * one_m_phi / (1.0 + comp.phi) * jnp.exp(-comp.beta_dt * jnp.maximum(h - 1.0, 0.0))
        return jnp.where(h == 0, 2.0 * comp.sigma2 / (1.0 + comp.phi), tail)
    return jnp.zeros_like(h, dtype=jnp.float64)  # DR: deterministic


def exact_fisher(model: NoiseModel, n: int) -> Float[Array, "p p"]:
    """The exact Gaussian Fisher information in ``u`` of the N - 1 differences of ``model``
    (dense covariance; O(N^3), for N up to a few thousand)."""
    layout = layout_of(model.kinds)
    u0 = _unconstrained(model)
    m = n - 1
    lag = jnp.abs(jnp.arange(m)[:, None] - jnp.arange(m)[None, :]).astype(jnp.float64)

    def cov(u):
        return sum(difference_autocov(c, lag) for c in layout.components(u))

    def mean(u):
        dr = [c for c in layout.components(u) if c.kind == "DR"]
        return jnp.full(m, dr[0].mu if dr else 0.0)

    s = cov(u0)
    ds = jax.jacfwd(cov)(u0)  # (m, m, p)
    dm = jax.jacfwd(mean)(u0)  # (m, p)
    chol = jax.scipy.linalg.cho_factor(s)
    a = jax.vmap(lambda d: jax.scipy.linalg.cho_solve(chol, d), in_axes=2, out_axes=0)(ds)  # S^-1 dS_i
    info = 0.5 * jnp.einsum("iab,jba->ij", a, a)
    return info + dm.T @ jax.scipy.linalg.cho_solve(chol, dm)


def length_for_precision(
    model: NoiseModel, freq: float, target: float, *, min_log2: int = 8, max_log2: int = 24
) -> tuple[list[int], list[bool], list[int], list[list[float]]]:
    """The recording length N at which each KF parameter's CRLB relative SD reaches ``target``.

    The bound is evaluated at ``N = 2^k``, ``k = min_log2..max_log2``, and N is interpolated log-log
    between the two grid lengths that bracket ``target``. Beyond the grid it is extrapolated as
    ``N_max (r(N_max) / target)^2`` (the relative SD of a parameter whose information grows like N);
    below it, ``2^min_log2`` is returned.

    Returns ``(n, extrapolated, grid, rel_sd)``: per KF parameter (order of :func:`kf_names`) the
    length and whether it was extrapolated, the grid lengths, and ``rel_sd[k][i]`` on the grid.
    """
    import math

    if not (0.0 < target < math.inf):
        raise ValueError(f"target relative precision must be > 0 (e.g. 0.1 for 10%), got {target!r}")
    layout = layout_of(model.kinds)
    u = _unconstrained(model)
    grid = [2**k for k in range(min_log2, max_log2 + 1)]
    rel = [crlb_u(layout, u, jnp.asarray(freq, jnp.float64), jnp.asarray(n, jnp.int64)).kf_rel_sd.tolist() for n in grid]
    out, extra = [], []
    for i in range(len(rel[0])):
        r = [row[i] for row in rel]
        k = next((k for k, v in enumerate(r) if v <= target), None)
        if k is None:
            out.append(math.ceil(grid[-1] * (r[-1] / target) ** 2) if math.isfinite(r[-1]) else 0)
            extra.append(True)
        elif k == 0:
            out.append(grid[0])
            extra.append(False)
        else:
            a, b = math.log(r[k - 1]), math.log(r[k])
            t = (math.log(target) - a) / (b - a) if b != a else 1.0
            out.append(math.ceil(math.exp(math.log(grid[k - 1]) + t * (math.log(grid[k]) - math.log(grid[k - 1])))))
            extra.append(False)
    return out, extra, grid, rel
