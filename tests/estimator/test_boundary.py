"""Intervals at the boundary (estimator/boundary.py): the Feldman-Cousins set of a constrained
Gaussian mean against its known values and a Monte Carlo of its coverage, and a fit whose random
walk is driven to zero getting the one-sided [0, upper]."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from estimator import asymptotic_intervals, fit
from estimator.boundary import fc_amplitude_interval, fc_interval
from estimator.report import interval_text
from sim.imu_models import NoiseModel


def test_fc_interval_known_values():
    """Feldman & Cousins (1998), Table X (95% CL, Gaussian with boundary at zero): x = 0 gives
    [0, 1.96], x = -1 [0, 1.10], x = 1 [0, 2.96], x = 2 [0.35, 3.96], x = 3 [1.14, 4.96]."""
    lo, hi = fc_interval(jnp.asarray([0.0, -1.0, 1.0, 2.0, 3.0]))
    assert jnp.allclose(lo, jnp.asarray([0.0, 0.0, 0.0, 0.35, 1.14]), atol=0.011)
    assert jnp.allclose(hi, jnp.asarray([1.96, 1.10, 2.96, 3.96, 4.96]), atol=0.011)


def test_fc_coverage_monte_carlo():
    """Coverage of the set for x ~ N(m, 1) at m = 0 (the boundary itself), 0.5, 1, 2, 4: 95% within
    4 binomial SE (R = 4000: SE 0.34%)."""
    reps = 4000
    for m in (0.0, 0.5, 1.0, 2.0, 4.0):
        x = m + jax.random.normal(jax.random.key(int(10 * m)), (reps,))
        lo, hi = jax.vmap(fc_interval)(x)
        rate = float(jnp.mean((lo <= m) & (m <= hi)))
        assert abs(rate - 0.95) < 4 * math.sqrt(0.95 * 0.05 / reps), (m, rate)


def test_varying_variance_set_is_tested_with_each_hypothesis_own_se():
    """With s(a)^2 = 1 + a^2 / 4 the set's ends solve the test at their own SE: at the upper end U,
    (z - U) / s(U) = -1.96 for a large z (far from the boundary, c = chi2_1 quantile)."""
    z = 40.0
    lo, hi = fc_amplitude_interval(jnp.asarray(z), lambda a: 1.0 + jnp.square(a) / 16.0)
    s_hi, s_lo = math.sqrt(1 + float(hi) ** 2 / 16), math.sqrt(1 + float(lo) ** 2 / 16)
    assert abs((z - float(hi)) / s_hi + 1.96) < 1e-3
    assert abs((z - float(lo)) / s_lo - 1.96) < 1e-3


def test_boundary_fit_gets_one_sided_interval():
    """A WN+RW fit whose random walk is at its boundary (seed 1 of a series with a random walk far
    below the white noise): the RW gets [0, upper] with upper above the truth's order, printed as
    '[0, ...]', and the white noise keeps its two-sided log-scale interval."""
    freq = 100.0
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-5}], freq)
    res = fit(model.simulate(jax.random.key(1), 2**15), "WN+RW", freq)
    assert bool(res.at_boundary[1]) and not bool(res.at_boundary[0])
    table = asymptotic_intervals(res).table()
    lo, hi = table[1]["kf"]["sqrt_q"]
    assert lo == 0.0 and 1e-6 < hi < 1e-3
    assert interval_text(table[1]["kf"]["sqrt_q"]).startswith("[0, ")
    g_lo, g_hi = table[1]["estimated"]["gamma2"]
    assert g_lo == 0.0 and math.isclose(math.sqrt(g_hi * freq), hi, rel_tol=1e-9)
    w_lo, w_hi = table[0]["kf"]["sqrt_q"]
    assert 0.0 < w_lo < 1e-3 < w_hi
