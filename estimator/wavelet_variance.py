"""Haar MODWT wavelet variance: classic and robust estimators, intervals and covariance.

At level j (scale ``tau_j = 2^j`` samples, half-width ``m = 2^(j-1)``) the Haar MODWT coefficient
is half the difference of two adjacent block means,

    W_{j,t} = (sum_{i=t-m+1}^{t} x_i - sum_{i=t-2m+1}^{t-m} x_i) / tau_j,

and the boundary coefficients are dropped, leaving ``M_j = N - tau_j + 1`` of them. The classic
estimator is ``nu2_j = mean_t W_{j,t}^2``; the robust one is the Tukey-biweight M-estimate of
scale of the W_{j,t} (see :mod:`estimator.robust`).

Precision: the block sums come from the pyramid ``S_k[t] = S_{k-1}[t] + S_{k-1}[t - 2^(k-1)]``
(``S_0 = x - mean(x)``), so each block sum carries O(k) roundings instead of the O(N) of a
prefix sum, and no difference of two large prefix sums is ever taken. Sums of squares are
accumulated in float64 even on the float32 path.
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import lru_cache, partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from .chi2 import chi2_ppf
from .core import n_coef, scales
from .robust import DEFAULT_EFF, biweight_constants, biweight_scale, biweight_tuning
from .wv_blocked import MIN_N as BLOCKED_MIN_N
from .wv_blocked import blocked_sums


def default_levels(n: int) -> int:
    """``J = floor(log2 N) - 1``: every code path (estimation, bootstrap, plots) uses this."""
    return max(int(n).bit_length() - 2, 0)


def max_levels(n: int) -> int:
    """The largest level with at least one coefficient: ``2^J <= N``."""
    return int(n).bit_length() - 1


class WaveletVariance(eqx.Module):
    """An empirical Haar wavelet variance.

    Attributes:
        scales: ``tau_j = 2^j``, j = 1..J, in samples.
        nu2: the wavelet variance at each scale (◇^2).
        ci_low, ci_high: the 95% chi-square interval with ``eta_j = max(M_j / 2^j, 1)``
            equivalent degrees of freedom (times the efficiency for the robust estimator).
        n_coef: ``M_j = N - 2^j + 1``, the number of non-boundary coefficients.
        cov: the asymptotic covariance matrix of ``nu2`` (J x J), or None when not computed.
        n: the series length N. robust, eff: how ``nu2`` was estimated.
    """

    scales: Float[Array, " J"]
    nu2: Float[Array, " J"]
    ci_low: Float[Array, " J"]
    ci_high: Float[Array, " J"]
    n_coef: Int[Array, " J"]
    cov: Float[Array, "J J"] | None
    n: int = eqx.field(static=True)
    robust: bool = eqx.field(static=True, default=False)
    eff: float = eqx.field(static=True, default=1.0)

    @property
    def levels(self) -> int:
        return self.scales.shape[-1]

    @property
    def eta(self) -> Array:
        """Equivalent degrees of freedom ``max(M_j / 2^j, 1)`` of the classic estimator."""
        return jnp.maximum(self.n_coef / self.scales, 1.0)

    @property
    def var(self) -> Array:
        """The asymptotic variance of ``nu2`` (the diagonal of ``cov``)."""
        if self.cov is None:
            raise ValueError("this WaveletVariance has no covariance: call wavelet_variance(..., cov=True)")
        return jnp.diagonal(self.cov, axis1=-2, axis2=-1)

    def ci_asymptotic(self, level: float = 0.95) -> tuple[Array, Array]:
        """Normal interval on the log scale from the asymptotic variance:
        ``nu2 exp(-/+ z sd / nu2)``, never below zero."""
        z = jax.scipy.special.ndtri(0.5 + 0.5 * level)
        half = z * jnp.sqrt(self.var) / self.nu2
        return self.nu2 * jnp.exp(-half), self.nu2 * jnp.exp(half)

    def seconds(self, freq: float) -> Array:
        """The scales in seconds at sampling frequency ``freq`` (Hz)."""
        return self.scales / freq


def _pyramid_levels(xc: Array, levels: int, per_level):
    """Call ``per_level(w, valid, count)`` for j = 1..levels, ``w`` the level-j coefficients
    ``tau_j W_{j,t}`` on a full-length array, valid where ``valid`` (``count`` of them).

    The block sums are kept at full length N: ``S_j = S_{j-1}[t] + S_{j-1}[t + m]`` is a dilated
    ``reduce_window`` with zero padding, and ``tau_j W_j = S_j - 2 S_{j-1}``. Slices of the long
    arrays are avoided on purpose: XLA:CPU lowers a fused slice about ten times slower than an
    aligned elementwise pass, and this keeps every level one aligned pass.
    """
    s = xc
    n = xc.shape[0]
    t = jax.lax.iota(jnp.int32, n)
    valid_len = n
    out = []
    for j in range(1, levels + 1):
        m = 2 ** (j - 1)
        s_next = jax.lax.reduce_window(s, jnp.zeros((), s.dtype), jax.lax.add, (2,), (1,), [(0, m)], window_dilation=(m,))
        valid_len -= m
        out.append(per_level(s_next - 2.0 * s, t < valid_len, valid_len))
        s = s_next
    return out


@partial(jax.jit, static_argnames=("levels", "robust", "dtype", "blocked"))
def wv_core(x: Array, levels: int, robust: bool, c: Array, dtype, blocked: bool | None = None) -> Array:
    """``nu2_j``, j = 1..levels. ``blocked``: the classic estimator's pyramid in cache-sized blocks
    (:mod:`estimator.wv_blocked`; the same block sums, the squares added in another order); None:
    from N = ``BLOCKED_MIN_N`` samples on."""
    x = x.astype(jnp.float64) if dtype == jnp.float64 else x
    xc = (x - jnp.mean(x, dtype=jnp.float64)).astype(dtype)
    scale2 = scales(levels) ** 2
    if robust:
        a = biweight_constants(c)[0]

        def fn(w, valid, count):
            return biweight_scale(w, c, a, valid=valid, count=count)
    else:
        if x.shape[0] >= BLOCKED_MIN_N if blocked is None else blocked:
            return blocked_sums(xc, levels) / n_coef(x.shape[0], levels) / scale2

        def fn(w, valid, count):
            return jnp.sum(jnp.where(valid, w * w, 0.0), dtype=jnp.float64) / count

    return jnp.stack(_pyramid_levels(xc, levels, fn)) / scale2


def _smooth_length(n: int) -> int:
    """The smallest integer >= n with no prime factor above 5."""
    best = 1 << max(n - 1, 0).bit_length()
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            p = p35
            while p < n:
                p *= 2
            best = min(best, p)
            p35 *= 3
        p5 *= 5
    return best


def _tapered_periodogram(y: Array, n_fft: int) -> Array:
    w = _split_cosine_bell(y.shape[0], 0.1)
    return jnp.abs(jnp.fft.rfft(y * w, n=n_fft)) ** 2 / jnp.sum(w * w)


def _split_cosine_bell(n: int, fraction: float) -> Array:
    """1 in the middle, a half cosine rising from 0 over ``fraction`` of the samples at each end."""
    t = jnp.arange(n, dtype=jnp.float64)
    edge = max(int(fraction * n), 1)
    ramp = 0.5 * (1.0 - jnp.cos(jnp.pi * (jnp.minimum(t, n - 1 - t) + 0.5) / edge))
    return jnp.where(jnp.minimum(t, n - 1 - t) < edge, ramp, 1.0)


@partial(jax.jit, static_argnames=("levels", "chunk"))
def _gaussian_cov_core(x: Array, levels: int, chunk: int = 2**15) -> Array:
    """``C_ik = int G_i(f) G_k(f) df`` with ``G_j = |H_j(f)|^2 S_x(f)`` from the periodogram of the
    first difference (so that red spectra do not leak), E[I^2] = 2 S^2 corrected.

    Both periodograms are tapered (a split cosine bell over 10% at each end), and the smaller of
    the two spectrum estimates is used at each frequency: with the difference alone, the end term
    x_N - x_1 and the leakage of a white spectrum put a floor into the periodogram of the
    difference that the division by 4 sin^2(pi f) turns into a spurious red spectrum; for a
    series dominated by white noise the variance of the largest scales came out 100x too large.
    """
    x = x.astype(jnp.float64)
    n_fft = _smooth_length(x.shape[0])  # a 2-3-5-smooth length: a large prime factor makes the FFT 5x slower
    d = jnp.diff(x)
    spec_d = _tapered_periodogram(d - jnp.mean(d), n_fft)
    spec_x = _tapered_periodogram(x - jnp.mean(x), n_fft)
    # Leakage only adds power: from low to high frequencies for a red spectrum (the periodogram of
    # x fails), from high to low for a blue one (that of the difference fails, amplified by
    # 1 / 4 sin^2(pi f)). Where both are sound they agree, so the smaller one is kept.
    f_all = jnp.arange(spec_d.shape[0]) / n_fft
    spec = jnp.minimum(spec_d, 4.0 * jnp.square(jnp.sin(jnp.pi * f_all)) * spec_x)  # as I_d(f_k), f_k = k / n_fft
    # E[I^2] = 2 S^2 for a periodogram ordinate: halve the integral of the squared estimates
    return 0.5 * integrate_kernels(spec, n_fft, levels, chunk)


def integrate_kernels(spec: Array, n_fft: int, levels: int, chunk: int = 2**15) -> Array:
    """``C_ik = int_{-1/2}^{1/2} G_i G_k df`` with ``G_j = |H_j(f)|^2 S_x(f)``, summed on the grid
    f_k = k / n_fft, 0 < f_k < 1/2, from ``spec[k] = 4 sin^2(pi f_k) S_x(f_k)`` (the spectrum of the
    first difference), k = 0..n_fft/2. The f = 0 ordinate is left to the caller."""
    k_max = (n_fft - 1) // 2  # strictly inside (0, 1/2)
    n_chunks = -(-k_max // chunk)
    k = jnp.arange(1, n_chunks * chunk + 1)
    valid = k <= k_max
    spec = jnp.where(valid, spec[jnp.minimum(k, n_fft // 2)], 0.0).reshape(n_chunks, chunk)
    f = (k / n_fft).reshape(n_chunks, chunk)
    tau = scales(levels)

    def body(acc, fs):
        f_c, s_c = fs
        sf2 = jnp.square(jnp.sin(jnp.pi * f_c))
        # sin^2(pi f m) for m = 2^(j-1) by the doubling sin^2(2a) = 4 sin^2(a) (1 - sin^2(a)):
        # its rounding error doubles per level, 2^J eps ~ 1e-10 at J = 20, ample for a covariance
        rows, sn2 = [], sf2
        for _ in range(levels):
            rows.append(sn2)
            sn2 = 4.0 * sn2 * (1.0 - sn2)
        ratio2 = jnp.stack(rows, axis=1) / sf2[:, None]  # [chunk, J]
        # |H_j|^2 S_x = [4 sin^4(pi f m) / (tau^2 sin^2(pi f))] S_d / (4 sin^2(pi f))
        g = jnp.square(ratio2) / (tau[None, :] ** 2) * s_c[:, None]
        return acc + g.T @ g, None

    acc, _ = jax.lax.scan(body, jnp.zeros((levels, levels)), (f, spec))
    return 2.0 * acc / n_fft  # two-sided integral over a grid of spacing 1 / n_fft


def check_levels(n: int, levels: int | None) -> int:
    """The number of levels J for N samples: the default, or ``levels`` checked to be 1..floor(log2 N)."""
    if n < 4:
        raise ValueError(f"the series has N = {n} samples; at least 4 are needed for one Haar level")
    if levels is None:
        return default_levels(n)
    if not isinstance(levels, int) or levels < 1 or levels > max_levels(n):
        raise ValueError(
            f"levels = {levels!r} is not available for N = {n} samples: expected an integer in "
            f"1..{max_levels(n)} (level j needs 2^j <= N)"
        )
    return levels


def check_series(x) -> Array:
    """``x`` as a one-dimensional floating array, checked finite (a tracer passes unchecked)."""
    if isinstance(x, jax.core.Tracer):
        return x
    arr = jnp.asarray(x)
    if arr.ndim != 1:
        raise ValueError(f"the series must be one-dimensional, got shape {tuple(arr.shape)}")
    if not jnp.issubdtype(arr.dtype, jnp.floating):
        arr = arr.astype(jnp.float64)
    bad = ~jnp.isfinite(arr)
    if bool(jnp.any(bad)):
        i = int(jnp.argmax(bad))
        raise ValueError(f"the series has a non-finite value {arr[i].item()!r} at index {i}")
    return arr


def wavelet_variance(
    x: ArrayLike,
    *,
    robust: bool = False,
    eff: float = DEFAULT_EFF,
    levels: int | None = None,
    cov: bool = False,
    tuning: float | None = None,
    dtype=jnp.float64,
) -> WaveletVariance:
    """The Haar MODWT wavelet variance of the series ``x`` at scales 2^1..2^J.

    Args:
        x: the series (N samples).
        robust: use the Tukey-biweight M-estimator of scale instead of the mean of squares.
        eff: the Gaussian efficiency asked of the robust estimator (0 < eff < 1).
        levels: J; default ``floor(log2 N) - 1``.
        cov: also compute the asymptotic covariance of ``nu2`` (one FFT of the series).
        tuning: the biweight constant c, overriding ``eff`` (e.g. the R packages' c = 4.9734).
        dtype: jnp.float32 runs the pyramid in single precision (sums still in float64).
    """
    x = check_series(x)
    levels = check_levels(x.shape[0], levels)
    c, delivered = robust_constants(robust, eff, tuning)
    return assemble_wv(x, levels, robust, c, delivered, cov, dtype)


def robust_constants(robust: bool, eff: float, tuning: float | None) -> tuple[Array, float]:
    """The biweight constant c and the delivered Gaussian efficiency (c = inf, 1 when classic)."""
    if not robust:
        return jnp.float64(jnp.inf), 1.0
    if tuning is None:
        if not 0.0 < eff < 1.0:
            raise ValueError(f"eff must be in (0, 1), got {eff!r}")
        c = biweight_tuning(eff)
    else:
        if not tuning > 0:
            raise ValueError(f"tuning constant must be > 0, got {tuning!r}")
        c = jnp.float64(tuning)
    return c, float(biweight_constants(c)[1])


def tuning_of(wv: WaveletVariance) -> Array:
    """The biweight constant c that computed ``wv`` (from its delivered efficiency; inf when classic):
    what a refit of simulated series needs to estimate their WV the same way."""
    return biweight_tuning(wv.eff) if wv.robust else jnp.float64(jnp.inf)


def ci_factors(n: int, levels: int, eff: float) -> tuple[Array, Array]:
    """``(eta / chi2_{0.975}(eta), eta / chi2_{0.025}(eta))``, ``eta_j = max(M_j / 2^j, 1) eff``:
    the factors that turn ``nu2`` into its 95% chi-square interval.

    They depend on the static N, J and efficiency only, so they are computed once, eagerly (also
    when called under ``jit``) and cached: the quantile's Newton steps each run an incomplete-gamma
    series loop, thousands of sequential iterations that cost little on a CPU but about a second
    of kernel launches per fit on a GPU. Inside :func:`without_intervals`: NaN factors, nothing computed.
    """
    if _NO_INTERVALS[0]:
        nan = jnp.full(int(levels), jnp.nan)
        return nan, nan
    return _ci_factors(int(n), int(levels), float(eff))


_NO_INTERVALS = [0]


@contextmanager
def without_intervals():
    """While active, :func:`ci_factors` gives NaN factors (so every :class:`WaveletVariance` made
    meanwhile has NaN ``ci_low``/``ci_high``: "not computed") without computing the chi-square
    quantiles. For a caller that never reads the WV's intervals: the one-shot ``gmwm fit``
    (:mod:`faces.oneshot`; its JSON object and Summary hold no WV interval), whose fit program is
    traced in a process with an empty compile cache. Why: the eager quantiles compile and run about
    twenty small XLA programs there (``chi2_ppf``'s 60 Newton steps of an incomplete-gamma loop
    among them), 1-1.5 s of CPU, a sixth of that process, for numbers nobody reads. Everything
    else in the traced program is unchanged. On leaving, JAX's caches are cleared
    (``jax.clear_caches``): the traces of inner ``jit`` functions made meanwhile hold the NaN
    factors and must not serve a later call."""
    _NO_INTERVALS[0] += 1
    try:
        yield
    finally:
        _NO_INTERVALS[0] -= 1
        jax.clear_caches()


@lru_cache(maxsize=1024)
def _ci_factors(n: int, levels: int, eff: float) -> tuple[Array, Array]:
    with jax.ensure_compile_time_eval():
        tau = scales(levels)
        eta = jnp.maximum((n - tau + 1.0) / tau, 1.0) * eff
        return eta / chi2_ppf(0.975, eta), eta / chi2_ppf(0.025, eta)


def wv_from_nu(nu2: Float[Array, " J"], n: int, robust: bool, eff: float, cov: Array | None = None) -> WaveletVariance:
    """A :class:`WaveletVariance` around given values ``nu2`` of a series of N = ``n`` samples (an
    estimate, or a simulated replication), with the eta3 chi-square intervals (traceable)."""
    levels = nu2.shape[-1]
    low, high = ci_factors(n, levels, eff)
    return WaveletVariance(
        scales=scales(levels),
        nu2=nu2,
        ci_low=low * nu2,
        ci_high=high * nu2,
        n_coef=n_coef(n, levels),
        cov=cov,
        n=n,
        robust=robust,
        eff=eff,
    )


def assemble_wv(x: Array, levels: int, robust: bool, c: Array, delivered: float, cov: bool, dtype) -> WaveletVariance:
    """The traceable part of :func:`wavelet_variance` (usable under ``jit`` and ``vmap``)."""
    n = x.shape[0]
    nu2 = wv_core(x, levels, robust, c, dtype)
    covariance = None
    if cov:
        m = n_coef(n, levels)
        c_mat = _gaussian_cov_core(x, levels)
        overlap = 1.0 / jnp.maximum(m[:, None], m[None, :])
        covariance = 2.0 * c_mat * overlap / delivered
    return wv_from_nu(nu2, n, robust, delivered, covariance)
