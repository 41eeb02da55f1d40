"""The GMWM estimator: recovery, invariance, exactness of the linear solve, calibration, boundaries."""

import math

import jax
import jax.numpy as jnp
import pytest

from estimator import wavelet_variance
from estimator.gmwm import fit, fit_many
from estimator.starts import nnls_all_submodels, subsets
from sim.imu_models import NoiseModel

# (model, KF table, freq in Hz, N, replications): each case is identifiable at its length
# (every component dominates the WV over a range of scales), from 50 Hz to 1 kHz.
RECOVERY = {
    "WN": ("WN", [{"sqrt_q": 1e-3}], 50.0, 2**14, 16),
    "RW": ("RW", [{"sqrt_q": 1e-4}], 1000.0, 2**14, 16),
    "GM": ("GM", [{"sqrt_q": 1e-3, "tau": 0.5}], 200.0, 2**15, 16),
    "QN": ("QN", [{"Q": 1e-3}], 100.0, 2**14, 16),
    "DR": ("DR", [{"omega": 2e-3}], 100.0, 2**12, 2),
    "WN+RW": ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-3}], 100.0, 2**15, 16),
    "WN+GM+RW": ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-2, "tau": 0.5}, {"sqrt_q": 1e-3}], 400.0, 2**17, 16),
    "QN+WN+RW": ("QN+WN+RW", [{"Q": 3.65e-3}, {"sqrt_q": 1e-4}, {"sqrt_q": 1.7e-4}], 1000.0, 2**16, 16),
    "WN+DR": ("WN+DR", [{"sqrt_q": 1e-3}, {"omega": 4.5e-5}], 50.0, 2**15, 16),
    "WN+GM+GM+RW": (
        "WN+GM+GM+RW",
        [{"sqrt_q": 1e-4}, {"sqrt_q": 5e-2, "tau": 0.02}, {"sqrt_q": 3e-3, "tau": 2.0}, {"sqrt_q": 7e-4}],
        1000.0,
        2**19,
        8,
    ),
}


def _simulate(spec, kf, freq, n, reps, seed=0):
    model = NoiseModel.from_continuous(spec, kf, freq)
    keys = jax.random.split(jax.random.key(seed), reps)
    return model, jax.vmap(lambda k: model.simulate(k, n))(keys)


@pytest.mark.parametrize(
    "case",
    # the five-parameter, the lone-GM and WN+GM+RW cases cost 55-85 s on 2 cores: slow studies (pytest -m slow)
    [pytest.param(c, marks=pytest.mark.slow) if c in ("WN+GM+GM+RW", "GM", "WN+GM+RW") else c for c in RECOVERY],
)
def test_recovery_of_kf_parameters(case):
    """The KF parameters come back without detectable bias. Tolerance, on the log scale:
    |mean - truth| <= 4 sd / sqrt(R) (4 Monte Carlo standard errors), and each parameter is
    identified (sd < 0.5, a factor 1.6). A drift alone is exact: 1e-6."""
    spec, kf, freq, n, reps = RECOVERY[case]
    model, xs = _simulate(spec, kf, freq, n, reps)
    res = fit_many(xs, spec, freq)
    assert bool(jnp.all(res.converged))
    assert not bool(jnp.any(res.at_boundary))
    for truth, est, kind in zip(model.to_continuous(freq), res.kf(), res.kinds, strict=True):
        for name, value in truth.items():
            log_est = jnp.log(jnp.abs(est[name]))
            log_true = math.log(abs(float(value)))
            if case == "DR":
                assert float(jnp.max(jnp.abs(log_est - log_true))) < 1e-6
                continue
            sd = float(jnp.std(log_est, ddof=1))
            err = abs(float(jnp.mean(log_est)) - log_true)
            assert sd < 0.5, f"{kind}.{name} not identified: sd of log = {sd:.3f}"
            assert err <= 4 * sd / math.sqrt(reps), f"{kind}.{name}: bias {err:.3f} vs 4 SE = {4 * sd / math.sqrt(reps):.3f}"


@pytest.fixture(scope="module")
def gm_series():
    spec, kf, freq, n, _ = RECOVERY["WN+GM+RW"]
    _, xs = _simulate(spec, kf, freq, n, 1, seed=7)
    return xs[0], freq


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_order_of_terms_and_repeated_runs_give_the_same_fit(gm_series):
    x, freq = gm_series
    a = fit(x, "WN+GM+RW", freq)
    b = fit(x, "RW+gm+WN", freq)
    c = fit(x, "WN+GM+RW", freq)
    assert a.kinds == b.kinds == ("WN", "GM", "RW")
    assert jnp.array_equal(a.u, b.u) and jnp.array_equal(a.u, c.u)
    assert float(a.objective) == float(b.objective) == float(c.objective)


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_superset_never_fits_worse(gm_series):
    """Every sub-model's objective is >= the full model's, both inside one fit and across
    separate fits of the smaller models (to 1e-9 relative: the embedded start differs from the
    sub-model's optimum by a component at 1e-10 of the WV)."""
    x, freq = gm_series
    full = fit(x, "WN+GM+RW", freq)
    assert bool(jnp.all(full.submodel_objective >= full.objective * (1 - 1e-9)))
    for sub in ("WN+RW", "WN+GM", "GM+RW"):
        small = fit(x, sub, freq)
        assert float(full.objective) <= float(small.objective) * (1 + 1e-9)


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_gm_terms_are_ordered_by_correlation_time():
    spec, kf, freq, n, _ = RECOVERY["WN+GM+GM+RW"]
    # the KF table lists the long GM first: the fit must still report the short one first
    kf_swapped = [kf[0], kf[2], kf[1], kf[3]]
    _, xs = _simulate(spec, kf_swapped, freq, n, 1, seed=3)
    res = fit(xs[0], "GM+RW+WN+GM", freq)
    taus = [float(k["tau"]) for k, kind in zip(res.kf(), res.kinds, strict=True) if kind == "GM"]
    assert taus == sorted(taus)
    assert 0.01 < taus[0] < 0.04 and 1.0 < taus[1] < 4.0


