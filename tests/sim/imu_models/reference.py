"""Independent 60-digit references: the Haar wavelet variance from explicit double sums of the
filter against each process's covariance, with mpmath."""

import mpmath as mp

mp.mp.dps = 60


def haar_filter(tau: int):
    m = tau // 2
    return [mp.mpf(-1) / tau] * m + [mp.mpf(1) / tau] * m


def wv_from_cov(tau: int, cov) -> mp.mpf:
    """sum_{l,l'} h_l h_l' Cov(x_l, x_l') for the level-j Haar filter of width tau."""
    h = haar_filter(tau)
    return mp.fsum(h[i] * h[k] * cov(i, k) for i in range(tau) for k in range(tau))


def ar1_closed_form(phi, sigma2, tau) -> mp.mpf:
    """The closed form under test, evaluated at 60 digits (cancellation is harmless there)."""
    phi, sigma2 = mp.mpf(phi), mp.mpf(sigma2)
    m = mp.mpf(tau) / 2
    num = m - 3 * phi - m * phi**2 + 4 * phi ** (m + 1) - phi ** (2 * m + 1)
    return 2 * sigma2 * num / (mp.mpf(tau) ** 2 * (1 - phi) ** 2 * (1 - phi**2))
