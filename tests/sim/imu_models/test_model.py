"""Model strings and the sum of processes."""

import jax
import jax.numpy as jnp
import pytest

from sim.imu_models import GaussMarkov, NoiseModel, RandomWalk, WhiteNoise, parse_model


def test_parse_canonical_order_and_repeats():
    assert parse_model("WN+QN+GM+GM+RW+DR") == ("WN", "QN", "GM", "GM", "RW", "DR")
    assert parse_model(" rw + gm + wn + gm ") == ("WN", "GM", "GM", "RW")
    assert parse_model("WN+3*GM") == ("WN", "GM", "GM", "GM")
    assert parse_model("2GM+RW") == ("GM", "GM", "RW")


@pytest.mark.parametrize(
    "spec, needle",
    [
        ("WN+AR1", "unknown model term 'AR1'"),
        ("WN++RW", "unknown model term ''"),
        ("WN+WN", "WN may appear at most once"),
        ("", "non-empty"),
        ("0*GM", "unknown model term '0*GM'"),
    ],
)
def test_parse_errors_name_the_term_and_list_valid_ones(spec, needle):
    with pytest.raises(ValueError) as err:
        parse_model(spec)
    assert needle in str(err.value)
    if "unknown" in needle:
        assert "valid terms: WN, QN, GM, OS, RW, DR" in str(err.value)


def test_model_wv_is_sum_and_simulation_is_sum_of_components():
    model = NoiseModel((WhiteNoise(1.0), GaussMarkov(0.9, 0.1), RandomWalk(1e-3)))
    taus = 2.0 ** jnp.arange(1, 10)
    parts = sum(c.theoretical_wv(taus) for c in model.components)
    assert jnp.array_equal(model.theoretical_wv(taus), parts)
    key = jax.random.key(3)
    assert jnp.allclose(model.simulate(key, 500), model.simulate_components(key, 500).sum(0), rtol=0, atol=1e-12)
    assert model.spec == "WN+GM+RW"


def test_from_continuous_sorts_terms_canonically():
    m = NoiseModel.from_continuous("RW+WN", [{"sqrt_q": 1e-5}, {"sqrt_q": 1e-3}], 100.0)
    assert m.kinds == ("WN", "RW")
