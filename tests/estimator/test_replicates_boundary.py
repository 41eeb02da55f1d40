"""The joint fit's boundary flags are a single fit's rule (:func:`estimator.core.at_boundary`): the
amplitude share below ``BOUNDARY_SHARE`` at every scale, or a GM ``log(beta dt)`` within ``CLAMP_TOL``
of its clamp. ``estimator/replicates.py`` once repeated the rule with a literal ``1e-9`` (the same
value); these tests fail if a copy comes back and drifts from the constant. Eager, no fit compiled;
the joint fit's flags against the rule are checked on a fitted joint model in ``test_replicates.py``."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from estimator import core, replicates
from estimator.layout import LOG_BETA_DT_RANGE, layout_of

LAYOUT = layout_of("WN+GM")
SHARES = jnp.ones((2, 8))  # both components carry half the WV at every scale: no share at its boundary


def _flags(log_beta_dt: float):
    u = jnp.zeros(LAYOUT.n_params).at[LAYOUT.gm_log_beta_dt[0]].set(log_beta_dt)
    return np.asarray(replicates.at_boundary(LAYOUT, u, SHARES))


def test_the_joint_fit_uses_the_single_fit_rule():
    assert replicates.at_boundary is core.at_boundary


def test_gm_clamp_is_within_clamp_tol(monkeypatch):
    lo, hi = LOG_BETA_DT_RANGE
    gm = LAYOUT.gm[0]
    assert _flags(lo + 0.5 * core.CLAMP_TOL)[gm] and _flags(hi - 0.5 * core.CLAMP_TOL)[gm]
    assert not _flags(lo + 4 * core.CLAMP_TOL)[gm] and not _flags(hi - 4 * core.CLAMP_TOL)[gm]
    # the tolerance is read from the constant, not a literal
    monkeypatch.setattr(core, "CLAMP_TOL", 1e-6)
    assert _flags(lo + 4e-9)[gm] and _flags(hi - 4e-9)[gm]
