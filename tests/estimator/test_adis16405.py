"""A fit of the real ADIS16405 recording (100 Hz, quantized), skipped where the data are absent."""

from pathlib import Path

import jax.numpy as jnp
import pytest

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "adis16405" / "adis16405_run1.csv.gz"
pytestmark = pytest.mark.skipif(not DATA.exists(), reason=f"{DATA} is absent")


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_gyro_fit_with_quantization_noise_is_finite_and_converged():
    from estimator.gmwm import fit
    from faces.io import read_column

    x = jnp.asarray(read_column(DATA, "gyro_x"))
    res = fit(x, "WN+QN+GM+RW", 100.0)
    assert bool(res.converged)
    for kf in res.kf():
        for value in kf.values():
            assert bool(jnp.isfinite(value)) and float(value) > 0
    # the fitted WV follows the data to 5% at the 10 smallest scales (3.2% seen), where nu_hat is
    # precise; at the 5 largest, where this 4-term model misses a bump (ratios 0.7-9 seen), it stays
    # inside the empirical 95% interval
    ratio = res.theoretical_wv / res.wv.nu2
    assert float(jnp.max(jnp.abs(jnp.log(ratio[:10])))) < 0.05
    inside = (res.wv.ci_low <= res.theoretical_wv) & (res.theoretical_wv <= res.wv.ci_high)
    assert bool(jnp.all(inside[-5:]))
