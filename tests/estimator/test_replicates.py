"""The joint fit of replicates and its agreement test (estimator/replicates.py)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.gmwm import fit
from estimator.inference import asymptotic_intervals
from estimator.replicates import fit_replicates, joint_asymptotic_intervals, joint_bootstrap
from sim.imu_models import NoiseModel, RandomWalk, WhiteNoise

FREQ = 100.0
TRUE = NoiseModel((WhiteNoise(1.0), RandomWalk(1e-5)))


def _runs(seed, lengths, odd=None):
    ks = jax.random.split(jax.random.key(seed), len(lengths))
    models = [odd if (odd is not None and i == 0) else TRUE for i in range(len(lengths))]
    return [m.simulate(k, n) for m, k, n in zip(models, ks, lengths, strict=True)]


@pytest.fixture(scope="module")
def joint():
    xs = _runs(3, (2**12, 2**11, 2**13))
    return xs, fit_replicates(xs, "WN+RW", FREQ)


@pytest.mark.slow  # about 20 s each on 2 cores
def test_one_replicate_is_the_single_fit():
    """With one recording the joint pilot, weighting, starts and solver are the single fit's."""
    x = _runs(0, (2**12,))[0]
    single, joint = fit(x, "WN+RW", FREQ), fit_replicates([x], "WN+RW", FREQ)
    np.testing.assert_allclose(joint.u, single.u, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(joint.objective, single.objective, rtol=1e-10)
    np.testing.assert_allclose(joint.p_value, single.p_value, rtol=1e-8)
    np.testing.assert_allclose(joint.cov, single.cov, rtol=1e-12)
    # one run: the agreement statistic is that run's
    np.testing.assert_allclose(joint.agreement_objective, joint.run_objective[0], rtol=1e-12)
    np.testing.assert_allclose(joint.agreement_p_value, joint.run_p_value[0], rtol=1e-10)
    a, b = asymptotic_intervals(single), joint_asymptotic_intervals(joint)
    np.testing.assert_allclose(b.kf_se, a.kf_se, rtol=1e-8)


def test_joint_objective_is_the_sum_over_runs(joint):
    """Brute force: each run's own scales, a block-diagonal V, Q = sum_r sum_j d_rj^2 / V_r,jj."""
    xs, res = joint
    sizes = [w.levels for w in res.wvs]
    assert sizes == [11, 10, 12]  # each run its own default J = floor(log2 N) - 1
    assert res.dof == sum(sizes) - 2
    q = 0.0
    start = 0
    for i, w in enumerate(res.wvs):
        tau = 2.0 ** np.arange(1, w.levels + 1)
        d = np.asarray(w.nu2) - np.asarray(res.model.theoretical_wv(tau))
        block = np.asarray(res.cov)[start : start + w.levels, start : start + w.levels]
        terms = d**2 / np.diag(block)
        q += float(np.sum(terms))
        # the agreement statistic: the scales with eta_j = (N - 2^j + 1) / 2^j >= 8 only
        keep = (w.n - tau + 1) / tau >= 8
        assert keep.sum() == w.levels - 3
        np.testing.assert_allclose(res.run_objective[i], np.sum(terms[keep]), rtol=1e-9)
        # off-diagonal blocks are zero: the recordings are independent
        assert np.all(np.asarray(res.cov)[start : start + w.levels, start + w.levels :] == 0.0)
        start += w.levels
    np.testing.assert_allclose(res.objective, q, rtol=1e-9)
    np.testing.assert_allclose(jnp.sum(res.run_objective), res.agreement_objective, rtol=1e-12)
    # the weighting's V_r is the model covariance for N_r samples (not a pooled N)
    assert np.asarray(res.cov)[0, 0] > np.asarray(res.cov)[21, 21]  # run 1 (N = 4096) is noisier than run 3 (N = 8192)
    assert res.converged
    assert 0.0 < float(res.p_value) < 1.0 and np.all((res.run_p_value > 0) & (res.run_p_value < 1))


@pytest.mark.slow  # about 20 s each on 2 cores
def test_the_joint_fit_is_more_precise_than_each_run(joint):
    """The sandwich SE of the joint fit is below every single run's (the information adds up)."""
    xs, res = joint
    se_joint = joint_asymptotic_intervals(res).kf_se
    for x in xs:
        se = asymptotic_intervals(fit(x, "WN+RW", FREQ)).kf_se
        assert np.all(np.asarray(se_joint) < np.asarray(se))


def test_a_run_with_doubled_white_noise_is_named():
    odd = NoiseModel((WhiteNoise(2.0), RandomWalk(1e-5)))
    res = fit_replicates(_runs(5, (2**12, 2**11, 2**13), odd=odd), "WN+RW", FREQ, names=["a.csv", "b.csv", "c.csv"])
    assert float(res.p_value) < 1e-6 and float(res.agreement_p_value) < 1e-6
    assert int(jnp.argmin(res.run_p_value)) == 0 and float(res.run_p_value[0]) < 1e-6
    d = res.to_dict(["a.csv", "b.csv", "c.csv"])
    worst = d["replicates"][0]["worst_scales"]
    assert d["replicates"][0]["file"] == "a.csv" and d["replicates"][0]["n"] == 2**12
    # WN dominates the small scales: that is where run a departs, upwards
    assert worst[0]["tau"] <= 4 / FREQ and worst[0]["z"] > 5
    assert d["joint_p_value"] == float(res.agreement_p_value)


def test_errors_name_the_replicate():
    xs = _runs(1, (2**10, 2**6))
    with pytest.raises(ValueError, match=r"^b\.csv: levels = 8 is not available for N = 64"):
        fit_replicates(xs, "WN+RW", FREQ, levels=8, names=["a.csv", "b.csv"])
    with pytest.raises(ValueError, match="replicate 2: the series has a non-finite value"):
        fit_replicates([xs[0], xs[1].at[3].set(jnp.nan)], "WN+RW", FREQ)
    with pytest.raises(ValueError, match="non-empty list"):
        fit_replicates([], "WN+RW", FREQ)
    with pytest.raises(ValueError, match="weighting must be one of"):
        fit_replicates(xs, "WN+RW", FREQ, weighting="nope")


@pytest.mark.slow
def test_agreement_null_is_calibrated():
    """Monte Carlo: B = 200 sets of 3 runs (N = 2^12) from one model. Each run's p_r and the
    Satterthwaite p of the sum are uniform: KS distance below its 1% critical value 1.63 / sqrt(B);
    the Bonferroni joint test (whose p has an atom at 1: no KS) rejects 5% within 3 MC SE
    (sqrt(0.05 0.95 / 200) = 0.0154). N = 2^18: results/replicates_agreement.md (5.4%, B = 800)."""
    from validation.study_replicates import ks_distance, simulate_pvalues

    b = 200
    p, p_r, _, _, p_sum = simulate_pvalues(jax.random.key(7), 2**12, 3, b)
    crit = 1.63 / np.sqrt(b)
    assert ks_distance(p_sum) < crit
    for r in range(3):
        assert ks_distance(p_r[:, r]) < crit
    assert abs(float(jnp.mean(p < 0.05)) - 0.05) < 3 * 0.0154


@pytest.mark.slow
def test_joint_bootstrap_matches_the_sandwich():
    """With both terms well identified (RW gamma2 = 1e-3: RW dominates from tau ~ 2^7 on), the
    pooled-model bootstrap's SE (B = 100) agrees with the sandwich within its MC error (the SE of an
    SD from B draws is about SD / sqrt(2 B) = 7%; 25% allows for the asymptotics at N = 2^11..2^13).
    The per-run bootstrap p-values are proper: in [1 / (B + 1), 1]."""
    strong = NoiseModel((WhiteNoise(1.0), RandomWalk(1e-3)))
    ks = jax.random.split(jax.random.key(9), 3)
    xs = [strong.simulate(k, n) for k, n in zip(ks, (2**12, 2**11, 2**13), strict=True)]
    res = fit_replicates(xs, "WN+RW", FREQ)
    b = 100
    boot = joint_bootstrap(res, 0, b)
    asym = joint_asymptotic_intervals(res)
    np.testing.assert_allclose(boot.intervals.kf_se, asym.kf_se, rtol=0.25)
    assert float(jnp.mean(boot.converged)) > 0.95
    assert boot.run_p_value.shape == (3,) and boot.run_objective.shape == (b, 3)
    assert np.all((np.asarray(boot.run_p_value) >= 1 / (b + 1)) & (np.asarray(boot.run_p_value) <= 1.0))


def test_agreement_uses_the_covariance_at_the_joint_fit(joint):
    """Brute force in numpy: each run's p_r is Satterthwaite's g chi2(h) law of Q_r = |W d|^2 on the
    scales with eta >= 8, with Cov(d) = K V K^T, K = I - G (W G)^+ W and V = V(theta_hat) (the model
    covariance at the joint fit, not the weighting's pilot V: see agreement_covariance)."""
    from scipy.linalg import block_diag
    from scipy.special import gammaincc

    from estimator.covariance import model_wv_covariance

    _, res = joint
    taus = [2.0 ** np.arange(1, w.levels + 1) for w in res.wvs]
    tau = np.concatenate(taus)
    v_fit = block_diag(*[np.asarray(model_wv_covariance(res.model.difference_spectrum, w.n, w.levels)) for w in res.wvs])
    v_fit += np.diag((1e-7 * np.concatenate([np.asarray(w.nu2) for w in res.wvs])) ** 2)
    # the pilot's V differs from V(theta_hat): otherwise this test could not tell them apart
    assert np.max(np.abs(np.diag(v_fit) / np.diag(np.asarray(res.cov)) - 1.0)) > 1e-3
    eps = 1e-6
    u = np.asarray(res.u)
    from estimator.layout import layout_of

    layout = layout_of(res.kinds)
    g = np.stack(
        [
            (
                np.asarray(jnp.sum(layout.component_wv(u + eps * e, tau), axis=0))
                - np.asarray(jnp.sum(layout.component_wv(u - eps * e, tau), axis=0))
            )
            / (2 * eps)
            for e in np.eye(u.size)
        ],
        axis=1,
    )
    w = np.asarray(res.whiten)
    k = np.eye(tau.size) - g @ np.linalg.pinv(w @ g) @ w
    b = w @ k @ v_fit @ k.T @ w.T
    nu_hat = np.concatenate([np.asarray(x.nu2) for x in res.wvs])
    r = w @ (nu_hat - np.asarray(res.theoretical_wv))
    start = 0
    for i, wv in enumerate(res.wvs):
        idx = np.arange(start, start + wv.levels)[(wv.n - taus[i] + 1) / taus[i] >= 8]
        start += wv.levels
        q = np.sum(r[idx] ** 2)
        bb = b[np.ix_(idx, idx)]
        mean, var = np.trace(bb), 2 * np.sum(bb * bb)
        p = gammaincc(mean**2 / var, q * mean / var)
        np.testing.assert_allclose(res.run_objective[i], q, rtol=1e-9)
        np.testing.assert_allclose(res.run_p_value[i], p, rtol=1e-5)
    np.testing.assert_allclose(res.agreement_p_value, min(1.0, 3 * float(np.min(res.run_p_value))), rtol=1e-12)


def test_joint_boundary_flags_are_the_single_fit_rule(joint):
    """The joint fit flags components by a single fit's rule (estimator.core.at_boundary: share and
    CLAMP_TOL), on the stacked scales (tests/estimator/test_replicates_boundary.py checks the rule)."""
    from estimator.core import at_boundary
    from estimator.layout import layout_of

    _, res = joint
    want = at_boundary(layout_of("WN+RW"), res.u, res.component_wv)
    np.testing.assert_array_equal(np.asarray(res.at_boundary), np.asarray(want))
