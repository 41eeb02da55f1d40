"""The theoretical Haar wavelet variance of every noise process through a linear signal chain, and
GMWM fits that know the chain (and fits over a range of scales).

The chain (:mod:`sim.chain`): the processes run at the internal rate, a filter ``h`` (length L)
acts on them and every D-th sample is kept. At output scale ``tau = 2^j`` (output samples,
``m = tau / 2``) the Haar coefficient of the output is ``W = sum_i c_i x_{t-i}`` with
``c = a_up * h``, ``a_up`` the Haar filter (``+1/tau`` m times, ``-1/tau`` m times) upsampled by D.
Its variance, the wavelet variance, is computed from the output autocovariance at output lags,

    nu2(tau) = (1 / tau^2) sum_{|k| < 2m} w_m(k) gamma_y(k),
    w_m(k) = 2m - 3|k| (|k| <= m),  |k| - 2m (m <= |k| <= 2m),
    gamma_y(k) = sum_n r_h(n) gamma_x(kD + n),   r_h(n) = sum_l h_l h_{l+n},

per process (internal-rate parameters; ``K0 = ceil((L - 1) / D)``, the lags the filter couples):

- WN (sigma2): ``gamma_x = sigma2 delta``, so ``nu2 = sigma2 / tau^2 sum_{|k| <= K0} w_m(k) r_h(kD)``.
- QN (q2): the difference of a white noise of variance q2, i.e. WN through ``g = h * [1, -1]``.
- RW (gamma2): not stationary, but ``sum c = 0``, so ``W = sum_i e_i d_{t-i}`` with ``d`` the white
  increments and ``e`` the partial sums of c: ``nu2 = gamma2 sum_n r_h(n) R_E(n)``, ``R_E`` the
  autocorrelation of the partial sums E of ``a_up`` (a triangle held for D samples per step), in
  closed form ``R_E(qD + s) = (D - s) A(q) + s A(q + 1)``, ``A(q) = sum_b T_b T_{b+q} / tau^2``,
  ``T_b = min(b + 1, 2m - 1 - b)``.
- DR (mu): ``nu2 = (mu D)^2 tau^2 / 16 H(1)^2`` (``H(1) = sum h``, 1 for every filter here).
- GM (phi = exp(-b), stationary variance s0): for ``k >= K0`` every ``kD + n >= 0``, so the output
  autocovariance is geometric, ``gamma_y(k) = c rho^k`` with ``rho = phi^D`` and
  ``c = s0 sum_n r_h(n) cosh(b n)``. Then ``nu2 = [c F(rho) + sum_{|k| < K0} w_m(k) delta(k)] / tau^2``
  with ``F = tau^2 nu2_AR1(rho; unit variance)`` (the closed form of :func:`ar1_haar_wv`, stable for
  rho near 1) and ``delta(k) = gamma_y(k) - c rho^|k| = -2 s0 sum_{kD+n<0} r_h(n) sinh(b |kD + n|)``:
  no cancellation for slow GMs. When ``b (L - 1) > 9`` (a GM faster than the filter, ``c`` would
  hold ``exp(b (L - 1))``) the sum is taken directly, ``gamma_y(k)`` for ``k < K0`` and the geometric
  tail ``gamma_y(K0) sum_i w_m(K0 + i) rho^i`` to ``4 K0 + 8`` terms (``rho^(4 K0) < 1e-15``).

FIR filters are exact (to rounding). An IIR filter enters through its impulse response truncated at
``sim.chain.IIR_TOL`` (absolute tail 1e-12 of the whole): the output WV is then within about
``2 IIR_TOL`` (relative) of the exact one, well below any Monte Carlo error.

The fit's parameters stay those of the processes discretised at the OUTPUT rate (so its KF table
is read at the output frequency as always); they are mapped to the internal rate (``D`` times
faster) through the KF parameters, which do not depend on the rate. The weighting's covariance
uses the chain's output spectrum (aliasing of the D bands included), so goodness of fit and the
asymptotic intervals see the chain too.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from sim.chain import Chain
from sim.imu_models import Drift, GaussMarkov, RandomWalk, WhiteNoise, ar1_haar_wv

from .layout import Layout, layout_of
from .wavelet_variance import WaveletVariance, check_levels, wavelet_variance

GM_DIRECT = 9.0
"""Above ``b (L - 1) = GM_DIRECT`` a GM's output WV is summed directly (see the module docstring)."""


