"""The selection study's detectability: the CRLB oracle test's z and power, against closed forms and a Monte Carlo."""

import math

import jax
import jax.numpy as jnp
import pytest

from estimator.criteria import price
from validation.study_selection import detectability, detection_power


def test_white_noise_z_is_the_closed_form():
    """WN alone: SD(log sigma2) = 2 x the CRLB rel. SD of sqrt_q = 2 sqrt(1 / (2 (M - 1))), M = N - 1,
    so z = sqrt((N - 2) / 2); with z >> sqrt(c) the term is always kept."""
    ((kind, z, power),) = detectability("WN", [{"sqrt_q": 2.0}], 1024, 2.0)
    assert kind == "WN" and z == pytest.approx(math.sqrt(1022 / 2), rel=1e-9) and power == pytest.approx(1.0)


def test_power_is_the_noncentral_chi_square_tail():
    """power = P((Z + z)^2 > c p_k), Z ~ N(0, 1): the formula against 200,000 draws (SE < 0.12%), per term of
    WN+GM+RW with a weak RW (a one-parameter term with z near sqrt(c), and a two-parameter GM)."""
    n = 2**14
    kf = [{"sqrt_q": 2e-3}, {"sqrt_q": 2e-3, "tau": 2.0}, {"sqrt_q": 1e-3}]
    c = price("hq", n)
    terms = detectability("WN+GM+RW", kf, n, c)
    assert [k for k, _, _ in terms] == ["WN", "GM", "RW"]
    draws = jax.random.normal(jax.random.key(0), (200_000,))
    for kind, z, power in terms:
        p_k = 2 if kind == "GM" else 1
        mc = float(jnp.mean((draws + z) ** 2 > c * p_k))
        assert power == pytest.approx(mc, abs=4 * math.sqrt(max(mc * (1 - mc), 1e-4) / draws.size) + 1e-9), kind
    rw = terms[2]
    assert 0.05 < rw[2] < 0.95  # a case in between, where the formula matters
    assert detection_power("WN+GM+RW", kf, n, c) == (min(t[2] for t in terms), min(terms, key=lambda t: t[2])[0])
