"""The damped oscillator (OS, sim/imu_models/oscillator.py): its closed-form Haar WV against the
brute-force double sum of its autocovariance, its spectrum against the difference variance, its
simulator's law against the autocovariance (the exact 2-state transition), and its conversions."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim.imu_models import PROCESSES, NoiseModel, parse_model
from sim.imu_models.oscillator import Oscillator

FREQ = 200.0


def _brute_wv(o: Oscillator, tau: np.ndarray) -> np.ndarray:
    out = []
    for t in tau:
        m = int(t) // 2
        k = np.arange(-2 * m + 1, 2 * m)
        w = np.where(np.abs(k) <= m, 2 * m - 3 * np.abs(k), np.abs(k) - 2 * m)
        # autocovariance written out in real arithmetic (independent of the complex closed form)
        b, om, s0 = float(o.beta_dt), float(o.omega), float(o.sigma2)
        ak = np.abs(k)
        gam = s0 * np.exp(-b * ak) * (np.cos(om * ak) + b / om * np.sin(om * ak))
        out.append(float(w @ gam) / t**2)
    return np.asarray(out)


@pytest.mark.parametrize(("f0", "tau_s"), [(20.0, 0.2), (80.0, 0.01), (1.0, 30.0)])
def test_wv_matches_the_brute_force_sum(f0, tau_s):
    o = Oscillator.from_continuous(0.3, f0, tau_s, FREQ)
    tau = 2.0 ** np.arange(1, 12)
    got = jax.jit(lambda o, t: o.theoretical_wv(t))(o, jnp.asarray(tau))
    np.testing.assert_allclose(np.asarray(got), _brute_wv(o, tau), rtol=1e-10)


def test_transition_reproduces_the_autocovariance():
    """``(Phi^k P)[0, 0]`` is gamma(k), and ``P = Phi P Phi^T + C C^T`` (the simulator's exact law)."""
    o = Oscillator.from_continuous(0.3, 20.0, 0.2, FREQ)
    phi, chol = (np.asarray(a) for a in jax.jit(lambda o: o.transition())(o))
    w02 = float(o.omega) ** 2 + float(o.beta_dt) ** 2
    p = float(o.sigma2) * np.diag([1.0, w02])
    np.testing.assert_allclose(phi @ p @ phi.T + chol @ chol.T, p, rtol=1e-12, atol=1e-15)
    got = [(np.linalg.matrix_power(phi, k) @ p)[0, 0] for k in range(12)]
    b, om, s0 = float(o.beta_dt), float(o.omega), float(o.sigma2)
    k = np.arange(12.0)
    ref = s0 * np.exp(-b * k) * (np.cos(om * k) + b / om * np.sin(om * k))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)


def test_simulated_autocovariance_within_three_se():
    o = Oscillator.from_continuous(0.3, 20.0, 0.2, FREQ)
    r, n = 200, 2048
    lags = (0, 1, 2, 5, 10)

    @jax.jit
    def stats(o, keys):
        xs = jax.vmap(lambda k: o.simulate(k, n))(keys)
        prods = jnp.stack([jnp.mean(xs[:, lag:] * xs[:, : n - lag], axis=1) for lag in lags] + [xs[:, 0] ** 2])
        theory = jnp.concatenate([o.autocovariance(jnp.asarray(lags, jnp.float64)), o.sigma2[None]])
        return (jnp.mean(prods, axis=1) - theory) / (jnp.std(prods, axis=1, ddof=1) / math.sqrt(r))

    z = np.asarray(stats(o, jax.random.split(jax.random.key(3), r)))
    assert np.all(np.abs(z) < 3.0), z  # the last entry: stationary from the first sample


def test_difference_spectrum_integrates_to_the_difference_variance():
    o = Oscillator.from_continuous(0.3, 20.0, 0.2, FREQ)
    f = (jnp.arange(200_000) + 0.5) / 200_000 - 0.5
    got = float(jax.jit(lambda o, f: jnp.mean(o.difference_spectrum(f)))(o, f))
    ref = 2.0 * float(o.autocovariance(0.0) - o.autocovariance(1.0))
    assert got == pytest.approx(ref, rel=1e-9)


def test_conversions_round_trip_and_links():
    kf = {"sigma": 0.25, "f0": 19.6, "tau": 0.15}
    o = Oscillator.from_continuous(**kf, freq=FREQ)
    back = {k: float(v) for k, v in o.to_continuous(FREQ).items()}
    assert back == pytest.approx(kf, rel=1e-13)
    u = o.to_unconstrained()
    o2 = Oscillator.from_unconstrained(u)
    assert float(o2.omega) == pytest.approx(float(o.omega), rel=1e-13)
    assert float(o2.beta_dt) == pytest.approx(float(o.beta_dt), rel=1e-13)
    disc, kfl = Oscillator.link_values(u, jnp.log(FREQ))
    got = [Oscillator.kf_link(n).inverse(v) for n, v in zip(Oscillator.kf_units, kfl, strict=True)]
    assert [float(g) for g in got] == pytest.approx([kf["sigma"], kf["f0"], kf["tau"]], rel=1e-12)
    got = [Oscillator.param_link(n).inverse(v) for n, v in zip(Oscillator.param_units, disc, strict=True)]
    assert [float(g) for g in got] == pytest.approx([float(o.beta_dt), float(o.omega), float(o.sigma2)], rel=1e-12)


def test_registered_but_not_a_default_candidate():
    from estimator.selection import default_candidates

    assert "OS" in PROCESSES and parse_model("WN+OS+GM+RW") == ("WN", "GM", "OS", "RW")
    cands = default_candidates()
    assert len(cands) == 63 and not any("OS" in c for c in cands)
    m = NoiseModel.from_continuous("WN+OS", [{"sqrt_q": 1e-3}, {"sigma": 0.1, "f0": 20.0, "tau": 0.2}], 100.0)
    assert m.kinds == ("WN", "OS")


@pytest.mark.parametrize(
    ("kf", "message"),
    [
        ({"sigma": 0.1, "f0": 60.0, "tau": 0.2}, "OS: f0 = 60.0 Hz is not below the Nyquist frequency freq / 2 = 50 Hz"),
        ({"sigma": 0.1, "f0": 0.0, "tau": 0.2}, "OS: f0 must be finite and > 0, got 0.0"),
        ({"sigma": 0.1, "f0": 20.0, "tau": -1.0}, "OS: tau must be finite and > 0, got -1.0"),
    ],
)
def test_bad_parameters(kf, message):
    with pytest.raises(ValueError) as err:
        Oscillator.from_continuous(**kf, freq=100.0)
    assert message in str(err.value) and "\n" not in str(err.value)