def _kkt_violation(a, b, z):
    g = a.T @ (a @ z - b)
    scale = jnp.linalg.norm(a.T @ b)
    return float(jnp.max(jnp.where(z > 0, jnp.abs(g), jnp.maximum(-g, 0.0)))) / float(scale)


def test_nnls_solves_every_submodel_exactly():
    """Checked against the KKT conditions of non-negative least squares (necessary and
    sufficient for this convex problem): z >= 0, gradient zero on the support and >= 0 off it."""
    key = jax.random.key(11)
    a = jnp.abs(jax.random.normal(key, (14, 4))) + jnp.linspace(0, 1, 14)[:, None] * jnp.arange(4)
    b = a @ jnp.array([1.0, -0.5, 0.0, 2.0]) + 0.1 * jax.random.normal(jax.random.key(2), (14,))
    z, obj = nnls_all_submodels(a, b)
    for m, (mask, zm) in enumerate(zip(subsets(4), z, strict=True)):
        sel = jnp.asarray(mask)
        assert bool(jnp.all(zm >= 0)) and bool(jnp.all(jnp.where(sel, True, zm == 0)))
        am = a * sel
        assert _kkt_violation(am, b, zm) < 1e-10
        assert abs(float(obj[m]) - float(jnp.sum((b - a @ zm) ** 2))) < 1e-10 * float(b @ b)


def test_linear_model_is_the_weighted_least_squares_solution():
    """WN+QN+RW is linear in (sigma2, q2, gamma2): with all three supported, the fit equals the
    closed-form weighted least squares solution under its weights (lstsq on the whitened design), to 1e-8."""
    spec, kf, freq, n, _ = RECOVERY["QN+WN+RW"]
    _, xs = _simulate(spec, kf, freq, n, 1, seed=5)
    wv = wavelet_variance(xs[0])
    res = fit(wv, spec, freq)
    w = jnp.diag(1 / jnp.sqrt(jnp.diagonal(res.cov)))
    tau = wv.scales
    design = jnp.stack([1.0 / tau, 6.0 / tau**2, (tau**2 + 2.0) / (12.0 * tau)], axis=1)  # WN, QN, RW
    coef = jnp.linalg.lstsq(w @ design, w @ wv.nu2)[0]
    est = jnp.array([res.model.components[0].sigma2, res.model.components[1].q2, res.model.components[2].gamma2])
    assert bool(jnp.all(coef > 0))
    assert float(jnp.max(jnp.abs(est / coef - 1))) < 1e-8


def test_unsupported_component_goes_to_its_boundary():
    """An AR(1) with phi = 0.5 has a WV that falls more slowly than 1/tau at the small scales;
    QN (6 q2 / tau^2) can only steepen it, so in a WN+QN fit its amplitude goes to the boundary
    and is flagged, while WN carries the fit."""
    from sim.imu_models import GaussMarkov

    x = GaussMarkov(0.5, 1e-4).simulate(jax.random.key(4), 2**14)
    res = fit(x, "WN+QN", 100.0)
    assert bool(res.converged)
    assert [bool(b) for b in res.at_boundary] == [False, True]
    assert res.to_dict()["components"][1]["at_boundary"] is True


def test_model_with_more_parameters_than_scales_is_refused():
    x = jax.random.normal(jax.random.key(0), (32,))
    with pytest.raises(ValueError, match="6 parameters but the wavelet variance has only 4 scales"):
        fit(x, "WN+GM+GM+RW", 10.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"model": "WN+XX"}, "unknown model term 'XX'"),
        ({"freq": 0.0}, "freq must be finite and > 0"),
        ({"weighting": "inverse"}, "weighting must be one of"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    args = {"model": "WN", "freq": 100.0} | kwargs
    with pytest.raises(ValueError, match=match):
        fit(jnp.ones(64) + jnp.arange(64) % 3, args.pop("model"), args.pop("freq"), **args)


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_objective_is_calibrated_under_the_true_model():
    """With the full weighting the objective is ~ chi-square(J - p): over R = 200 replications its
    mean is within 4 standard errors of J - p (SE = sqrt(2 (J - p) / R), the chi-square spread),
    and the rate of p < 0.05 is within 4 binomial SE of 5%; the diagonal weighting's Satterthwaite
    p-values satisfy the same rate check.

    The weighting is the model covariance at a pilot fit; with the periodogram-based covariance
    instead, the objective averaged 1.8 (J - p) here (noisy weights at the largest scales).
    """
    spec, kf, freq, n, _ = RECOVERY["WN+RW"]
    reps = 200
    _, xs = _simulate(spec, kf, freq, 2**14, reps, seed=1)
    full = fit_many(xs, spec, freq, weighting="full")
    dof = full.dof
    assert abs(float(jnp.mean(full.objective)) - dof) < 4 * math.sqrt(2 * dof / reps)
    se = math.sqrt(0.05 * 0.95 / reps)
    for res in (full, fit_many(xs, spec, freq, weighting="diag")):
        rate = float(jnp.mean(res.p_value < 0.05))
        assert abs(rate - 0.05) < 4 * se, rate
