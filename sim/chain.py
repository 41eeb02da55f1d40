"""The IMU signal chain: internal sampling, a digital filter, decimation, rounding and saturation.

A real MEMS IMU does not output its sensing element's noise sampled at the output rate. It samples
internally at ``internal_freq`` (Hz), filters digitally, keeps every ``D``-th filtered sample
(``D = internal_freq / freq``, an integer), saturates at its range and rounds to its LSB::

    x_i        the noise processes at the internal rate (their exact discrete formulas at internal_freq)
    v_i      = sum_l h_l x_{i-l}             (FIR: boxcar, Bartlett) or the biquad cascade (Butterworth)
    y_k      = s_k + v_{i_k},  i_k = i_0 + k D   (s_k the true signal at the output rate)
    out_k    = LSB * round(clip(y_k, -range, range) / LSB)

Filters (``filter.kind``):

- ``boxcar``, ``taps`` N: ``h_l = 1/N``, l = 0..N-1 (an N-sample moving average).
- ``bartlett``, ``taps`` N: two boxcars of N in cascade, the triangle of length 2N - 1
  (``H_B(f) = H_A(f)^2``, the averaging filter of the ADIS1640x data sheets).
- ``butterworth``, ``order`` n and ``cutoff`` f_c (Hz, below the internal Nyquist frequency): the
  analog prototype's poles ``s_k = W_c exp(i pi (2k + n + 1) / (2n))`` with the prewarped
  ``W_c = 2 f_s tan(pi f_c / f_s)``, mapped exactly by the bilinear transform
  ``z = (2 f_s + s) / (2 f_s - s)``, as a cascade of biquads (one first-order section for odd n)
  with their n zeros at z = -1 and unit gain at DC. Coefficients are computed in JAX; each section
  runs by ``lax.scan``. For the estimator its impulse response is truncated where the remaining
  absolute sum falls below ``IIR_TOL`` of the whole.
- ``none``: no filter (decimation, rounding and saturation only).

The filter acts on the noise; the true signal is added at the output rate (a filter of unit DC
gain passes a static or slowly moving signal unchanged: exact for the static scenes, an
approximation for motion within the filter's passband). Every output sample sees a fully warmed
filter: ``(n - 1) D + L`` internal samples are drawn for ``n`` outputs (``L`` the filter length,
or the truncated IIR length used as warm-up).

Saturation clips at ``+/- range`` and the clipped samples are counted (``truth.json``); rounding is
a nonlinear, mostly white error of about ``LSB^2 / 12`` when the noise spans several LSB, not
the seed's QN process (which is the quantization of an integrated output).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp

from .chain_draw import block_noise, usable
from .imu_models import x64  # noqa: F401  (float64 before any array is made)

FILTERS = ("none", "boxcar", "bartlett", "butterworth")
IIR_TOL = 1e-12
"""An IIR filter's impulse response is truncated where ``sum_{l >= L} |h_l| <= IIR_TOL sum |h_l|``."""
MAX_TAPS = 4096
MAX_ORDER = 12
_DOC = {"source", "note", "notes", "datasheet", "sources"}


