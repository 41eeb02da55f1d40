"""Noise processes of the GMWM model family, as exact discrete-time models.

Each process is a small ``equinox.Module`` holding its discrete parameters (seed names) with
conversions to and from the continuous-time Kalman-filter parameters, its closed-form Haar
wavelet variance, and an exact simulator. This package imports nothing else of the project.

Each process registers itself (:mod:`sim.imu_models.registry`); every module of this package is
imported here, so that a new process is one new file.
"""

import importlib as _importlib  # noqa: E402
import pkgutil as _pkgutil  # noqa: E402

from . import x64  # noqa: F401  (first: float64 before any array is made)
from ._base import LOG, LOG_NEG_LOG, Link, NoiseProcess, as_float, check_finite, check_freq, check_positive
from .drift import Drift
from .gauss_markov import GaussMarkov, ar1_haar_wv
from .model import NoiseModel, parse_model
from .quantization_noise import QuantizationNoise
from .random_walk import RandomWalk
from .registry import PROCESSES, register, registered, unregister
from .white_noise import WhiteNoise

for _module in _pkgutil.iter_modules(__path__):
    _importlib.import_module(f"{__name__}.{_module.name}")

__all__ = [
    "Drift",
    "GaussMarkov",
    "LOG",
    "LOG_NEG_LOG",
    "Link",
    "NoiseModel",
    "NoiseProcess",
    "PROCESSES",
    "QuantizationNoise",
    "RandomWalk",
    "WhiteNoise",
    "ar1_haar_wv",
    "as_float",
    "check_finite",
    "check_freq",
    "check_positive",
    "parse_model",
    "register",
    "registered",
    "unregister",
]
