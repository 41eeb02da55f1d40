"""Wavelet variance: exactness against independent computations, the stress series, intervals,
covariance and the robust estimator."""

import jax
import jax.numpy as jnp
import mpmath as mp
import pytest

from estimator import chi2_ppf, default_levels, wavelet_variance
from estimator.robust import biweight_constants, biweight_scale, biweight_tuning
from sim.imu_models import GaussMarkov, NoiseModel, RandomWalk, WhiteNoise


def explicit_wv(x, levels):
    """Explicit sums from the definition (mpmath, exact enough): W = (sum later half - sum
    earlier half)/tau over each full window, mean of squares over the M_j windows."""
    xs = [mp.mpf(float(v)) for v in x]
    out = []
    for j in range(1, levels + 1):
        tau, m = 2**j, 2 ** (j - 1)
        ws = [(mp.fsum(xs[t + m : t + tau]) - mp.fsum(xs[t : t + m])) / tau for t in range(len(xs) - tau + 1)]
        out.append(mp.fsum(w * w for w in ws) / len(ws))
    return out


@pytest.mark.parametrize("n", [4, 5, 37, 256, 300])
def test_classic_matches_explicit_sums(n):
    x = jax.random.normal(jax.random.key(n), (n,)) * 3.0 + 5.0
    wv = wavelet_variance(x)
    assert wv.levels == default_levels(n) == max(n.bit_length() - 2, 0)
    ref = explicit_wv(x, wv.levels)
    for got, r in zip(wv.nu2, ref, strict=True):
        assert abs(float(got) / float(r) - 1) < 1e-12
    assert jnp.array_equal(wv.n_coef, n - 2 ** jnp.arange(1, wv.levels + 1) + 1)


def _dyadic_series(key, n, offset, step_bits, spread):
    """x = offset + k 2^-step_bits with integer k: sums of differences are exact integers, so
    the exact WV is computable in integer arithmetic, independently of any float summation."""
    k = jnp.round(jax.random.normal(key, (n,)) * spread).astype(jnp.int64)
    return offset + k.astype(jnp.float64) * 2.0**-step_bits, k


def exact_wv_from_integers(k, levels, step_bits):
    c = jnp.concatenate([jnp.zeros(1, jnp.int64), jnp.cumsum(k)])  # exact int64 prefix sums
    n = k.shape[0]
    out = []
    for j in range(1, levels + 1):
        tau, m = 2**j, 2 ** (j - 1)
        t = jnp.arange(0, n - tau + 1)
        d = (c[t + tau] - c[t + m]) - (c[t + m] - c[t])  # exact integer tau W 2^step_bits
        df = d.astype(jnp.float64)  # exact while |d| < 2^53; its square is rounded once
        sq = df * df
        out.append(jnp.sum(sq) / sq.shape[0] / (tau * tau) * 2.0 ** (-2 * step_bits))
    return jnp.stack(out)


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_accelerometer_stress_series_exact():
    # 9.8125 m/s^2 + ~1e-4 m/s^2 noise (k ~ 1700 steps of 2^-24): the pyramid on the centred
    # series must stay within 1e-12 of the exact value (validation/bench_wv.py shows the raw
    # prefix sum failing on the non-dyadic 1e7-sample version of this series).
    n = 2**21
    x, k = _dyadic_series(jax.random.key(0), n, 9.8125, 24, 1700.0)
    levels = default_levels(n)
    exact = exact_wv_from_integers(k, levels, 24)
    got = wavelet_variance(x).nu2
    assert float(jnp.max(jnp.abs(got / exact - 1))) < 1e-12
    # float32 path: relative error below 1e-3 at every scale
    got32 = wavelet_variance(x, dtype=jnp.float32).nu2
    assert float(jnp.max(jnp.abs(got32 / exact - 1))) < 1e-3


