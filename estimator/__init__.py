"""Wavelet variance, GMWM estimation and inference (JAX, float64)."""

from .chi2 import chi2_ppf
from .wavelet_variance import WaveletVariance, default_levels, wavelet_variance

__all__ = ["WaveletVariance", "chi2_ppf", "default_levels", "wavelet_variance"]