@dataclasses.dataclass(frozen=True)
class ChainOperator:
    """A declared linear chain as the estimator sees it: the filter's impulse response ``h`` (exact
    for FIR, truncated for IIR) and the decimation ``d``. Hashable (a static argument of ``jit``)."""

    h: tuple[float, ...]
    d: int
    chain: Chain | None = None
    """The simulator's chain it came from, for its exact frequency response (or None)."""

    @classmethod
    def from_chain(cls, chain: Chain, freq: float) -> ChainOperator:
        """The operator of ``chain`` at output rate ``freq`` Hz (the decimation must be an integer)."""
        d = chain.decimation(freq)
        return cls(tuple(float(v) for v in chain.impulse()), d, chain)

    @property
    def length(self) -> int:
        return len(self.h)

    @functools.cached_property
    def k0(self) -> int:
        return -(-(self.length - 1) // self.d)

    def gain2(self, nu) -> Array:
        """``|H|^2`` at ``nu`` cycles per internal sample."""
        if self.chain is not None:
            return self.chain.gain2(nu)
        h = jnp.asarray(self.h)
        z = jnp.exp(-2j * jnp.pi * jnp.asarray(nu)[..., None] * jnp.arange(self.length))
        return jnp.abs(z @ h) ** 2

    def describe(self) -> dict:
        out = {"decimation": self.d, "filter_length": self.length}
        if self.chain is not None:
            out |= self.chain.to_dict()
        return out


def _autocorr(h: Array) -> Array:
    """``r(n) = sum_l h_l h_{l+n}`` for n = -(L-1)..L-1."""
    return jnp.convolve(h, h[::-1])


def _haar_weights(m, k) -> Array:
    """``w_m(k)`` (broadcasting ``m`` against ``k``): the autocorrelation of the +/-1 Haar filter."""
    k = jnp.abs(jnp.asarray(k, jnp.float64))
    m = jnp.asarray(m, jnp.float64)
    return jnp.where(k <= m, 2.0 * m - 3.0 * k, jnp.where(k <= 2 * m, k - 2.0 * m, 0.0))


def _triangle_autocorr(m, q) -> Array:
    """``sum_b T_b T_{b+q}`` for the triangle ``T = [1, 2, .., m, .., 2, 1, 0]`` (length 2m), q >= 0:
    ``(2m^3 + m)/3 - m q^2 + (q^3 - q)/2`` for q <= m, ``(r^3 - r)/6`` with ``r = 2m - q`` beyond."""
    m = jnp.asarray(m, jnp.float64)
    q = jnp.asarray(q, jnp.float64)
    r = jnp.maximum(2.0 * m - q, 0.0)
    return jnp.where(q <= m, (2.0 * m**3 + m) / 3.0 - m * q * q + (q**3 - q) / 2.0, (r**3 - r) / 6.0)


def white_constant(g: Array, d: int, m) -> Array:
    """``tau^2 nu2 / sigma2`` of white noise through the filter ``g`` decimated by d (``m`` an array)."""
    r = _autocorr(g)
    lg = g.shape[0]
    k = jnp.arange(-((lg - 1) // d), (lg - 1) // d + 1)
    return _haar_weights(jnp.asarray(m)[:, None], k[None, :]) @ r[k * d + lg - 1]


def rw_constant(h: Array, d: int, m) -> Array:
    """``nu2 / gamma2`` of a random walk through ``h`` decimated by d (see the module docstring)."""
    m = jnp.asarray(m, jnp.float64)[:, None]
    lh = h.shape[0]
    n = jnp.arange(lh)  # R_E and r_h are even: n >= 0 and a factor 2 off zero
    q, s = n // d, n % d
    a = lambda q: _triangle_autocorr(m, q) / (4.0 * m * m)  # noqa: E731
    r_e = (d - s) * a(q) + s * a(q + 1)
    r = _autocorr(h)[lh - 1 :]
    return r_e @ (jnp.where(n == 0, 1.0, 2.0) * r)


@dataclasses.dataclass(frozen=True)
class ChainLayout(Layout):
    """A :class:`Layout` whose theoretical WV passes through a chain (``op``) and/or is taken at the
    scales ``2^first_level .. `` only. Everything else (parameters, clamps, GM order) is the base's."""

    op: ChainOperator | None = None
    first_level: int = 1

    @property
    def chain(self) -> ChainOperator | None:
        return self.op

    def _levels(self, n_scales: int) -> list[int]:
        return list(range(self.first_level, self.first_level + n_scales))

    @functools.cached_property
    def _constants(self):
        return {}

    def _const(self, n_scales: int):
        """Per-scale constants of WN, QN and RW (static in the scales, computed once)."""
        if n_scales not in self._constants:
            with jax.ensure_compile_time_eval():
                op = self.op
                h = jnp.asarray(op.h)
                g = jnp.convolve(h, jnp.asarray([1.0, -1.0]))
                m = 2.0 ** (jnp.asarray(self._levels(n_scales), jnp.float64) - 1.0)
                tau2 = 4.0 * m * m
                self._constants[n_scales] = (
                    white_constant(h, op.d, m) / tau2,
                    white_constant(g, op.d, m) / tau2,
                    rw_constant(h, op.d, m),
                    float(jnp.sum(h)),
                )
        return self._constants[n_scales]

    def internal(self, comp):
        """The process at the internal rate (D times faster) with the same KF parameters:
        ``sigma2 D`` (WN), ``gamma2 / D`` (RW), ``mu / D`` (DR), ``q2`` (QN); GM ``b / D`` and
        ``sigma2 expm1(-2 b / D) / expm1(-2 b)`` (``b = beta dt`` at the output rate)."""
        d = float(self.op.d)
        if comp.kind == "WN":
            return WhiteNoise(comp.sigma2 * d)
        if comp.kind == "RW":
            return RandomWalk(comp.gamma2 / d)
        if comp.kind == "DR":
            return Drift(comp.mu / d)
        if comp.kind == "QN":
            return comp
        if comp.kind == "OS":  # per-sample decay and frequency D times smaller, same variance
            return type(comp)(comp.beta_dt / d, comp.omega / d, comp.sigma2)
        b = comp.beta_dt / d
        return GaussMarkov(jnp.exp(-b), comp.sigma2 * jnp.expm1(-2.0 * b) / jnp.expm1(-2.0 * comp.beta_dt), b)

    def component_wv(self, u: Float[Array, " p"], tau: Float[Array, " J"]) -> Float[Array, "K J"]:
        if self.op is None:
            return super().component_wv(u, tau)
        n_scales = tau.shape[0]
        wn, qn, rw, dc = self._const(n_scales)
        rows = []
        for comp in self.components(u):
            x = self.internal(comp)
            if comp.kind == "WN":
                rows.append(x.sigma2 * wn)
            elif comp.kind == "QN":
                rows.append(x.q2 * qn)
            elif comp.kind == "RW":
                rows.append(x.gamma2 * rw)
            elif comp.kind == "DR":
                rows.append(jnp.square(x.mu * self.op.d * dc) * jnp.square(tau) / 16.0)
            elif comp.kind == "OS":
                rows.append(os_chain_wv(x.beta_dt, x.omega, x.sigma2, self.op, self._levels(n_scales)))
            else:
                rows.append(gm_chain_wv(x.beta_dt, x.stationary_variance, self.op, self._levels(n_scales)))
        return jnp.stack(rows)

    def difference_spectrum(self, u, mask=None):
        """The output's first-difference spectrum (cycles per output sample): the D aliased bands of
        ``|H|^2 S_x`` at the internal rate, ``S_d(f) = sum_a |H(v_a)|^2 S_d,int(v_a) sin^2(pi f) /
        (D sin^2(pi v_a))``, ``v_a = (f + a) / D``."""
        if self.op is None:
            return super().difference_spectrum(u, mask)
        comps = [self.internal(c) for c in self.components(u)]
        mask = jnp.ones(len(comps)) if mask is None else mask
        d = self.op.d

        def spectrum(f):
            f = jnp.asarray(f, jnp.float64)
            total = jnp.zeros_like(f)
            sf2 = jnp.square(jnp.sin(jnp.pi * f))
            for a in range(d):
                nu = (f + a) / d
                sn2 = jnp.square(jnp.sin(jnp.pi * nu))
                if a == 0:
                    ratio = jnp.where(f > 0, sf2 / jnp.where(f > 0, sn2, 1.0), float(d * d))
                else:
                    ratio = sf2 / sn2
                s_int = sum(mk * c.difference_spectrum(nu) for mk, c in zip(mask, comps, strict=True))
                total = total + self.op.gain2(nu) * s_int * ratio / d
            return total

        return spectrum


def gm_chain_wv(beta_dt, s0, op: ChainOperator, levels: list[int]) -> Array:
    """The output Haar WV of a stationary GM (internal ``beta_dt = -log(phi)``, stationary variance
    ``s0``) through ``op`` at the levels ``levels`` (see the module docstring)."""
    lh, d, k0 = op.length, op.d, op.k0
    r = jnp.asarray(_autocorr_np(op.h))  # r[n + L - 1], n = -(L-1)..L-1
    n = jnp.arange(-(lh - 1), lh, dtype=jnp.float64)
    direct = beta_dt * (lh - 1) > GM_DIRECT
    # regime 1 (slow GM): c F(rho) + sum w delta, cosh / sinh of at most GM_DIRECT
    b1 = jnp.where(direct, 1e-3, beta_dt)
    c = s0 * jnp.sum(r * jnp.cosh(b1 * n))
    ks = jnp.arange(-(k0 - 1), k0) if k0 > 0 else jnp.arange(0)
    p = jnp.abs(ks)[:, None] * d + n[None, :]  # |k| D + n (gamma_y is even)
    delta = -2.0 * s0 * jnp.sum(jnp.where(p < 0, r[None, :] * jnp.sinh(b1 * jnp.abs(p)), 0.0), axis=1)
    # regime 2 (fast GM): gamma_y(k) for 0 <= k <= K0 directly, then the geometric tail
    b2 = jnp.where(direct, beta_dt, 2.0 * GM_DIRECT)
    kk = jnp.arange(k0 + 1)
    gam = s0 * jnp.sum(r[None, :] * jnp.exp(-b2 * jnp.abs(kk[:, None] * d + n[None, :])), axis=1)
    rho2 = jnp.exp(-b2 * d)
    m = 2.0 ** (jnp.asarray(levels, jnp.float64) - 1.0)
    tau = 2.0 * m
    f_unit = tau * tau * ar1_haar_wv(jnp.exp(-b1 * d), -jnp.expm1(-2.0 * b1 * d), tau, b1 * d)
    return jnp.where(direct, _direct_sum(m, gam, rho2, k0), _closed_form(m, c, f_unit, ks, delta)) / (tau * tau)


def _closed_form(m, c, f_unit, ks, delta):
    """``tau^2`` times the WV of :func:`gm_chain_wv`'s closed form: ``c f_unit`` plus the Haar-weighted
    boundary corrections ``delta`` at the lags ``ks`` (real or complex decay)."""
    return c * f_unit + _haar_weights(m[:, None], ks[None, :]) @ delta


def _direct_sum(m, gam, rho2, k0: int):
    """``tau^2`` times the WV of :func:`gm_chain_wv`'s direct sum: the Haar-weighted output
    autocovariances ``gam`` at lags ``0..k0 - 1`` plus the geometric tail ``gam[k0] rho2^i``
    (``4 k0 + 8`` terms; real or complex decay)."""
    kk = jnp.arange(k0 + 1)
    w_direct = jnp.where(kk == 0, 1.0, 2.0) * _haar_weights(m[:, None], kk[None, :])
    w_direct = jnp.where(kk < k0, w_direct, 0.0)
    i = jnp.arange(4 * k0 + 8)
    w_tail = jnp.where(k0 + i == 0, 1.0, 2.0) * _haar_weights(m[:, None], (k0 + i)[None, :])
    return w_direct @ gam + gam[k0] * (w_tail @ rho2**i)


def os_chain_wv(beta_dt, omega, s0, op: ChainOperator, levels: list[int]) -> Array:
    """The output Haar WV of a damped oscillator (:mod:`sim.imu_models.oscillator`; internal
    ``beta_dt``, ``omega`` rad/sample, variance ``s0``) through ``op`` at ``levels``.

    Its autocovariance is ``Re[A exp(-b |k|)]`` with the complex ``b = beta_dt - i omega`` and
    ``A = s0 (1 - i beta_dt / omega)``: the formulas of :func:`gm_chain_wv` hold term by term with
    complex ``b`` (cosh, sinh and the geometric tail), the AR(1) closed form becoming
    :func:`sim.imu_models.oscillator.unit_haar` at ``rho = exp(-b D)``; the real part is taken at
    the end. The same switch to the direct sum (``beta_dt (L - 1) > GM_DIRECT``) bounds ``|cosh|``."""
    from sim.imu_models.oscillator import unit_haar

    lh, d, k0 = op.length, op.d, op.k0
    r = jnp.asarray(_autocorr_np(op.h))
    n = jnp.arange(-(lh - 1), lh, dtype=jnp.float64)
    amp = s0 * (1.0 - 1j * beta_dt / omega)
    direct = beta_dt * (lh - 1) > GM_DIRECT
    b1 = jnp.where(direct, 1e-3, beta_dt) - 1j * omega
    c = jnp.sum(r * jnp.cosh(b1 * n))
    ks = jnp.arange(-(k0 - 1), k0) if k0 > 0 else jnp.arange(0)
    p = jnp.abs(ks)[:, None] * d + n[None, :]
    delta = -2.0 * jnp.sum(jnp.where(p < 0, r[None, :] * jnp.sinh(b1 * jnp.abs(p)), 0.0), axis=1)
    b2 = jnp.where(direct, beta_dt, 2.0 * GM_DIRECT) - 1j * omega
    kk = jnp.arange(k0 + 1)
    gam = jnp.sum(r[None, :] * jnp.exp(-b2 * jnp.abs(kk[:, None] * d + n[None, :])), axis=1)
    rho2 = jnp.exp(-b2 * d)
    m = 2.0 ** (jnp.asarray(levels, jnp.float64) - 1.0)
    tau = 2.0 * m
    f_unit = tau * tau * unit_haar(jnp.exp(-b1 * d), tau)
    v = jnp.where(direct, _direct_sum(m, gam, rho2, k0), _closed_form(m, c, f_unit, ks, delta))
    return jnp.real(amp * v) / (tau * tau)


def _autocorr_np(h: tuple[float, ...]) -> list[float]:
    lh = len(h)
    return [sum(h[i] * h[i + abs(s)] for i in range(lh - abs(s))) for s in range(-(lh - 1), lh)]


# ---------------------------------------------------------------------------------------------
# fits


def check_scales_syntax(scales: str) -> None:
    """Raise the one-line error of :func:`parse_scales` for a ``"JMIN:JMAX"`` that is not two integers
    (either may be empty); the range itself is checked once the WV's levels are known."""
    parts = scales.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        [int(part) for part in parts if part.strip()]
    except ValueError:
        raise ValueError(f"scales must be JMIN:JMAX (levels, e.g. 3:18), got {scales!r}") from None


def parse_scales(scales, n_levels: int) -> tuple[int, int]:
    """``(jmin, jmax)`` from ``"JMIN:JMAX"`` or a pair, checked against the ``n_levels`` available."""
    if isinstance(scales, str):
        check_scales_syntax(scales)
        parts = scales.split(":")
        jmin = int(parts[0]) if parts[0].strip() else 1
        jmax = int(parts[1]) if parts[1].strip() else n_levels
    else:
        jmin, jmax = scales
    if not (isinstance(jmin, int) and isinstance(jmax, int) and 1 <= jmin <= jmax <= n_levels):
        raise ValueError(
            f"scales {jmin}:{jmax} are not available: expected 1 <= JMIN <= JMAX <= {n_levels} (the WV's levels)"
        )
    return jmin, jmax


def as_operator(chain, freq: float) -> ChainOperator:
    """A :class:`ChainOperator` from a ChainOperator, a :class:`sim.chain.Chain`, or a mapping (a
    ``chain`` block of an IMU spec or of a dataset's truth.json)."""
    if isinstance(chain, ChainOperator):
        return chain
    if isinstance(chain, Chain):
        return ChainOperator.from_chain(chain, freq)
    from sim.chain import parse_chain

    raw = dict(chain)
    raw.pop("decimation", None)
    raw.pop("clipped", None)
    if isinstance(raw.get("filter"), dict):
        raw["filter"] = {k: v for k, v in raw["filter"].items() if k != "length"}
    return ChainOperator.from_chain(parse_chain(raw, "chain"), freq)


def slice_wv(wv: WaveletVariance, jmin: int, jmax: int) -> WaveletVariance:
    """The scales ``2^jmin .. 2^jmax`` of ``wv`` (its levels start at 1)."""
    sl = slice(jmin - 1, jmax)
    cov = None if wv.cov is None else wv.cov[sl, sl]
    return WaveletVariance(
        wv.scales[sl], wv.nu2[sl], wv.ci_low[sl], wv.ci_high[sl], wv.n_coef[sl], cov, wv.n, wv.robust, wv.eff
    )


def chain_layout(model, freq: float, chain=None, first_level: int = 1) -> ChainLayout:
    base = layout_of(model)
    op = None if chain is None else as_operator(chain, freq)
    return ChainLayout(base.kinds, op=op, first_level=first_level)


def prepare(x_or_wv, model, freq, chain, scales, *, robust, eff, levels):
    """The (possibly sliced) WV and the layout of a chain-aware and/or scale-range fit."""
    if isinstance(x_or_wv, WaveletVariance):
        wv = x_or_wv
    else:
        n = jnp.shape(x_or_wv)[0]
        levels = check_levels(int(n), levels)
        wv = wavelet_variance(x_or_wv, robust=robust, eff=eff, levels=levels)
    jmin, jmax = (1, wv.levels) if scales is None else parse_scales(scales, wv.levels)
    layout = chain_layout(model, float(freq), chain, jmin)
    if layout.n_params > jmax - jmin + 1:
        raise ValueError(
            f"model {'+'.join(layout.kinds)} has {layout.n_params} parameters but the scales {jmin}:{jmax} are only "
            f"{jmax - jmin + 1}: a GMWM fit needs at least as many scales as parameters"
        )
    return slice_wv(wv, jmin, jmax), layout


def white_equivalent(kf_gm: dict, freq: float) -> float | None:
    """For a GM whose correlation time is below two sampling intervals (``tau < 2 / freq``): the
    density ``sqrt_q * tau`` (unit/sqrt(Hz)) of the white noise it stands for (its spectrum is flat
    at ``q tau^2`` below 1/(2 pi tau)); None for a slower GM."""
    if kf_gm["tau"] < 2.0 / freq:
        return float(kf_gm["sqrt_q"] * kf_gm["tau"])
    return None


def lag_one(x) -> float:
    """The lag-one autocorrelation of the detrended series: ``x`` minus its 1001-sample moving
    average (the slow part: bias instability, random walk), the README's diagnostic."""
    return float(lag_one_core(x))


def lag_one_core(x) -> Array:
    """:func:`lag_one` as a traceable array (so that a compiled program can return it with the fit)."""
    x = jnp.asarray(x, jnp.float64)
    x = x - jnp.mean(x)
    w = min(1001, max(3, x.shape[0] // 10) | 1)
    cs = jnp.concatenate([jnp.zeros(1), jnp.cumsum(x)])
    ma = (cs[w:] - cs[:-w]) / w  # the moving average by a prefix sum: O(N)
    r = x[w // 2 : w // 2 + ma.shape[0]] - ma
    r = r - jnp.mean(r)
    return jnp.sum(r[1:] * r[:-1]) / jnp.sum(r * r)


def output_filter_note(rho1: float, n: int, chained: bool = False) -> str | None:
    """A sentence when the lag-one autocorrelation is far from what white-plus-slow noise gives;
    ``chained``: the fit (or every candidate of a selection) already went through a declared chain,
    so the sentence says so instead of advising ``--chain``."""
    se = 1.0 / math.sqrt(max(n, 1))
    if abs(rho1) > max(0.05, 5 * se):
        if chained:
            return (
                f"the lag-one autocorrelation of the detrended data is {rho1:.3f}: "
                "the fit takes the declared chain into account"
            )
        return (
            f"the lag-one autocorrelation of the detrended data is {rho1:.3f} (none is expected of white noise): "
            "this points to an output filter (averaging longer than the output interval); fit with --chain, "
            "or drop the first scales with --scales"
        )
    return None


def load_chain(spec: str, channel: str | None):
    """The chain of ``channel`` from an IMU spec file, a library grade, or a dataset's truth.json."""
    import json
    from pathlib import Path

    from sim.imu_spec import CHANNELS, load_spec

    path = Path(spec)
    if path.is_dir():
        path = path / "truth.json"
    if path.name.endswith("truth.json") or (
        path.suffix == ".json" and path.is_file() and "channels" in json.loads(path.read_text())
    ):
        if not path.is_file():
            raise ValueError(f"--chain {spec}: no such truth file")
        channels = json.loads(path.read_text()).get("channels", {})
        with_chain = sorted(k for k, v in channels.items() if isinstance(v, dict) and "chain" in v)
        if channel not in channels or "chain" not in channels[channel]:
            raise ValueError(
                f"--chain {spec}: channel {channel!r} has no chain; channels with one: "
                f"{', '.join(with_chain) or 'none'} (choose with --column)"
            )
        return channels[channel]["chain"]
    imu = load_spec(spec)
    if channel not in CHANNELS:
        raise ValueError(
            f"--chain {spec}: the column {channel!r} is not a channel name; expected one of "
            f"{', '.join(CHANNELS)} (choose with --column)"
        )
    chain = imu.channel(channel).chain
    if chain is None:
        raise ValueError(f"--chain {spec}: channel {channel} of IMU {imu.name!r} has no chain")
    return chain


def honest_notes(obj: dict, freq: float, rho1: float | None, n: int) -> dict:
    """Add to a fit's JSON object, only where there is something to say (so that the object of an
    ordinary fit keeps its keys): per GM faster than two sampling intervals its ``white_equivalent``
    (density ``sqrt_q tau``, unit/sqrt(Hz)); ``lag_one`` and ``notes`` (sentences for the summary)."""
    notes = []
    for c in obj["components"]:
        if c["kind"] != "GM" or c.get("at_boundary"):
            continue
        eq = white_equivalent(c["kf"], freq)
        if eq is not None:
            c["white_equivalent"] = {"sqrt_q": eq, "unit": "◇/√Hz"}
            notes.append(
                f"GM with tau = {c['kf']['tau']:.3g} s < 2 sampling intervals ({2 / freq:.3g} s) is white noise in "
                f"disguise: equivalent WN density sqrt_q * tau = {eq:.4e} ◇/√Hz; the data cannot tell it from WN "
                "(or from an output filter's smoothing of WN)"
            )
    if rho1 is not None:
        note = output_filter_note(rho1, n, chained="chain" in obj)
        if note or "chain" in obj:
            obj["lag_one"] = rho1
        if note:
            notes.append(note)
    if notes:
        obj["notes"] = notes
    return obj