def test_float32_random_walk():
    # A random walk of 2^20 unit steps: values reach ~1e3, the first level's coefficients are
    # O(1); a float32 prefix sum is useless here, the float32 pyramid must stay below 1e-3.
    n = 2**20
    steps = jnp.round(jax.random.normal(jax.random.key(1), (n,)) * 2.0**10)
    k = jnp.cumsum(steps).astype(jnp.int64)
    x = k.astype(jnp.float64) * 2.0**-10
    exact = exact_wv_from_integers(k, default_levels(n), 10)
    assert float(jnp.max(jnp.abs(wavelet_variance(x).nu2 / exact - 1))) < 1e-12
    assert float(jnp.max(jnp.abs(wavelet_variance(x, dtype=jnp.float32).nu2 / exact - 1))) < 1e-3


def test_chi2_ppf_against_mpmath():
    mp.mp.dps = 30
    for df in (1.0, 1.3, 2.8, 17.0, 450.5, 2.5e5):
        for p in (0.025, 0.5, 0.975):
            x = float(chi2_ppf(p, df))
            cdf = mp.gammainc(mp.mpf(df) / 2, 0, mp.mpf(x) / 2, regularized=True)
            # relative error of the CDF 1e-12 at the root: the quantile is correct to ~1e-12
            assert abs(cdf - p) < 1e-12 * max(1.0, df**0.5), (df, p)


def test_ci_is_eta3_chi_square():
    x = jax.random.normal(jax.random.key(3), (5000,))
    wv = wavelet_variance(x)
    eta = jnp.maximum(wv.n_coef / wv.scales, 1.0)
    assert jnp.allclose(wv.ci_low, eta * wv.nu2 / chi2_ppf(0.975, eta), rtol=1e-14)
    assert bool(jnp.all((wv.ci_low < wv.nu2) & (wv.nu2 < wv.ci_high)))


R = 300


@pytest.fixture(scope="module")
def replicated_wvs():
    """R replications of WN, and of WN+GM+RW, with their covariance estimates."""
    models = {
        "WN": NoiseModel((WhiteNoise(1.0),)),
        "WN+GM+RW": NoiseModel((WhiteNoise(1.0), GaussMarkov(0.98, 0.05), RandomWalk(1e-4))),
    }
    n, levels = 4096, 8
    out = {}
    for name, model in models.items():
        keys = jax.random.split(jax.random.key(11), R)
        xs = jax.vmap(lambda k, model=model: model.simulate(k, n))(keys)
        wvs = [wavelet_variance(x, levels=levels, cov=True) for x in xs[:60]]
        nu2 = jax.vmap(lambda x: wavelet_variance(x, levels=levels).nu2)(xs)
        out[name] = (model, nu2, wvs)
    return out


@pytest.mark.parametrize("name", ["WN", "WN+GM+RW"])
def test_ci_coverage(replicated_wvs, name):
    model, nu2, _ = replicated_wvs[name]
    x_levels = nu2.shape[1]
    theory = model.theoretical_wv(2.0 ** jnp.arange(1, x_levels + 1))
    # the CI of each replication, recomputed from its nu2 with the same eta
    n_coef = 4096 - 2 ** jnp.arange(1, x_levels + 1) + 1
    eta = jnp.maximum(n_coef / 2.0 ** jnp.arange(1, x_levels + 1), 1.0)
    lo, hi = eta * nu2 / chi2_ppf(0.975, eta), eta * nu2 / chi2_ppf(0.025, eta)
    cover = float(jnp.mean((lo <= theory) & (theory <= hi)))
    # eta3 is a conservative approximation (true coverage ~0.95-0.99 for these spectra); with
    # R x J = 2400 correlated draws the Monte Carlo SE of the rate is below 1%.
    assert 0.92 <= cover <= 0.995, cover


