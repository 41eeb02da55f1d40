"""Wavelet variance, GMWM estimation, inference and model selection (JAX, float64).

The public API::

    from estimator import fit, fit_many, GMWMFit, wavelet_variance, WaveletVariance
    from estimator import asymptotic_intervals, bootstrap, Intervals, select, Selection

``fit(x, "WN+GM+RW", freq)`` fits a model to a series (or to its :class:`WaveletVariance`),
``fit_many`` a batch of series at once; ``asymptotic_intervals(fit)`` and ``bootstrap(fit, key)``
give 95% intervals of its parameters; ``select(x, freq)`` ranks candidate models by the WIC.
"""

from sim.imu_models import x64  # noqa: F401  (first: float64 before any array is made)

from .chi2 import chi2_ppf
from .gmwm import GMWMFit, fit, fit_many
from .inference import Bootstrap, Intervals, asymptotic_intervals, bootstrap, link_names
from .selection import Selection, default_candidates, select
from .wavelet_variance import WaveletVariance, default_levels, wavelet_variance

__all__ = [
    "Bootstrap",
    "GMWMFit",
    "Intervals",
    "Selection",
    "WaveletVariance",
    "asymptotic_intervals",
    "bootstrap",
    "chi2_ppf",
    "default_candidates",
    "default_levels",
    "fit",
    "fit_many",
    "link_names",
    "select",
    "wavelet_variance",
]
