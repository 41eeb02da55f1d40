"""Cross-check of conventions against the R `wv` package on the real ADIS16405 recording
(skipped when ../shared is absent). Classic WV and its intervals must agree to 1e-9; the robust
WV agrees when given R's tuning constant c = 4.9734 (what R picks for "eff = 0.6", which in fact
delivers 0.73), within R's own root-finding tolerance, except where R's solver stops off a root."""

import gzip
import json
from pathlib import Path

import jax.numpy as jnp
import pytest

from estimator import wavelet_variance
from estimator.robust import biweight_constants

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
DATA = SHARED / "data" / "adis16405" / "adis16405_run1.csv.gz"
REF = SHARED / "reference" / "adis16405_run1_wv_R.json"

pytestmark = pytest.mark.skipif(not (DATA.exists() and REF.exists()), reason="../shared/ data not present")


@pytest.fixture(scope="module")
def columns():
    with gzip.open(DATA, "rt") as fh:
        names = fh.readline().strip().split(",")
        rows = [line.split(",") for line in fh]
    return {name: jnp.array([float(r[i]) for r in rows]) for i, name in enumerate(names)}


@pytest.fixture(scope="module")
def reference():
    return json.loads(REF.read_text())["series"]


@pytest.mark.parametrize("name", ["gyro_x", "accel_z"])
def test_classic_matches_r_to_1e9(columns, reference, name):
    ref = reference[f"{name}/classic"]
    wv = wavelet_variance(columns[name])
    assert wv.levels == ref["nlevels"]
    assert jnp.array_equal(wv.scales, jnp.array(ref["scales_samples"], dtype=float))
    for key, got in (("variance", wv.nu2), ("ci_low", wv.ci_low), ("ci_high", wv.ci_high)):
        assert float(jnp.max(jnp.abs(got / jnp.array(ref[key]) - 1))) < 1e-9, key


@pytest.mark.parametrize("name", ["gyro_x", "accel_z"])
def test_robust_matches_r_with_r_tuning_constant(columns, reference, name):
    ref = jnp.array(reference[f"{name}/robust"]["variance"])
    wv = wavelet_variance(columns[name], robust=True, tuning=4.973425)
    rel = jnp.abs(wv.nu2 / ref - 1)
    # R solves with optimize() at tolerance ~1.2e-4 on the standardised scale
    assert float(jnp.max(rel[:17])) < 2e-4
    if name == "accel_z":
        # At the top level R's value is not a root of the estimating equation: its Brent search
        # of the squared equation stopped at a local minimum where the equation is far from zero.
        from estimator.robust import _g_and_slope  # noqa: PLC0415

        x = columns[name] - jnp.mean(columns[name])
        tau, m = 2**18, 2**17
        c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(x)])
        t = jnp.arange(tau, x.shape[0] + 1)
        w = ((c[t] - c[t - m]) - (c[t - m] - c[t - tau])) / tau
        a = biweight_constants(4.973425)[0]
        ones = jnp.ones(w.shape, bool)
        g_r = _g_and_slope(w * w, ones, w.shape[0], jnp.float64(4.973425) ** 2, a, jnp.log(ref[17]))[0]
        g_ours = _g_and_slope(w * w, ones, w.shape[0], jnp.float64(4.973425) ** 2, a, jnp.log(wv.nu2[17]))[0]
        assert abs(float(g_r)) > 0.1 and abs(float(g_ours)) < 1e-8
    else:
        assert float(rel[17]) < 2e-4
