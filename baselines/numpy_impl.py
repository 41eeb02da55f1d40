"""Plain numpy versions: the noise simulator (with the usual Python loop for the AR(1)) and the
prefix-sum Haar wavelet variance."""

from __future__ import annotations

import numpy as np


def simulate_model(
    seed: int, n: int, sigma2: float, q2: float, phi: float, gm_sigma2: float, gamma2: float, mu: float
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.sqrt(sigma2) * rng.standard_normal(n)
    y = rng.random(n + 1)
    x += np.sqrt(12 * q2) * np.diff(y)
    eta = np.sqrt(gm_sigma2) * rng.standard_normal(n)
    gm = np.empty(n)
    gm[0] = np.sqrt(gm_sigma2 / (1 - phi * phi)) * eta[0] / np.sqrt(gm_sigma2)
    for k in range(1, n):  # the loop a user writes (or lfilter, which needs scipy)
        gm[k] = phi * gm[k - 1] + eta[k]
    x += gm
    x[1:] += np.cumsum(np.sqrt(gamma2) * rng.standard_normal(n - 1))
    x += mu * np.arange(n)
    return x


def haar_wv_prefix(x: np.ndarray, levels: int, centre: bool = True) -> np.ndarray:
    """Haar MODWT WV from one prefix sum: W = (C[t+tau] - 2 C[t+m] + C[t]) / tau."""
    x = np.asarray(x, dtype=np.float64)
    if centre:
        x = x - x.mean()
    c = np.concatenate([[0.0], np.cumsum(x)])
    n = x.size
    out = np.empty(levels)
    for j in range(1, levels + 1):
        tau, m = 2**j, 2 ** (j - 1)
        w = (c[tau:] - 2 * c[m : n + 1 - m] + c[: n + 1 - tau]) / tau
        out[j - 1] = np.mean(w * w)
    return out


def haar_wv_prefix_list(x, levels: int, centre: bool = True) -> list[float]:
    """``haar_wv_prefix`` on any array-like (a JAX array too), as plain floats."""
    return [float(v) for v in haar_wv_prefix(np.asarray(x), levels, centre)]


def oadev_octaves(x, levels: int):
    """AllanTools' overlapping Allan deviation at the octave scales 2^1..2^levels."""
    import allantools

    taus = 2.0 ** np.arange(1, levels + 1)
    return allantools.oadev(np.asarray(x), rate=1.0, data_type="freq", taus=taus)


def stream_sum(x) -> float:
    """``sum(x)`` by numpy: one streaming read of the array, the memory-bandwidth floor of any
    estimator that must look at every sample (validation/bench_wv.py)."""
    return float(np.sum(x))
