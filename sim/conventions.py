"""What the numbers of a truth file mean: the seed's formulas as names, and the per-channel
``components`` in the layout of ``gmwm fit --json``, so that a truth file and a fit of its data can be
compared key by key (``kind``, ``estimated``, ``kf``, ``units``)."""

from __future__ import annotations

DISCRETE_UNITS = {"sigma2": "◇^2", "gamma2": "◇^2", "phi": "1", "q2": "◇^2", "mu": "◇"}
"""Units of the discrete (estimated) parameters, ``◇`` the channel's unit."""

CONVENTIONS = {
    "dt": "1 / freq (s)",
    "kf": "continuous-time (Kalman-filter) parameters, the model's truth; unit per parameter in 'units'",
    "estimated": "the discrete parameters at freq that GMWM estimates (the values drawn)",
    "units": "the kf units with the channel's unit written out; gmwm fit --json writes ◇ for it",
    "estimated_units": DISCRETE_UNITS,
    "WN": "sigma2 = sqrt_q^2 * freq",
    "QN": "q2 = Q^2",
    "RW": "gamma2 = sqrt_q^2 / freq",
    "DR": "mu = omega / freq",
    "GM": "phi = exp(-dt / tau); sigma2 = sqrt_q^2 * tau / 2 * (1 - phi^2)",
    "components": "the terms drawn (a term with a zero amplitude is not drawn), in the layout of gmwm fit --json",
    "column": "gmwm fit/wv/select with no --column read the first column that is not a time stamp (t)",
}


def components(model, terms, unit: str) -> list[dict]:
    """One entry per drawn term: ``kind``, ``estimated`` (the discrete parameters of ``model``),
    ``kf`` (the continuous ``terms`` as specified) and ``units`` (per KF parameter, ``◇`` -> ``unit``)."""
    if model is None:
        return []
    out = []
    for comp, (kind, kf) in zip(model.components, terms, strict=True):
        out.append(
            {
                "kind": kind,
                "estimated": {k: float(v) for k, v in comp.params.items()},
                "kf": {k: float(v) for k, v in kf.items()},
                "units": {k: u.replace("◇", unit) for k, u in comp.kf_units.items()},
            }
        )
    return out
