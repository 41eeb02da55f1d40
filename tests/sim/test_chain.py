"""The IMU signal chain in simulation (sim/chain.py): filters against independent references, the
decimation, rounding and saturation against explicit loops, bad input, and the no-chain path
unchanged byte for byte."""

from __future__ import annotations

import hashlib
import json
import math

import jax
import numpy as np
import pytest
import scipy.signal

from sim.chain import Chain, apply_chain, butterworth_sos, parse_chain, sosfilt
from sim.dataset import generate
from sim.imu_spec import load_spec, spec_from_dict


def test_butterworth_magnitude_is_the_bilinear_closed_form():
    """|H|^2 = 1 / (1 + (tan(pi f / fs) / tan(pi fc / fs))^(2n)) exactly, for the bilinear transform of a
    prewarped Butterworth; DC gain 1 and -3 dB at the cutoff."""
    fs = 800.0
    for order, fc in ((1, 50.0), (2, 40.0), (3, 120.0), (4, 33.0), (5, 300.0)):
        ch = parse_chain({"internal_freq": fs, "filter": {"kind": "butterworth", "order": order, "cutoff": fc}}, "t")
        f = np.linspace(0.0, 0.499, 301)
        ref = 1.0 / (1.0 + (np.tan(np.pi * f) / np.tan(np.pi * fc / fs)) ** (2 * order))
        np.testing.assert_allclose(np.asarray(ch.gain2(f)), ref, rtol=1e-11, atol=1e-14)
        assert float(ch.gain2(fc / fs)) == pytest.approx(0.5, rel=1e-12)


def test_butterworth_against_scipy_and_its_impulse():
    fs, order, fc = 800.0, 4, 60.0
    b, a = butterworth_sos(order, fc, fs)
    sos_ref = scipy.signal.butter(order, fc, fs=fs, output="sos")
    x = np.random.default_rng(0).standard_normal(2000)
    y = np.asarray(sosfilt(b, a, x))
    np.testing.assert_allclose(y, scipy.signal.sosfilt(sos_ref, x), rtol=1e-10, atol=1e-12)
    ch = Chain(fs, "butterworth", order=order, cutoff=fc)
    h = np.asarray(ch.impulse())
    full = scipy.signal.sosfilt(sos_ref, np.eye(1, 4000)[0])
    np.testing.assert_allclose(h, full[: h.size], rtol=1e-10, atol=1e-15)
    assert np.abs(full[h.size :]).sum() <= 1.01e-12 * np.abs(full).sum()


def test_fir_impulses_and_gains():
    box = Chain(800.0, "boxcar", taps=5)
    bart = Chain(800.0, "bartlett", taps=7)
    np.testing.assert_allclose(np.asarray(box.impulse()), np.full(5, 0.2))
    tri = np.convolve(np.full(7, 1 / 7), np.full(7, 1 / 7))
    np.testing.assert_allclose(np.asarray(bart.impulse()), tri, rtol=1e-15)
    f = np.linspace(0.0, 0.5, 97)
    for ch in (box, bart):
        h = np.asarray(ch.impulse())
        ref = np.abs(np.exp(-2j * np.pi * np.outer(f, np.arange(h.size))) @ h) ** 2
        np.testing.assert_allclose(np.asarray(ch.gain2(f)), ref, rtol=1e-11, atol=1e-15)


def test_apply_chain_matches_an_explicit_loop():
    ch = Chain(400.0, "bartlett", taps=3, lsb=0.05, range=0.6)
    d, n = 4, 200
    h = np.asarray(ch.impulse())
    x = np.random.default_rng(1).standard_normal((n - 1) * d + h.size) * 0.4
    out, clipped = apply_chain(ch, jax.numpy.asarray(x), n, d, signal=0.1)
    ref = np.empty(n)
    for k in range(n):
        i = h.size - 1 + k * d
        ref[k] = sum(h[lag] * x[i - lag] for lag in range(h.size)) + 0.1
    n_clip = int(np.sum(np.abs(ref) > 0.6))
    ref = 0.05 * np.round(np.clip(ref, -0.6, 0.6) / 0.05)
    np.testing.assert_allclose(np.asarray(out), ref, rtol=0, atol=1e-15)
    assert int(clipped) == n_clip > 0


def _spec(chain: dict, freq=100.0, accel_chain=None):
    raw = {
        "name": "t",
        "freq": freq,
        "duration": 10.0,
        "gyro": {"terms": [{"kind": "WN", "sqrt_q": 1e-3}], "chain": chain},
        "accel": {"terms": [{"kind": "WN", "sqrt_q": 1e-2}]},
    }
    if accel_chain is not None:
        raw["accel"]["chain"] = accel_chain
    return spec_from_dict(raw)


