"""``gmwm run``'s fit table (faces/run_table.py): every parameter has its 95% interval, and those
the recording cannot identify (Cramér-Rao relative SD > 50%) are marked and explained."""

from __future__ import annotations

import jax

from estimator.crlb import crlb
from estimator.gmwm import fit
from faces.run_table import HEADERS, NOT_IDENTIFIABLE, fit_rows
from sim.imu_models import NoiseModel


def test_unidentifiable_parameters_are_marked_with_intervals():
    """WN+RW at 100 Hz with N = 4096: the random walk's bound is far above 50% (checked here from
    the CRLB itself), the white noise's far below; the RW row says so, the WN row does not, both
    carry an interval, and the note under the table names the RW."""
    freq, n = 100.0, 4096
    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-5}], freq)
    rel = crlb(model, freq, n).kf_rel_sd
    assert float(rel[0]) < 0.05 and float(rel[1]) > 0.5
    res = fit(model.simulate(jax.random.key(1), n), "WN+RW", freq)
    rows, notes = fit_rows(res, model, freq, n, "rad/s")
    col = {h: i for i, h in enumerate(HEADERS)}
    wn, rw = rows
    assert wn[col["note"]] == "" and rw[col["note"]] == NOT_IDENTIFIABLE
    assert wn[col["95% CI"]].startswith("[") and rw[col["95% CI"]].startswith("[")
    assert rw[col["CRLB rel. SD"]] == f"{float(rel[1]):.1%}"
    assert any("RW.sqrt_q" in line and NOT_IDENTIFIABLE in line for line in notes)
    assert not any("WN.sqrt_q" in line for line in notes)
