"""The fused Levenberg-Marquardt (estimator.lm): its Cholesky solve, its optimum against optimistix's
on small problems with known minima, and fit_many(lm="fused") against fit (optimistix)."""

import jax
import jax.numpy as jnp
import pytest

from estimator.gmwm import LM_SOLVERS, fit, fit_core, fit_many
from estimator.layout import layout_of
from estimator.lm import cholesky_solve, least_squares
from sim.imu_models import NoiseModel


def test_cholesky_solve_matches_a_dense_solve():
    """Leading blocks of a random SPD matrix (p = 1..6, condition ~1e5): the unrolled solve agrees with LU."""
    m = jax.random.normal(jax.random.key(0), (6, 6))
    a_all = m @ m.T + 1e-3 * jnp.eye(6)
    b_all = jax.random.normal(jax.random.key(1), (6,))
    solve = jax.jit(cholesky_solve)
    for p in range(1, 7):
        a, b = a_all[:p, :p], b_all[:p]
        ref = jnp.linalg.solve(a, b)
        assert float(jnp.max(jnp.abs(solve(a, b) - ref) / jnp.max(jnp.abs(ref)))) < 1e-9


def _rosenbrock(u, args):
    return jnp.stack([10.0 * (u[1] - u[0] ** 2), 1.0 - u[0]])


def _decay(u, t):
    """Residuals of y = 2 exp(-0.7 t) + 0.3 against a * exp(-b t) + c (an exact fit: minimum 0)."""
    return u[0] * jnp.exp(-u[1] * t) + u[2] - (2.0 * jnp.exp(-0.7 * t) + 0.3)


@pytest.mark.parametrize("loop", ["while", "scan"])
def test_least_squares_finds_known_minima(loop):
    u, done, n = least_squares(_rosenbrock, jnp.array([-1.2, 1.0]), None, max_steps=200, rtol=1e-12, atol=1e-12, loop=loop)
    assert bool(done) and int(n) < 200
    assert jnp.allclose(u, jnp.array([1.0, 1.0]), rtol=0, atol=1e-10)
    t = jnp.linspace(0.0, 5.0, 12)
    u, done, _ = least_squares(_decay, jnp.array([1.0, 0.2, 0.0]), t, max_steps=100, rtol=1e-12, atol=1e-12, loop=loop)
    assert bool(done)
    assert jnp.allclose(u, jnp.array([2.0, 0.7, 0.3]), rtol=0, atol=1e-9)


def test_least_squares_takes_optimistix_steps():
    """The same trust-region rule and termination: from the same start the iterates, the minimum and
    the number of steps agree with optimistix's LevenbergMarquardt (its QR against our Cholesky)."""
    import optimistix as optx

    t = jnp.linspace(0.0, 5.0, 12)
    u0 = jnp.array([1.0, 0.2, 0.0])
    sol = optx.least_squares(_decay, optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8), u0, args=t, max_steps=100)
    u, done, n = least_squares(_decay, u0, t, max_steps=100, rtol=1e-8, atol=1e-8)
    assert bool(done)
    assert int(n) == int(sol.stats["num_steps"])
    assert jnp.allclose(u, sol.value, rtol=0, atol=1e-9)


def test_least_squares_rejects_bad_loop():
    with pytest.raises(ValueError, match="loop must be one of"):
        least_squares(_rosenbrock, jnp.zeros(2), None, max_steps=2, rtol=1e-8, atol=1e-8, loop="for")


def test_fit_many_rejects_bad_lm():
    with pytest.raises(ValueError, match="lm must be one of"):
        fit_many(jnp.zeros((2, 64)), "WN", 100.0, lm="qr")


@pytest.mark.slow
@pytest.mark.parametrize(
    "spec, kf, n",
    [
        ("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4}], 2**13),
        ("WN+GM+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-4, "tau": 10.0}, {"sqrt_q": 1e-5}], 2**14),
    ],
)
def test_fit_many_fused_matches_fit(spec, kf, n):
    """fit_many(lm="fused") reaches fit's optimum (optimistix): the full model's objective within 1e-9
    relative, the same parameters and convergence flag; every sub-model that both solvers converged
    on within 1e-9 too. (A sub-model neither converges on in max_steps, e.g. a GM that walks towards
    white noise to stand in for an absent WN, stops at a different point of its slow walk.)"""
    model = NoiseModel.from_continuous(spec, kf, 100.0)
    xs = jax.vmap(lambda k: model.simulate(k, n))(jax.random.split(jax.random.key(3), 6))
    fused = fit_many(xs, spec, 100.0, lm="fused")
    layout = layout_of(spec)
    for i in range(xs.shape[0]):
        ref = fit(xs[i], spec, 100.0)
        assert float(jnp.abs(fused.objective[i] - ref.objective) / ref.objective) < 1e-9
        assert jnp.allclose(fused.u[i], ref.u, rtol=0, atol=1e-4)
        assert bool(fused.converged[i]) == bool(ref.converged)
        wv = ref.wv
        cores = [fit_core(wv.nu2, wv.scales, layout, "diag", 4, 64, 1e-8, wv.n, wv.eff, lm)[0] for lm in LM_SOLVERS[:2]]
        both = cores[0].converged & cores[1].converged
        rel = jnp.abs(cores[1].objective - cores[0].objective) / cores[0].objective
        assert float(jnp.max(jnp.where(both, rel, 0.0))) < 1e-9
        assert float(jnp.abs(cores[1].objective[-1] - fused.objective[i]) / fused.objective[i]) < 1e-12
