"""IMU specifications: parsing, validation with clear errors, zero terms not drawn."""

import json

import pytest

from sim.imu_spec import load_spec, spec_from_dict

SPEC = {
    "name": "t",
    "freq": 200.0,
    "duration": 60.0,
    "gyro": {
        "unit": "rad/s",
        "terms": [{"kind": "WN", "sqrt_q": 4e-5, "source": "x"}, {"kind": "GM", "sqrt_q": 1e-6, "tau": 100.0}],
    },
    "accel": {"unit": "m/s^2", "terms": [{"kind": "WN", "sqrt_q": 6e-4}, {"kind": "QN", "Q": 0.0}]},
    "gyro_z": {"terms": [{"kind": "RW", "sqrt_q": 2e-7}]},
}


def test_axes_share_a_block_unless_overridden():
    s = spec_from_dict(SPEC)
    assert s.channel("gyro_x").model == "WN+GM" and s.channel("gyro_y").model == "WN+GM"
    assert s.channel("gyro_z").model == "RW"
    assert s.channel("accel_y").model == "WN+QN"
    # QN with Q = 0 is part of the truth but not drawn.
    assert s.channel("accel_y").noise_model(200.0).spec == "WN"
    truth = s.truth(200.0)
    assert truth["accel_x"]["drawn"] == "WN"
    # Discrete parameters from the seed's formulas: sigma2 = q f for WN.
    assert truth["accel_x"]["discrete"][0]["sigma2"] == pytest.approx(6e-4**2 * 200.0, rel=1e-15)


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"gyro": {"terms": [{"kind": "XX", "sqrt_q": 1.0}]}}, r"gyro.terms\[0\]: unknown kind 'XX'"),
        ({"gyro": {"terms": [{"kind": "WN", "sqrt_q": -1.0}]}}, r"gyro.terms\[0\].sqrt_q: expected a finite, non-negative"),
        ({"gyro": {"terms": [{"kind": "GM", "sqrt_q": 1.0}]}}, r"GM takes the KF parameters \['sqrt_q', 'tau'\]"),
        ({"gyro": {"terms": [{"kind": "WN", "sqrt_q": "big"}]}}, r"expected a number, got 'big'"),
        ({"gyro": {"unit": "deg/s", "terms": []}}, r"gyro_x must be given in rad/s \(SI\), got unit 'deg/s'"),
        ({"freq": 0}, r"freq must be positive"),
        ({"gyro": {"terms": [{"kind": "WN", "sqrt_q": 1.0}, {"kind": "WN", "sqrt_q": 1.0}]}}, "WN appears 2 times"),
        ({"magnetometer": {}}, "unknown key 'magnetometer'"),
    ],
)
def test_bad_specs_name_the_entry(patch, message):
    with pytest.raises(ValueError, match=message):
        spec_from_dict({**SPEC, **patch})


def test_files_and_library_names(tmp_path):
    f = tmp_path / "imu.json"
    f.write_text(json.dumps(SPEC))
    assert load_spec(f).channel("gyro_z").model == "RW"
    y = tmp_path / "imu.yaml"
    y.write_text("freq: 100\ngyro:\n  terms:\n    - {kind: WN, sqrt_q: 1.0e-4}\n")
    assert load_spec(y).channel("gyro_y").model == "WN" and load_spec(y).channel("accel_x").model == ""
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_spec(bad)
    with pytest.raises(ValueError, match="unknown IMU 'no-such-grade'"):
        load_spec("no-such-grade")
