"""The ``adis16405-run1`` library grade: the shared unit characterised on run 1. Its chain (a 2-tap
Bartlett filter at 200 Hz, decimated by 2) gives white noise the lag-one correlation 1/6, computed
here by brute force from the simulator's own output, and matches run 1's (where the data are)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sim.chain import apply_chain, internal_samples
from sim.imu_spec import CHANNELS, LIBRARY_DIR, load_spec

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "adis16405" / "adis16405_run1.csv.gz"


def test_every_channel_has_the_chain_and_the_typical_figures_beside_the_fitted_ones():
    spec = load_spec("adis16405-run1")
    raw = json.loads((LIBRARY_DIR / "adis16405-run1.json").read_text())
    for name in CHANNELS:
        ch = spec.channel(name)
        assert (ch.chain.internal_freq, ch.chain.filter, ch.chain.taps, ch.chain.decimation(100.0)) == (
            200.0,
            "bartlett",
            2,
            2,
        )
        wn = raw[name]["terms"][0]
        assert wn["kind"] == "WN" and wn["source"] == "run1_chain_fit"
        assert wn["datasheet"]["typical"]["source"] == "adis_typical"


def test_white_noise_through_the_chain_has_lag_one_one_sixth():
    # h = [1, 2, 1] / 4 decimated by 2: r_h(2) / r_h(0) = (1/16) / (6/16) = 1/6
    chain = load_spec("adis16405-run1").channel("gyro_x").chain
    chain = type(chain)(chain.internal_freq, chain.filter, chain.taps)  # no rounding: the linear part
    n = 2**18
    x = jax.random.normal(jax.random.key(0), (internal_samples(chain, n, 2),))
    y, _ = apply_chain(chain, x, n, 2)
    y = np.asarray(y)
    rho = float(np.sum(y[1:] * y[:-1]) / np.sum(y * y))
    assert rho == pytest.approx(1.0 / 6.0, abs=4.0 / np.sqrt(n))  # SE of a lag-one estimate ~ 1/sqrt(n)
    assert float(np.var(y)) == pytest.approx(6.0 / 16.0, rel=0.01)  # sum h^2


@pytest.mark.skipif(not DATA.is_file(), reason="the shared ADIS16405 recording is not here")
def test_run1_lag_one_matches_the_chain():
    from estimator.chain import lag_one

    with gzip.open(DATA, "rt") as fh:
        data = np.loadtxt(fh, delimiter=",", skiprows=1, usecols=(0, 1))
    for k in range(2):
        assert lag_one(jnp.asarray(data[:, k])) == pytest.approx(1.0 / 6.0, abs=0.003)
