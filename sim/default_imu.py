"""The embedded default IMU: continuous-time (Kalman-filter) noise parameters of a MEMS-grade
gyroscope and accelerometer, in the seed's units, used by ``gmwm run`` and the quick studies.

Values are typical of a consumer/industrial MEMS IMU (angle random walk 0.15 deg/sqrt(h),
bias instability modelled by a Gauss-Markov term, rate random walk, 16-bit quantization).
"""

from __future__ import annotations

DEFAULT_FREQ = 200.0
"""Sampling frequency of the default IMU (Hz)."""

DEFAULT_N = 2**20
"""Samples per channel of ``gmwm run`` and of ``gmwm simulate --imu default`` (5242.88 s at 200 Hz)."""

GYRO_MODEL = "WN+QN+GM+RW"
GYRO_KF = (
    {"sqrt_q": 4.4e-5},  # WN, rad/s/sqrt(Hz)  (0.15 deg/sqrt(h))
    {"Q": 1.0e-5},  # QN, rad/s
    {"sqrt_q": 1.0e-6, "tau": 100.0},  # GM, rad/s/sqrt(s), s
    {"sqrt_q": 2.0e-7},  # RW, rad/s/sqrt(s)
)
GYRO_UNIT = "rad/s"

ACCEL_MODEL = "WN+GM+RW"
ACCEL_KF = (
    {"sqrt_q": 6.0e-4},  # WN, m/s^2/sqrt(Hz)
    {"sqrt_q": 2.0e-5, "tau": 300.0},  # GM
    {"sqrt_q": 3.0e-6},  # RW, m/s^2/sqrt(s)
)
ACCEL_UNIT = "m/s^2"


def default_spec():
    """The default IMU as a specification (:mod:`sim.imu_spec`): the gyro model on the three gyro
    axes, the accelerometer model on the three accelerometer axes."""
    from .imu_spec import spec_from_dict

    def block(model: str, kf, unit: str) -> dict:
        return {"unit": unit, "terms": [{"kind": k, **p} for k, p in zip(model.split("+"), kf, strict=True)]}

    return spec_from_dict(
        {
            "name": "default",
            "title": "embedded default MEMS IMU",
            "freq": DEFAULT_FREQ,
            "duration": DEFAULT_N / DEFAULT_FREQ,
            "gyro": block(GYRO_MODEL, GYRO_KF, GYRO_UNIT),
            "accel": block(ACCEL_MODEL, ACCEL_KF, ACCEL_UNIT),
        },
        origin="sim/default_imu.py",
    )