@pytest.mark.parametrize("name", ["WN", "WN+GM+RW"])
def test_asymptotic_covariance_matches_monte_carlo(replicated_wvs, name):
    _, nu2, wvs = replicated_wvs[name]
    mc_var = jnp.var(nu2, axis=0, ddof=1)
    est_var = jnp.mean(jnp.stack([w.var for w in wvs]), axis=0)
    # Relative SE of a variance from R = 300 draws is sqrt(2/R) = 8%; the asymptotic formula
    # has O(2^j / N) bias at the top levels: 30% over the first 6 levels.
    ratio = est_var[:6] / mc_var[:6]
    assert bool(jnp.all(jnp.abs(ratio - 1) < 0.3)), ratio
    # full covariance: positive definite, and the MC correlation of adjacent levels agrees
    cov = wvs[0].cov
    assert float(jnp.min(jnp.linalg.eigvalsh(cov))) > 0
    mc_corr = jnp.corrcoef(nu2.T)
    est = jnp.mean(jnp.stack([w.cov for w in wvs]), axis=0)
    est_corr = est / jnp.sqrt(jnp.outer(jnp.diag(est), jnp.diag(est)))
    # SE of a correlation from 300 draws ~0.06
    assert float(jnp.max(jnp.abs(est_corr[:5, :5] - mc_corr[:5, :5]))) < 0.2


def test_robust_tuning_constant_and_efficiency_formula():
    mp.mp.dps = 30
    c = float(biweight_tuning(0.6))
    rho = lambda z: z**2 * (1 - z**2 / c**2) ** 4  # noqa: E731
    a = mp.quad(lambda z: rho(z) * mp.npdf(z), [-c, 0, c])
    var = mp.quad(lambda z: rho(z) ** 2 * mp.npdf(z), [-c, 0, c]) - a**2
    m = mp.quad(lambda z: rho(z) * (z * z - 1) * mp.npdf(z), [-c, 0, c])
    a_jax, eff = biweight_constants(c)
    assert abs(float(a_jax) - float(a)) < 1e-12
    assert abs(float(m**2 / (2 * var)) - 0.6) < 1e-10
    assert abs(float(eff) - 0.6) < 1e-12
    # the R packages' constant for "eff = 0.6" delivers about 0.73
    assert abs(float(biweight_constants(4.9734)[1]) - 0.727) < 2e-3


def test_robust_delivers_asked_efficiency_monte_carlo():
    reps, n = 2000, 2000
    z = jax.random.normal(jax.random.key(5), (reps, n))
    c = biweight_tuning(0.6)
    a = biweight_constants(c)[0]
    rob = jax.vmap(lambda w: biweight_scale(w, c, a))(z)
    cls = jnp.mean(z * z, axis=1)
    eff = jnp.var(cls) / jnp.var(rob)
    # bootstrap SE of the variance ratio over replications
    idx = jax.random.randint(jax.random.key(6), (400, reps), 0, reps)
    boot = jax.vmap(lambda i: jnp.var(cls[i]) / jnp.var(rob[i]))(idx)
    se = float(jnp.std(boot))
    assert abs(float(eff) - 0.6) < 3 * se + 0.01, (float(eff), se)  # +0.01: O(1/n) finite-sample bias
    assert abs(float(jnp.mean(rob)) - 1) < 0.01  # Fisher consistent


def test_robust_close_on_clean_data_and_resists_outliers():
    n = 2**16
    x = jax.random.normal(jax.random.key(7), (n,))
    clean_c = wavelet_variance(x)
    clean_r = wavelet_variance(x, robust=True)
    # on clean Gaussian data the two differ by sampling noise only: well inside the CI
    rel = jnp.abs(clean_r.nu2 / clean_c.nu2 - 1)[:8]
    assert bool(jnp.all(rel < 3 * (clean_c.ci_high / clean_c.nu2 - 1)[:8]))
    # 0.1% of the samples at 100 sigma
    idx = jax.random.choice(jax.random.key(8), n, (n // 1000,), replace=False)
    dirty = x.at[idx].add(100.0 * jnp.sign(jax.random.normal(jax.random.key(9), idx.shape)))
    dc = wavelet_variance(dirty).nu2[:6]
    dr = wavelet_variance(dirty, robust=True).nu2[:6]
    assert bool(jnp.all(dc / clean_c.nu2[:6] > 5))  # the classic WV is blown up
    # the robust one is not: an outlier touches 2^j coefficients at level j, so the first
    # levels stay within 5% and even level 6 (6% of its coefficients touched) within 20%
    moved = jnp.abs(dr / clean_r.nu2[:6] - 1)
    assert bool(jnp.all(moved[:4] < 0.05)) and bool(jnp.all(moved < 0.2)), moved


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: wavelet_variance(jnp.ones(3)), "N = 3"),
        (lambda: wavelet_variance(jnp.ones(100), levels=7), "levels = 7 is not available for N = 100"),
        (lambda: wavelet_variance(jnp.array([1.0, 2.0, jnp.nan, 4.0, 5.0])), "non-finite value nan at index 2"),
        (lambda: wavelet_variance(jnp.ones((4, 4))), "one-dimensional"),
        (lambda: wavelet_variance(jnp.ones(64), robust=True, eff=1.2), "eff must be in (0, 1)"),
        (lambda: wavelet_variance(jnp.ones(64)).var, "no covariance"),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError) as err:
        call()
    assert message in str(err.value)


