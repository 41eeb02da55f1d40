"""Noise processes of the GMWM model family, as exact discrete-time models.

Each process is a small ``equinox.Module`` holding its discrete parameters (seed names) with
conversions to and from the continuous-time Kalman-filter parameters, its closed-form Haar
wavelet variance, and an exact simulator. This package imports nothing else of the project.
"""

from . import x64  # noqa: F401  (first: float64 before any array is made)
from ._base import NoiseProcess, check_freq
from .drift import Drift
from .gauss_markov import GaussMarkov, ar1_haar_wv
from .model import PROCESSES, NoiseModel, parse_model
from .quantization_noise import QuantizationNoise
from .random_walk import RandomWalk
from .white_noise import WhiteNoise

__all__ = [
    "Drift",
    "GaussMarkov",
    "NoiseModel",
    "NoiseProcess",
    "PROCESSES",
    "QuantizationNoise",
    "RandomWalk",
    "WhiteNoise",
    "ar1_haar_wv",
    "check_freq",
    "parse_model",
]
