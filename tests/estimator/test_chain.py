"""The theoretical WV through a declared chain (estimator/chain.py): explicit sums over the combined
Haar-and-filter coefficients (1e-10), the exact spectral integral for an IIR filter, Monte Carlo
through the simulator's chain (3 SE at every scale), and chain-aware / scale-range fits."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.chain import ChainOperator, chain_layout, gm_chain_wv, lag_one, parse_scales
from estimator.gmwm import fit
from estimator.layout import layout_of
from estimator.wavelet_variance import wavelet_variance
from sim.chain import Chain, apply_chain, internal_samples
from sim.imu_models import NoiseModel, ar1_haar_wv

CHAINS = [
    Chain(800.0, "bartlett", taps=7),
    Chain(800.0, "boxcar", taps=11),
    Chain(800.0, "butterworth", order=3, cutoff=45.0),
    Chain(200.0, "none"),
]
MODEL = "WN+QN+GM+RW+DR"
FREQ = 100.0


def _haar_c(h: np.ndarray, d: int, m: int) -> np.ndarray:
    """The output Haar filter at scale 2m in internal samples: the Haar filter upsampled by d, then h."""
    tau = 2 * m
    a = np.zeros((tau - 1) * d + 1)
    a[0 : m * d : d] = 1.0 / tau
    a[m * d :: d] = -1.0 / tau
    return np.convolve(a, h)


def _explicit(comp, h, d, m) -> float:
    """Var of the output Haar coefficient by explicit sums, from the internal-rate process."""
    c = _haar_c(h, d, m)
    i = np.arange(c.size, dtype=float)
    if comp.kind == "WN":
        return float(comp.sigma2) * float(c @ c)
    if comp.kind == "QN":
        dc = np.convolve(c, [1.0, -1.0])
        return float(comp.q2) * float(dc @ dc)
    if comp.kind == "RW":
        e = np.cumsum(c)
        return float(comp.gamma2) * float(e @ e)
    if comp.kind == "DR":
        return float(comp.mu) ** 2 * float(i @ c) ** 2
    phi, s0 = float(comp.phi), float(comp.stationary_variance)
    gam = s0 * np.exp(np.abs(i[:, None] - i[None, :]) * math.log(phi))
    return float(c @ gam @ c)


@pytest.mark.parametrize("chain", CHAINS, ids=lambda c: c.filter)
@pytest.mark.parametrize("beta_out", [2e-3, 0.5, 6.0])
def test_matches_explicit_sums(chain, beta_out):
    """Every process, every filter, GM from slow to faster than the filter (both formulas), levels 1-5."""
    layout = chain_layout(MODEL, FREQ, chain)
    d = layout.op.d
    h = np.asarray(layout.op.h)
    u = jnp.log(jnp.array([2e-2, 3e-3, beta_out, 1e-4, 1e-7, 1e-9]))  # WN QN GM(beta dt, sigma2) RW DR
    tau = 2.0 ** jnp.arange(1, 6)
    got = np.asarray(jax.jit(layout.component_wv)(u, tau))
    for k, comp in enumerate(layout.components(u)):
        x = layout.internal(comp)
        ref = [_explicit(x, h, d, 2 ** (j - 1)) for j in range(1, 6)]
        np.testing.assert_allclose(got[k], ref, rtol=1e-10, err_msg=f"{chain.filter} {comp.kind}")


def test_no_filter_no_decimation_is_the_plain_wv():
    layout = chain_layout(MODEL, 800.0, Chain(800.0))
    u = jnp.log(jnp.array([2e-2, 3e-3, 0.01, 1e-4, 1e-7, 1e-9]))
    tau = 2.0 ** jnp.arange(1, 15)
    got = jax.jit(layout.component_wv)(u, tau)
    np.testing.assert_allclose(got, jax.jit(layout_of(MODEL).component_wv)(u, tau), rtol=1e-12)


def test_gm_long_scales_stable():
    """A slow GM (tau = 1e5 s at 800 Hz) at scales to 2^20: finite, positive, and -> the AR(1) of the
    decimated process at long scales (the filter then acts like a unit gain)."""
    op = ChainOperator.from_chain(CHAINS[0], FREQ)
    beta = 1.0 / (1e5 * 800.0)
    got = jax.jit(lambda b: gm_chain_wv(b, 1.0, op, list(range(1, 21))))(jnp.float64(beta))
    b = beta * op.d
    plain = ar1_haar_wv(math.exp(-b), -math.expm1(-2 * b), 2.0 ** jnp.arange(1, 21), b)
    assert bool(jnp.all(jnp.isfinite(got) & (got > 0)))
    np.testing.assert_allclose(got[-6:], plain[-6:], rtol=1e-6)
    assert float(got[0] / plain[0]) < 0.7  # the filter's smoothing at the first scale


@pytest.mark.slow  # 15-35 s of compilation on 2 cores
def test_iir_white_noise_against_the_exact_spectral_integral():
    """nu2 = sigma2 int |H_tau(f D)|^2 |H(f)|^2 df with the exact Butterworth response (trapezoid on a
    periodic analytic integrand): the truncated impulse response is within 1e-10."""
    chain = CHAINS[2]
    op = ChainOperator.from_chain(chain, FREQ)
    layout = chain_layout("WN", FREQ, chain)
    f = (np.arange(2**17) + 0.5) / 2**17 - 0.5
    g2 = np.asarray(chain.gain2(f))
    for j in range(1, 8):
        m = 2 ** (j - 1)
        x = np.pi * f * op.d
        haar = np.where(np.abs(np.sin(x)) > 1e-300, 4 * np.sin(x * m) ** 4 / ((2 * m) ** 2 * np.sin(x) ** 2 + 1e-300), 0.0)
        ref = np.mean(haar * g2)  # sigma2_int = 1
        got = float(jax.jit(layout.component_wv)(jnp.zeros(1) + math.log(1.0 / op.d), 2.0 ** jnp.arange(1, j + 1))[0, -1])
        assert got == pytest.approx(ref, rel=1e-10), j


def test_output_difference_spectrum_integrates_to_the_difference_variance():
    """int S_d = Var(y_k - y_{k-1}) = 2 (gamma_y(0) - gamma_y(1)) for white noise through the chain."""
    chain = CHAINS[0]
    layout = chain_layout("WN", FREQ, chain)
    spec = layout.difference_spectrum(jnp.zeros(1))  # sigma2_out = 1: sigma2_int = 8
    f = (jnp.arange(2**14) + 0.5) / 2**14 - 0.5
    got = float(jnp.mean(spec(jnp.abs(f))))
    h = np.asarray(layout.op.h)
    r = np.convolve(h, h[::-1])
    mid = h.size - 1
    ref = 2 * 8.0 * (r[mid] - r[mid + 8])
    assert got == pytest.approx(ref, rel=1e-10)


def _simulate(model: NoiseModel, chain: Chain, n: int, keys, lsb: bool = False):
    d = chain.decimation(FREQ)

    def one(k):
        x = model.simulate(k, internal_samples(chain, n, d))
        return apply_chain(chain, x, n, d)[0]

    return jax.vmap(one)(keys)


@pytest.mark.parametrize(
    "chain",
    # boxcar in the suite (about 10 s on 2 cores); Bartlett (47 s) and Butterworth are slow studies
    [pytest.param(CHAINS[0], marks=pytest.mark.slow), CHAINS[1], pytest.param(CHAINS[2], marks=pytest.mark.slow)],
    ids=lambda c: c.filter,
)
def test_monte_carlo_within_three_se(chain):
    """Mean empirical WV of R simulations through the simulator's chain vs the theory: |z| < 3 at
    every scale (the SE from the replications themselves)."""
    kf = [{"sqrt_q": 2e-3}, {"sqrt_q": 5e-4, "tau": 0.02}, {"sqrt_q": 1e-5}]
    model_int = NoiseModel.from_continuous("WN+GM+RW", kf, chain.internal_freq)
    n, r, levels = 2**11, 300, 9
    ys = _simulate(model_int, chain, n, jax.random.split(jax.random.key(5), r))
    nu = jax.vmap(lambda y: wavelet_variance(y, levels=levels).nu2)(ys)
    mean, se = jnp.mean(nu, axis=0), jnp.std(nu, axis=0, ddof=1) / math.sqrt(r)
    layout = chain_layout("WN+GM+RW", FREQ, chain)
    u_out = jnp.concatenate([c.to_unconstrained() for c in NoiseModel.from_continuous("WN+GM+RW", kf, FREQ).components])
    theory = jnp.sum(jax.jit(layout.component_wv)(u_out, 2.0 ** jnp.arange(1, levels + 1)), axis=0)
    # the empirical WV of a finite series is unbiased for the stationary terms; RW adds no bias either
    z = np.asarray((mean - theory) / se)
    assert np.all(np.abs(z) < 3.0), z
    # and the chain matters: the plain model is far off at the first scale
    plain = NoiseModel.from_continuous("WN+GM+RW", kf, FREQ).theoretical_wv(2.0)
    assert abs(float(mean[0] - plain)) > 10 * float(se[0])


@pytest.mark.slow
def test_chain_aware_fit_recovers_the_white_noise_and_scales_option():
    chain = CHAINS[0]
    kf = [{"sqrt_q": 1e-3}, {"sqrt_q": 3e-6, "tau": 50.0}]
    model_int = NoiseModel.from_continuous("WN+GM", kf, chain.internal_freq)
    y = _simulate(model_int, chain, 2**17, jax.random.key(11)[None])[0]
    naive = fit(y, "WN+GM", FREQ)
    aware = fit(y, "WN+GM", FREQ, chain=chain)
    wn_aware = float(aware.kf()[0]["sqrt_q"])
    wn_naive = float(naive.kf()[0]["sqrt_q"])
    assert wn_aware == pytest.approx(1e-3, rel=0.02)
    assert abs(wn_naive / 1e-3 - 1) > 0.1  # the naive fit is pulled by the filtered first scales
    sub = fit(y, "WN+GM", FREQ, scales="4:15")
    assert sub.wv.levels == 12 and float(sub.wv.scales[0]) == 16.0 and sub.dof == 12 - 3
    assert float(sub.kf()[0]["sqrt_q"]) == pytest.approx(1e-3, rel=0.05)


@pytest.mark.parametrize(
    ("scales", "message"),
    [("5:3", "1 <= JMIN <= JMAX <= 10"), ("0:4", "1 <= JMIN"), ("a:b", "JMIN:JMAX"), ("2:40", "<= 10")],
)
def test_bad_scales(scales, message):
    with pytest.raises(ValueError, match="scales") as err:
        parse_scales(scales, 10)
    assert message in str(err.value)


def test_fit_rejects_a_chain_that_does_not_divide():
    y = jnp.asarray(np.random.default_rng(0).standard_normal(4096))
    with pytest.raises(ValueError, match="819.2 / 100 = 8.192 is not an integer"):
        fit(y, "WN", 100.0, chain=Chain(819.2, "bartlett", taps=4))


def test_lag_one_of_filtered_white_noise():
    chain = CHAINS[0]
    y = _simulate(NoiseModel.from_continuous("WN", [{"sqrt_q": 1.0}], 800.0), chain, 2**15, jax.random.key(2)[None])[0]
    assert lag_one(y) == pytest.approx(35 / 231, abs=0.03)


@pytest.mark.slow  # 15-35 s of compilation on 2 cores
def test_select_never_prefers_a_white_noise_in_disguise():
    """Filtered white noise (+ a slow RW): a GM faster than 2 dt may fit the first scales better, but
    the chosen model has WN, and every candidate with such a GM is flagged and ranked last."""
    from estimator.selection import select

    chain = CHAINS[0]
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 2e-6}], 800.0)
    y = _simulate(model, chain, 2**15, jax.random.key(4)[None])[0]
    sel = select(y, FREQ, ["WN+RW", "GM+RW", "WN+GM+RW"])
    assert "WN" in sel.best.split("+")
    d = sel.to_dict()
    flagged = [r for r in d["ranking"] if r.get("white_in_disguise")]
    for r in flagged:
        assert any(c["kind"] == "GM" and c["kf"]["tau"] < 2 / FREQ for c in r["components"])
        assert r["rank"] > max(q["rank"] for q in d["ranking"] if not q.get("white_in_disguise"))


def test_chain_from_a_truth_file_or_a_spec(tmp_path):
    """--chain SPEC: a dataset's truth.json and the IMU spec give the same operator."""
    import json

    from estimator.chain import as_operator, load_chain
    from sim.imu_spec import load_spec

    spec = load_spec("adis16405")
    truth = {"channels": spec.truth(FREQ)}
    truth["channels"]["gyro_x"]["chain"]["clipped"] = {"imu": 0}
    (tmp_path / "truth.json").write_text(json.dumps(truth))
    from_truth = as_operator(load_chain(str(tmp_path), "gyro_x"), FREQ)
    from_spec = as_operator(load_chain("adis16405", "gyro_x"), FREQ)
    assert from_truth == from_spec and from_spec.d == 8 and from_spec.length == 13
