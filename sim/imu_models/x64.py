"""float64 for the whole project, switched on in this one place.

The noise processes, the wavelet variance and the GMWM fit need float64 (an AR(1) coefficient
within 1e-12 of 1, sums of squares over 2^20 samples). JAX starts in float32 and reads the switch
when an array is first made, so it must be on before any module builds one: this module is
imported first by ``sim.imu_models`` (which every noise, estimator and validation module imports),
by ``sim.signals`` (the physics path, which does not need the noise models) and by ``estimator``
and is the only place that sets it (``tests/test_house.py`` checks both).
"""

import jax

jax.config.update("jax_enable_x64", True)
