"""The Allan-variance slope fit (IEEE Std 952-1997, Annex C style), the method users otherwise pick,
with AllanTools computing the overlapping Allan deviation. Benchmark baseline only.

Reading of the log-log Allan deviation sigma(T) of a rate signal (T in seconds):

- angle random walk: on the -1/2 slope segment ``sigma(T) = N / sqrt(T)``, so N is the value of the
  -1/2 line at T = 1 s;
- rate random walk: on the +1/2 slope segment ``sigma(T) = K sqrt(T / 3)``, so K is the value of the
  +1/2 line at T = 3 s;
- bias instability: the flat minimum, ``B = min sigma / 0.664`` (the flicker-floor constant
  ``sqrt(2 ln 2 / pi)``), at ``T_min``.

Each line goes through the point of the curve whose local log-log slope is closest to the line's
slope (the -1/2 line among the points before the minimum, the +1/2 line among those after it), the
reading used by most Allan-variance scripts. The local slope at T_i is the secant over one octave
on either side (two octaves in all), which smooths the scatter of neighbouring, strongly correlated
overlapping estimates.

Conversion to the Kalman-filter table of the testbed (``sim.imu_models``):

- WN ``sqrt_q = N`` [◇/√Hz] and RW ``sqrt_q = K`` [◇/√s] (the same densities);
- GM: a first-order Gauss-Markov process of stationary standard deviation sigma_b and correlation
  time tau has the Allan variance (x = T / tau)

      sigma^2(T) = sigma_b^2 (2 / x) [1 - (3 - 4 exp(-x) + exp(-2 x)) / (2 x)],

  whose maximum is ``sigma_max = GM_PEAK_RATIO sigma_b`` (0.6174) at ``T = GM_PEAK_T tau``
  (1.8926). The convention here identifies the flat minimum of the total curve with that peak:
  ``sigma_b = min sigma / 0.6174 = 0.664 B / 0.6174`` and ``tau = T_min / 1.8926``; then
  ``sqrt_q = sigma_b sqrt(2 / tau)`` (the stationary variance of the GM is ``q tau / 2``).

The convention is the usual one and its weakness is the point of the benchmark: in a WN+GM+RW
curve the minimum sits where the decaying GM and WN meet the rising RW, well after the GM peak, so
tau (and with it sqrt_q) comes out biased whatever the recording length.
"""

from __future__ import annotations

import math

import numpy as np

FLICKER_FLOOR = 0.664
"""``sqrt(2 ln 2 / pi)``: Allan deviation of the flicker floor per unit bias instability B."""
GM_PEAK_RATIO = 0.6174
"""Maximum Allan deviation of a GM process per unit stationary sigma_b."""
GM_PEAK_T = 1.8926
"""Averaging time of that maximum per unit correlation time."""


def gm_allan_variance(t, sigma_b: float, tau: float):
    """The closed-form Allan variance of a continuous GM process (formula in the module docstring)."""
    x = np.asarray(t, dtype=np.float64) / tau
    # The bracket cancels to O(x) as x -> 0: accurate for x above ~1e-4, where every use lies.
    bracket = 1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x)
    return sigma_b**2 * (2.0 / x) * bracket


def gm_from_minimum(sigma_min: float, t_min: float) -> dict[str, float]:
    """GM KF parameters from the Allan minimum (its value and location), by the peak convention."""
    sigma_b = sigma_min / GM_PEAK_RATIO
    tau = t_min / GM_PEAK_T
    return {"sqrt_q": sigma_b * math.sqrt(2.0 / tau), "tau": tau, "sigma_b": sigma_b, "B": sigma_min / FLICKER_FLOOR}


def analysis_taus(n: int, per_octave: int = 4, max_fraction: float = 0.125) -> np.ndarray:
    """Averaging times (samples) ``2^(k / per_octave)``, from 1 up to ``max_fraction N``: beyond N/8
    an overlapping estimate rests on fewer than ~8 independent averages."""
    top = math.floor(per_octave * math.log2(max(max_fraction * n, 2.0)))
    return np.unique(np.round(2.0 ** (np.arange(top + 1) / per_octave)))


def allan_slope_fit(x, freq: float, per_octave: int = 4) -> dict[str, float]:
    """The slope fit of the module docstring on a rate series ``x`` sampled at ``freq`` Hz: N, K, B,
    T_min and the KF parameters (``wn_sqrt_q``, ``gm_sqrt_q``, ``gm_tau``, ``rw_sqrt_q``)."""
    import allantools

    x = np.asarray(x, dtype=np.float64)
    taus = analysis_taus(x.size, per_octave)
    t, adev, _, _ = allantools.oadev(x, rate=freq, data_type="freq", taus=taus / freq)
    lt, la = np.log(t), np.log(adev)
    # Secant from T/2 to 2T (the nearest analysed times); NaN where the octave leaves the curve.
    lo = np.abs(lt[None, :] - (lt[:, None] - math.log(2.0))).argmin(axis=1)
    hi = np.abs(lt[None, :] - (lt[:, None] + math.log(2.0))).argmin(axis=1)
    inside = (lt - math.log(2.0) >= lt[0] - 0.1) & (lt + math.log(2.0) <= lt[-1] + 0.1) & (hi > lo)
    slope = np.where(inside, (la[hi] - la[lo]) / np.where(hi > lo, lt[hi] - lt[lo], 1.0), np.nan)
    i_min = int(np.argmin(adev))
    sigma_min, t_min = float(adev[i_min]), float(t[i_min])

    def closest(target: float, lo: int, hi: int) -> int:
        idx = np.arange(t.size)[lo:hi]
        s = slope[lo:hi]
        ok = np.isfinite(s)
        if not ok.any():  # no slope estimate on that side: the end point of the curve
            return lo if target < 0 else hi - 1
        return int(idx[ok][np.argmin(np.abs(s[ok] - target))])

    i_n = closest(-0.5, 0, i_min + 1)
    i_k = closest(0.5, i_min, t.size)
    n_arw = float(adev[i_n] * math.sqrt(t[i_n]))  # -1/2 line at T = 1 s
    k_rrw = float(adev[i_k] * math.sqrt(3.0 / t[i_k]))  # +1/2 line at T = 3 s
    gm = gm_from_minimum(sigma_min, t_min)
    return {
        "N": n_arw,
        "K": k_rrw,
        "B": gm["B"],
        "sigma_min": sigma_min,
        "T_min": t_min,
        "wn_sqrt_q": n_arw,
        "gm_sqrt_q": gm["sqrt_q"],
        "gm_tau": gm["tau"],
        "rw_sqrt_q": k_rrw,
    }


def allan_fit_kf(x, freq: float) -> list[dict[str, float]]:
    """The slope fit as the WN+GM+RW KF table (plain floats), in the order the GMWM fit reports it:
    ``[{"sqrt_q": N}, {"sqrt_q": ..., "tau": ...}, {"sqrt_q": K}]``. ``x``: any array-like (a JAX
    array too)."""
    r = allan_slope_fit(x, freq)
    return [{"sqrt_q": r["wn_sqrt_q"]}, {"sqrt_q": r["gm_sqrt_q"], "tau": r["gm_tau"]}, {"sqrt_q": r["rw_sqrt_q"]}]