def _num(value, where: str, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{where}: must be > 0, got {value!r}")
    return float(value)


def _int(value, where: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where}: expected an integer in {lo}..{hi}, got {value!r}")
    return int(value)


def butterworth_sos(order: int, cutoff, fs) -> tuple[jax.Array, jax.Array]:
    """``(b, a)``, each ``(S, 3)``: the biquad sections of the digital Butterworth low-pass of
    ``order`` with ``cutoff`` Hz at ``fs`` Hz, by the bilinear transform with prewarping (see the
    module docstring). A first-order section has ``b = [g, g, 0]``, ``a = [1, -z, 0]``."""
    wc = 2.0 * fs * jnp.tan(jnp.pi * cutoff / fs)
    bs, as_ = [], []
    for k in range(order // 2):
        s = wc * jnp.exp(1j * jnp.pi * (2 * k + order + 1) / (2 * order))
        z = (2.0 * fs + s) / (2.0 * fs - s)
        a1, a2 = -2.0 * jnp.real(z), jnp.abs(z) ** 2
        g = (1.0 + a1 + a2) / 4.0
        bs.append(jnp.stack([g, 2.0 * g, g]))
        as_.append(jnp.stack([jnp.ones_like(a1), a1, a2]))
    if order % 2:
        z = (2.0 * fs - wc) / (2.0 * fs + wc)
        g = (1.0 - z) / 2.0
        bs.append(jnp.stack([g, g, jnp.zeros_like(g)]))
        as_.append(jnp.stack([jnp.ones_like(z), -z, jnp.zeros_like(z)]))
    return jnp.stack(bs), jnp.stack(as_)


def sosfilt(b: jax.Array, a: jax.Array, x: jax.Array) -> jax.Array:
    """The cascade of biquads ``(b, a)`` applied to ``x`` from rest (transposed direct form II,
    one ``lax.scan`` over the samples for all sections)."""

    def step(state, xi):
        outs = []
        new = []
        v = xi
        for s in range(b.shape[0]):
            z1, z2 = state[s]
            y = b[s, 0] * v + z1
            new.append(jnp.stack([b[s, 1] * v - a[s, 1] * y + z2, b[s, 2] * v - a[s, 2] * y]))
            v = y
        outs = v
        return jnp.stack(new), outs

    _, y = jax.lax.scan(step, jnp.zeros((b.shape[0], 2), x.dtype), x)
    return y


@dataclass(frozen=True)
class Chain:
    """One sensor's signal chain (see the module docstring). Hashable: a static argument of jit."""

    internal_freq: float
    filter: str = "none"
    taps: int = 1
    order: int = 0
    cutoff: float = 0.0
    lsb: float | None = None
    range: float | None = None

    @property
    def is_fir(self) -> bool:
        return self.filter != "butterworth"

    def decimation(self, freq: float) -> int:
        """``D = internal_freq / freq``; an error unless it is an integer >= 1."""
        ratio = self.internal_freq / float(freq)
        d = round(ratio)
        if ratio < 1:
            raise ValueError(
                f"chain: internal_freq {self.internal_freq:g} Hz is below the output rate freq {float(freq):g} Hz; "
                "the internal rate must be an integer multiple of the output rate"
            )
        if d < 1 or abs(ratio - d) > 1e-9 * ratio:
            lo, hi = max(math.floor(ratio), 1), math.ceil(ratio)
            raise ValueError(
                f"chain: the decimation internal_freq / freq = {self.internal_freq:g} / {float(freq):g} = {ratio:.6g} "
                f"is not an integer >= 1; the output rate must divide the internal rate (e.g. "
                f"{self.internal_freq / hi:g} or {self.internal_freq / lo:g} Hz)"
            )
        return int(d)

    def sos(self) -> tuple[jax.Array, jax.Array]:
        return butterworth_sos(self.order, self.cutoff, self.internal_freq)

    def impulse(self) -> jax.Array:
        """``h``: exact for the FIR filters, truncated at ``IIR_TOL`` (absolute tail) for Butterworth."""
        if self.filter in ("none", "boxcar"):
            n = 1 if self.filter == "none" else self.taps
            return jnp.full(n, 1.0 / n)
        if self.filter == "bartlett":
            box = jnp.full(self.taps, 1.0 / self.taps)
            return jnp.convolve(box, box)
        return _iir_impulse(self.order, self.cutoff, self.internal_freq)

    def gain2(self, nu) -> jax.Array:
        """``|H(exp(2 pi i nu))|^2`` at ``nu`` cycles per internal sample (exact, IIR included)."""
        nu = jnp.asarray(nu, jnp.float64)
        if self.filter == "none":
            return jnp.ones_like(nu)
        if self.filter in ("boxcar", "bartlett"):
            # |sin(pi N nu) / (N sin(pi nu))|^2 (squared again for Bartlett), 1 at nu = 0
            s = jnp.sin(jnp.pi * nu)
            safe = jnp.where(jnp.abs(s) > 1e-300, s, 1.0)
            r = jnp.where(jnp.abs(s) > 1e-300, jnp.sin(jnp.pi * self.taps * nu) / (self.taps * safe), 1.0)
            return r**2 if self.filter == "boxcar" else r**4
        b, a = self.sos()
        z = jnp.exp(-2j * jnp.pi * nu)
        out = jnp.ones_like(nu)
        for s in range(b.shape[0]):
            num = b[s, 0] + b[s, 1] * z + b[s, 2] * z * z
            den = a[s, 0] + a[s, 1] * z + a[s, 2] * z * z
            out = out * jnp.abs(num / den) ** 2
        return out

    def length(self) -> int:
        return int(self.impulse().shape[0])

    def check_signal(self, scale: float, where: str) -> None:
        """A range below the signal's own scale (its largest true value) is an error."""
        if self.range is not None and not scale < self.range:
            raise ValueError(
                f"{where}: chain range {self.range:g} is not above the signal's scale "
                f"max|true value| = {scale:g}: every sample would be clipped (the range must exceed it)"
            )

    def to_dict(self, freq: float | None = None) -> dict:
        out: dict = {"internal_freq": self.internal_freq, "filter": {"kind": self.filter}}
        if self.filter in ("boxcar", "bartlett"):
            out["filter"]["taps"] = self.taps
        if self.filter == "butterworth":
            out["filter"] |= {"order": self.order, "cutoff": self.cutoff}
        out["filter"]["length"] = self.length()
        out["lsb"] = self.lsb
        out["range"] = self.range
        if freq is not None:
            out["decimation"] = self.decimation(freq)
        return out


def _iir_impulse(order: int, cutoff: float, fs: float) -> jax.Array:
    b, a = butterworth_sos(order, cutoff, fs)
    # pole radius -> a length where |h| has surely decayed below the tolerance, then trimmed
    r = 0.0
    for s in range(a.shape[0]):
        roots = jnp.roots(a[s][: 3 if float(a[s, 2]) != 0.0 else 2])
        r = max(r, float(jnp.max(jnp.abs(roots))))
    cap = int(min(max(4 * math.log(IIR_TOL) / math.log(max(r, 1e-3)), 64), 10**6)) + 64
    h = sosfilt(b, a, jnp.zeros(cap).at[0].set(1.0))
    tail = jnp.cumsum(jnp.abs(h)[::-1])[::-1]  # tail[l] = sum_{i >= l} |h_i|
    length = int(jnp.argmax(tail <= IIR_TOL * tail[0]))
    return h[: max(length, 1)]


def parse_chain(raw, where: str) -> Chain:
    """A ``chain`` block of an IMU specification; errors name the bad entry and its limit."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where}: expected an object with internal_freq, filter, lsb, range; got {raw!r}")
    known = {"internal_freq", "filter", "lsb", "range"} | _DOC
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; expected some of {', '.join(sorted(known))}")
    if "internal_freq" not in raw:
        raise ValueError(f"{where}: a chain needs internal_freq (Hz), the sensor's internal sampling rate")
    fs = _num(raw["internal_freq"], f"{where}.internal_freq (Hz)")
    filt = raw.get("filter", {"kind": "none"})
    if isinstance(filt, str):
        filt = {"kind": filt}
    if not isinstance(filt, Mapping) or "kind" not in filt:
        raise ValueError(f"{where}.filter: expected an object with a 'kind' (one of {', '.join(FILTERS)}), got {filt!r}")
    kind = str(filt["kind"]).lower()
    if kind not in FILTERS:
        raise ValueError(f"{where}.filter.kind: unknown filter {filt['kind']!r}; expected one of {', '.join(FILTERS)}")
    fkeys = {"none": set(), "boxcar": {"taps"}, "bartlett": {"taps"}, "butterworth": {"order", "cutoff"}}[kind]
    given = set(filt) - {"kind"} - _DOC
    if given != fkeys:
        raise ValueError(f"{where}.filter: a {kind} filter takes {sorted(fkeys)}, got {sorted(given)}")
    taps, order, cutoff = 1, 0, 0.0
    if kind in ("boxcar", "bartlett"):
        taps = _int(filt["taps"], f"{where}.filter.taps", 1, MAX_TAPS)
    if kind == "butterworth":
        order = _int(filt["order"], f"{where}.filter.order", 1, MAX_ORDER)
        cutoff = _num(filt["cutoff"], f"{where}.filter.cutoff (Hz)")
        if not cutoff < fs / 2:
            raise ValueError(
                f"{where}.filter.cutoff: {cutoff:g} Hz is not below the internal Nyquist frequency "
                f"internal_freq / 2 = {fs / 2:g} Hz"
            )
    lsb = raw.get("lsb")
    if lsb is not None:
        if isinstance(lsb, bool) or not isinstance(lsb, int | float) or not (math.isfinite(lsb) and lsb > 0):
            raise ValueError(f"{where}.lsb: the output step must be a finite number > 0 (signal unit), got {lsb!r}")
        lsb = float(lsb)
    rng = raw.get("range")
    if rng is not None:
        if isinstance(rng, bool) or not isinstance(rng, int | float) or not (math.isfinite(rng) and rng > 0):
            raise ValueError(f"{where}.range: the full scale must be a finite number > 0 (signal unit), got {rng!r}")
        rng = float(rng)
        if lsb is not None and not rng >= lsb:
            raise ValueError(f"{where}.range: {rng:g} is below one LSB ({lsb:g})")
    return Chain(internal_freq=fs, filter=kind, taps=taps, order=order, cutoff=cutoff, lsb=lsb, range=rng)


# ---------------------------------------------------------------------------------------------
# simulation


def internal_samples(chain: Chain, n: int, d: int) -> int:
    """Internal samples drawn for ``n`` outputs: ``(n - 1) D + L`` (a fully warmed filter)."""
    return (n - 1) * d + chain.length()


def apply_chain(chain: Chain, x_int: jax.Array, n: int, d: int, signal=None) -> tuple[jax.Array, jax.Array]:
    """Filter the internal-rate noise ``x_int``, decimate to ``n`` outputs, add ``signal`` (``n`` or
    scalar), saturate and round; returns ``(out, clipped)``, clipped the number of saturated samples."""
    length = chain.length()
    if chain.filter == "none":
        v = x_int[length - 1 :: d][:n]
    elif chain.is_fir:
        h = chain.impulse()
        v = jnp.convolve(x_int, h, mode="valid")[::d][:n]  # v_k = sum_l h_l x_{L-1+kD-l}
    else:
        b, a = chain.sos()
        v = sosfilt(b, a, x_int)[length - 1 :: d][:n]
    y = v if signal is None else v + signal
    clipped = jnp.zeros((), jnp.int64)
    if chain.range is not None:
        clipped = jnp.sum(jnp.abs(y) > chain.range)
        y = jnp.clip(y, -chain.range, chain.range)
    if chain.lsb is not None:
        y = chain.lsb * jnp.round(y / chain.lsb)
    return y, clipped


def finish(v: jax.Array, signal, lsb, rng) -> tuple[jax.Array, jax.Array]:
    """Add the true ``signal``, saturate at ``rng`` and round to ``lsb`` (each skipped when None)."""
    y = v if signal is None else v + signal
    clipped = jnp.zeros((), jnp.int64)
    if rng is not None:
        clipped = jnp.sum(jnp.abs(y) > rng)
        y = jnp.clip(y, -rng, rng)
    if lsb is not None:
        y = lsb * jnp.round(y / lsb)
    return y, clipped


@eqx.filter_jit
def _draw_channel(model, chain: Chain, key, n: int, d: int, signal, lsb=None, rng=None):
    """One channel through its chain. ``lsb`` and ``rng`` are traced (not part of the static
    ``chain``), so that channels that differ only in them (gyro and accelerometer) share one compile.
    An FIR chain of known kinds is drawn block by block from its exact law (:mod:`sim.chain_draw`),
    any other sample by sample at the internal rate."""
    if usable(model, chain, d):
        v = block_noise(model, chain.impulse(), d, n, key)
        return finish(v, signal, lsb, rng)
    n_int = internal_samples(chain, n, d)
    x = model.simulate(key, n_int) if model is not None else jnp.zeros(n_int)
    v, _ = apply_chain(dataclasses.replace(chain, lsb=None, range=None), x, n, d)
    return finish(v, signal, lsb, rng)


def draw_channel_literal(model, chain: Chain, key, n: int, d: int, signal=None):
    """The sample-by-sample path (noise at the internal rate, then :func:`apply_chain`): the
    reference that the block path of :mod:`sim.chain_draw` reproduces in law."""
    n_int = internal_samples(chain, n, d)
    x = model.simulate(key, n_int) if model is not None else jnp.zeros(n_int)
    return apply_chain(chain, x, n, d, signal)


def draw_chain(spec, freq: float, n: int, key, *, imu: int = 0, signal=None):
    """The six channels of IMU ``imu`` through their chains: ``(data (6, n), clipped (6,))``.

    Channel ``c`` draws from ``fold_in(fold_in(key, imu), c)`` like :func:`sim.noise.draw_noise`; a
    channel without a chain is drawn exactly as there (its model at ``freq``). With a chain the
    model is the same KF table discretised at ``internal_freq``."""
    from .imu_spec import CHANNELS
    from .noise import draw_noise

    base = jax.random.fold_in(key, imu)
    rows, clipped = [], []
    plain = None
    sig = None if signal is None else jnp.asarray(signal, jnp.float64)
    for c, name in enumerate(CHANNELS):
        ch = spec.channel(name)
        s_c = None if sig is None else (sig[:, c] if sig.shape[0] == n else sig[0, c])
        if ch.chain is None:
            if plain is None:
                plain = draw_noise(spec, freq, n, key, imu=imu, signal=signal)
            rows.append(plain[c])
            clipped.append(0)
            continue
        d = ch.chain.decimation(freq)
        model = ch.noise_model(ch.chain.internal_freq)
        bare = dataclasses.replace(ch.chain, lsb=None, range=None)
        lsb, rng = (None if v is None else jnp.asarray(v, jnp.float64) for v in (ch.chain.lsb, ch.chain.range))
        out, k = _draw_channel(model, bare, jax.random.fold_in(base, c), int(n), d, s_c, lsb, rng)
        rows.append(out)
        clipped.append(int(k))
    return jnp.stack(rows), clipped