@pytest.mark.parametrize(
    ("chain", "message"),
    [
        (
            {"internal_freq": 819.2, "filter": {"kind": "bartlett", "taps": 4}},
            "internal_freq / freq = 819.2 / 100 = 8.192 is not an integer",
        ),
        (
            {"internal_freq": 800.0, "filter": {"kind": "butterworth", "order": 2, "cutoff": 450.0}},
            "450 Hz is not below the internal Nyquist frequency internal_freq / 2 = 400 Hz",
        ),
        ({"internal_freq": 800.0, "lsb": 0}, "lsb: the output step must be a finite number > 0"),
        ({"internal_freq": 800.0, "lsb": -1e-3}, "got -0.001"),
        ({"internal_freq": 800.0, "filter": {"kind": "median", "taps": 3}}, "expected one of none, boxcar"),
        ({"internal_freq": 800.0, "filter": {"kind": "boxcar", "taps": 0}}, "taps: expected an integer in 1..4096"),
    ],
)
def test_bad_chains_name_the_value_and_the_limit(chain, message):
    with pytest.raises(ValueError, match="chain") as err:
        _spec(chain)
    assert message in str(err.value)


def test_range_below_the_signal_scale_is_an_error(tmp_path):
    # the static bench's accelerometer z reads gravity, 9.8 m/s^2: a 5 m/s^2 range cannot hold it
    spec = _spec({"internal_freq": 200.0}, accel_chain={"internal_freq": 200.0, "range": 5.0})
    with pytest.raises(ValueError, match=r"accel_z: chain range 5 is not above the signal's scale max\|true value\| = 9.8"):
        generate(tmp_path / "d", imu=spec, n=100)
    assert not (tmp_path / "d" / "truth.json").exists()


def test_decimation_checked_at_generate_time(tmp_path):
    spec = _spec({"internal_freq": 800.0})
    with pytest.raises(ValueError, match="800 / 300 = 2.66667 is not an integer"):
        generate(tmp_path / "d", imu=spec, freq=300.0, n=100)


def test_no_chain_dataset_is_byte_for_byte_todays():
    """Golden hashes of the data files generated by the starting commit (82c5f6f, before sim/chain.py):
    ``generate(out, imu="industrial-mems", n=3000, seed=7, formats=("csv", "npz"))``."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        generate(out, imu="industrial-mems", n=3000, seed=7, formats=("csv", "npz"))
        assert hashlib.sha256((out / "imu.csv").read_bytes()).hexdigest() == (
            "9354a7fccb3fda075d4b11649a26926ded486242dc3f0bc14c1e6c929e833ab8"
        )
        assert hashlib.sha256((out / "imu.npz").read_bytes()).hexdigest() == (
            "9619c204e2e8a468bfac563a88c48628180e8943e5c26ba5a0bdec7e46e9f88e"
        )
        # truth.json has gained keys since that commit (components, conventions, saturation, the
        # scene's provenance: issues 19 and 20), so only its chain-free shape is checked here.
        truth = json.loads((out / "truth.json").read_text())
        assert all("chain" not in ch for ch in truth["channels"].values())


def test_adis16405_grade_dataset(tmp_path):
    """The library grade with its chain: gyro values on the 0.05 deg/s grid, the truth records the
    chain and the clipped count, noise drawn at 800 Hz (its discrete WN variance is q * 800)."""
    spec = load_spec("adis16405")
    truth = generate(tmp_path / "a", imu=spec, n=4000, seed=1, formats=("npz",))
    data = np.load(tmp_path / "a" / "imu.npz")["data"]
    lsb = 0.05 * math.pi / 180
    steps = data[:, 0] / lsb
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    g = truth["channels"]["gyro_x"]
    assert g["chain"]["decimation"] == 8 and g["chain"]["clipped"] == {"imu": 0}
    assert g["discrete_internal"][0]["sigma2"] == pytest.approx((0.05 * math.pi / 180) ** 2 * 800.0, rel=1e-14)
    # white noise through a 7-tap Bartlett filter decimated by 8: lag-one correlation 35/231
    x = data[:, 0] - data[:, 0].mean()
    rho1 = float(x[1:] @ x[:-1] / (x @ x))
    assert abs(rho1 - 35 / 231) < 4.0 / math.sqrt(x.size)


def test_saturation_is_counted_in_truth(tmp_path):
    spec = _spec({"internal_freq": 200.0, "range": 0.01})  # gyro sd ~ 0.014 rad/s > range
    truth = generate(tmp_path / "s", imu=spec, n=2000, seed=3, formats=("npz",))
    data = np.load(tmp_path / "s" / "imu.npz")["data"]
    clipped = truth["channels"]["gyro_x"]["chain"]["clipped"]["imu"]
    assert clipped == int(np.sum(np.abs(data[:, 0]) == 0.01)) and clipped > 100
    assert "chain" not in truth["channels"]["accel_x"]