def test_biweight_scale_without_a_root_returns_the_maximiser():
    """40% gross outliers spread over five decades: rho redescends to 0 for them and the 60% left
    cannot reach the consistency constant, so the estimating equation has no root (checked on a
    grid over 20 decades of s). The estimate must then be the maximiser of mean rho(w / sqrt s):
    checked against a brute-force grid of 20001 log-spaced s around it (spacing 2e-4 in log s,
    the tolerance), not the degenerate s -> 0 of a bracket search that finds no sign change."""
    c = biweight_tuning(0.6)
    a, _ = biweight_constants(c)
    z = jax.random.normal(jax.random.key(0), (3000,))
    spread = 10.0 ** jnp.linspace(3.0, 8.0, 2000)
    w = jnp.concatenate([z, spread * jnp.where(jnp.arange(2000) % 2 == 0, 1.0, -1.0)])

    def mean_rho(ls):
        t = (w[None, :] ** 2) * jnp.exp(-ls)[:, None]
        u = t / c**2
        return jnp.mean(jnp.where(u <= 1, t * (1 - u) ** 4, 0.0), axis=1)

    wide = mean_rho(jnp.linspace(jnp.log(1e-3), jnp.log(1e17), 4001))
    assert float(jnp.max(wide)) < float(a)  # indeed no root anywhere
    s = float(biweight_scale(w, c, a))
    ls = jnp.linspace(jnp.log(0.05), jnp.log(20.0), 20001)
    best = float(jnp.exp(ls[jnp.argmax(mean_rho(ls))]))
    assert abs(float(jnp.log(s / best))) < 2e-4, (s, best)


def test_biweight_polish_converges_without_the_fallback():
    """Above 2^16 coefficients the root found on a subsample is polished by Newton on all of them.
    Once a step drops below the rounding of log s, the iterate sits on an end of the Newton
    bracket; that must count as convergence. It once triggered a bisection towards the bracket's
    other end instead (6 of these 16 seeds then ended with |g| ~ 1e-5 or NaN, and sent that level
    through the slow full search). The polish must reach |g| < 1e-12 (g is a mean of O(1) terms,
    rounding ~ 1e-15) in its 8 passes, on the decreasing branch, at the root that the bracketed
    search on all the data finds (to 1e-12 in log s)."""
    from estimator import robust

    c = biweight_tuning(0.6)
    a, _ = biweight_constants(c)
    n = 2**19

    @jax.jit
    def polish_and_full(key):
        w2 = jnp.square(1e-4 * jax.random.normal(key, (n,)))
        valid = jnp.ones(n, bool)
        sub = w2[:: n // robust._SUBSAMPLE]
        ls_sub = robust._solve_bracketed(sub, jnp.ones(sub.shape, bool), sub.shape[0], c**2, a)[0]
        ls, g, slope = robust._newton(w2, valid, n, c**2, a, -jnp.inf, jnp.inf, ls_sub, robust._MAX_POLISH)
        return ls, g, slope, robust._solve_bracketed(w2, valid, n, c**2, a)[0]

    for i in range(16):
        ls, g, slope, ls_full = polish_and_full(jax.random.key(i))
        assert abs(float(g)) < 1e-12 and float(slope) < 0.0, (i, float(g), float(slope))
        assert abs(float(ls - ls_full)) < 1e-12, (i, float(ls), float(ls_full))
