"""The registry of processes: what every process declares, and the interface it must implement."""

import math

import jax.numpy as jnp
import pytest

from sim.imu_models import LOG, LOG_NEG_LOG, PROCESSES, NoiseProcess, register


def test_the_interface_is_abstract():
    assert {
        "theoretical_wv",
        "difference_spectrum",
        "simulate",
        "to_continuous",
        "to_unconstrained",
        "from_unconstrained",
        "link_values",
    } <= NoiseProcess.__abstractmethods__


def test_the_six_processes_are_registered_in_canonical_order():
    assert list(PROCESSES) == ["WN", "QN", "GM", "OS", "RW", "DR"]
    assert [k for k, c in PROCESSES.items() if c.repeatable] == ["GM", "OS"]


@pytest.mark.parametrize("kind", ["WN", "QN", "GM", "RW", "DR"])
def test_declarations_are_complete(kind):
    cls = PROCESSES[kind]
    assert cls.param_names == tuple(cls.param_units) and cls.n_params == len(cls.param_units)
    assert all("◇" in u or u in ("1", "s") for u in (*cls.param_units.values(), *cls.kf_units.values()))
    assert cls.card_title().endswith(f"({kind})") and "<h5>" in cls.help_card and cls.summary
    # link_values is the inverse of each link at the parameters: exp(l) (or exp(-exp(l)) for phi) gives
    # back the discrete and the KF values at a frequency
    proc = cls.from_unconstrained(jnp.linspace(-1.0, -0.5, cls.n_params))
    freq = 50.0
    est, kf = cls.link_values(proc.to_unconstrained(), jnp.log(freq))
    for name, l in zip(cls.param_units, est, strict=True):
        value = abs(float(getattr(proc, name)))
        assert float(cls.param_link(name).inverse(l)) == pytest.approx(value, rel=1e-12)
    for (name, value), l in zip(proc.to_continuous(freq).items(), kf, strict=True):
        assert float(cls.kf_link(name).inverse(l)) == pytest.approx(float(value), rel=1e-12)


def test_links_map_floats_and_arrays_alike():
    for link, l in ((LOG, -3.0), (LOG_NEG_LOG, 0.7)):
        assert link.inverse_float(l) == pytest.approx(float(link.inverse(jnp.float64(l))), rel=1e-15)
    assert LOG.inverse_float(710.0) is None  # beyond float64: unbounded above
    assert LOG_NEG_LOG.inverse_float(800.0) == 0.0 and LOG_NEG_LOG.decreasing
    assert math.isclose(LOG_NEG_LOG.inverse_float(math.log(0.1)), math.exp(-0.1))


def test_bad_registrations_are_refused():
    class Nameless(PROCESSES["WN"]):
        kind = "wn2"

    with pytest.raises(ValueError, match="upper-case name"):
        register(Nameless)
    with pytest.raises(ValueError, match="'WN' is already registered by WhiteNoise"):
        register(type("Again", (PROCESSES["WN"],), {}))
    assert list(PROCESSES) == ["WN", "QN", "GM", "OS", "RW", "DR"]
