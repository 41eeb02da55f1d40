"""The process registry drives everything: a toy process defined and registered here, and nowhere
else, flows through model strings, an IMU specification, ``gmwm fit --json`` (with asymptotic
intervals), the selection candidates and ``select``, a study table and the app's model boxes and
help cards; once unregistered it is gone.

The toy is MA(1) noise with a fixed coefficient, ``x_k = e_k + e_{k-1}``, ``e_k ~ N(0, sigma2)``
(KF: ``sigma2 = q f`` like white noise, ``sqrt_q`` [◇/√Hz]). Its autocovariance is
``s(0) = 2 sigma2``, ``s(1) = sigma2``, so its Haar wavelet variance at scale ``tau = 2m`` is
``(2m s(0) + 2 (2m - 3) s(1)) / tau^2 = sigma2 (4 tau - 6) / tau^2`` (the adjacent products of the
Haar filter sum to ``2m - 3``), checked below against the brute-force double sum; the spectrum of
its first difference is ``4 sin^2(pi f) 4 cos^2(pi f) sigma2 = 4 sin^2(2 pi f) sigma2``.
"""

from __future__ import annotations

import json
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import pytest

from sim.imu_models import (
    PROCESSES,
    NoiseModel,
    NoiseProcess,
    as_float,
    check_freq,
    check_positive,
    parse_model,
    register,
    registered,
)

FREQ = 100.0
N = 4096
SQRT_Q = 2e-3


class MovingAverage(NoiseProcess):
    """Toy MA(1) noise ``x_k = e_k + e_{k-1}`` with innovation variance ``sigma2`` (◇^2)."""

    sigma2: jax.Array = eqx.field(converter=as_float)

    kind: ClassVar[str] = "MA"
    order: ClassVar[int] = 60
    title: ClassVar[str] = "Moving Average"
    summary: ClassVar[str] = "toy MA(1) noise of the registry test."
    param_units: ClassVar[dict[str, str]] = {"sigma2": "◇^2"}
    kf_units: ClassVar[dict[str, str]] = {"sqrt_q": "◇/√Hz"}
    help_card: ClassVar[str] = r"<p>$$x_k = e_k + e_{k-1}, \qquad e_k \sim \mathcal{N}(0, q f)$$</p>"

    def __check_init__(self):
        check_positive(self.kind, "sigma2", self.sigma2)

    @classmethod
    def from_continuous(cls, sqrt_q, freq) -> MovingAverage:
        check_freq(freq)
        check_positive(cls.kind, "sqrt_q", sqrt_q)
        return cls(jnp.square(as_float(sqrt_q)) * freq)

    def to_continuous(self, freq):
        check_freq(freq)
        return {"sqrt_q": jnp.sqrt(self.sigma2 / freq)}

    def difference_spectrum(self, f):
        return 4.0 * jnp.square(jnp.sin(2.0 * jnp.pi * as_float(f))) * self.sigma2

    def theoretical_wv(self, tau):
        tau = as_float(tau)
        return self.sigma2 * (4.0 * tau - 6.0) / (tau * tau)

    def simulate(self, key, n: int):
        e = jnp.sqrt(self.sigma2) * jax.random.normal(key, (n + 1,), dtype=self.sigma2.dtype)
        return e[1:] + e[:-1]

    def to_unconstrained(self):
        return jnp.log(self.sigma2)[None]

    @classmethod
    def from_unconstrained(cls, u) -> MovingAverage:
        return cls(jnp.exp(u[0]))

    @classmethod
    def link_values(cls, v, log_f):
        return [v[0]], [0.5 * (v[0] - log_f)]


@pytest.fixture(scope="module")
def toy():
    with registered(MovingAverage) as cls:
        yield cls
    assert "MA" not in PROCESSES


def test_toy_wv_against_the_brute_force_sum(toy):
    proc = toy(1.7)
    for j in range(1, 8):
        tau = 2**j
        m = tau // 2
        h = [1.0] * m + [-1.0] * m
        acov = {0: 2.0 * 1.7, 1: 1.7, -1: 1.7}
        brute = sum(h[i] * h[k] * acov.get(i - k, 0.0) for i in range(tau) for k in range(tau)) / tau**2
        assert float(proc.theoretical_wv(tau)) == pytest.approx(brute, rel=1e-13)


def test_model_strings_and_imu_spec(toy):
    from sim.imu_spec import spec_from_dict

    assert parse_model("ma+WN") == ("WN", "MA")  # canonical order: by the declared order
    with pytest.raises(ValueError, match="MA may appear at most once"):
        parse_model("MA+MA")
    spec = spec_from_dict({"name": "toy", "gyro": {"unit": "rad/s", "terms": [{"kind": "MA", "sqrt_q": SQRT_Q}]}})
    model = spec.channel("gyro_x").noise_model(FREQ)
    assert model.kinds == ("MA",)
    assert float(model.to_continuous(FREQ)[0]["sqrt_q"]) == pytest.approx(SQRT_Q, rel=1e-15)
    with pytest.raises(ValueError, match="MA takes the KF parameters"):
        spec_from_dict({"name": "toy", "gyro": {"terms": [{"kind": "MA", "tau": 1.0}]}})


@pytest.fixture(scope="module")
def series(toy, tmp_path_factory):
    model = NoiseModel.from_continuous("MA", [{"sqrt_q": SQRT_Q}], FREQ)
    x = model.simulate(jax.random.key(4), N)
    f = tmp_path_factory.mktemp("toy") / "toy.csv"
    f.write_text("x\n" + "\n".join(f"{float(v):.17e}" for v in x) + "\n")
    return x, f


def test_gmwm_fit_json_with_asymptotic_intervals(series, capsys):
    from faces.cli import main

    _, f = series
    assert main(["fit", str(f), "--column", "x", "--freq", str(FREQ), "--model", "MA", "--ci", "asymptotic", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    (comp,) = d["components"]
    assert comp["kind"] == "MA" and comp["units"] == {"sqrt_q": "◇/√Hz"} and not comp["at_boundary"]
    lo, hi = comp["ci"]["sqrt_q"]
    est = comp["kf"]["sqrt_q"]
    # the estimate is consistent: sigma2's relative SE at N = 4096 is about 2%, the interval holds the truth
    assert lo < est < hi and lo < SQRT_Q < hi and hi / lo < 1.3
    assert comp["estimated"]["sigma2"] == pytest.approx(est**2 * FREQ, rel=1e-12)
    assert d["inference"]["method"] == "asymptotic" and d["p_value"] is not None


def test_selection_candidates(toy):
    from estimator.selection import default_candidates, parse_candidates

    cands = default_candidates(max_gm=1)
    assert ("MA",) in cands and ("WN", "QN", "GM", "RW", "DR", "MA") in cands
    assert len(cands) == 2**6 - 1  # each of the six kinds present or not (GM at most once here)
    assert parse_candidates("MA,WN+MA") == [("MA",), ("WN", "MA")]


@pytest.mark.slow  # compiles the fit of the union WN+MA and the candidates' core (~60 s on a loaded 2-core CPU)
def test_select(series):
    from estimator.selection import select

    x, _ = series
    sel = select(x, FREQ, ["WN", "MA"])
    assert sel.best == "MA"  # its WV (4 tau - 6) / tau^2 is not white noise's 1 / tau at the small scales
    d = sel.to_dict()
    (comp,) = d["ranking"][0]["components"]
    assert comp["kind"] == "MA" and comp["ci"]["sqrt_q"][0] < SQRT_Q < comp["ci"]["sqrt_q"][1]


def test_study_table_row(series):
    from estimator.gmwm import fit
    from validation.report import summary_markdown
    from validation.study import FreqResult, StudyResult, study_from_dict, summarize

    study = study_from_dict(
        {"name": "toy", "freqs": [FREQ], "samples": N, "replications": 3, "terms": [{"kind": "MA", "sqrt_q": SQRT_Q}]}
    )
    assert [(label, name) for _, label, name, _ in study.parameters()] == [("MA", "sqrt_q")]
    model = study.noise_model(FREQ)
    fits = [fit(model.simulate(jax.random.key(k), N), "MA", FREQ) for k in range(3)]
    est = [float(r.kf()[0]["sqrt_q"]) for r in fits]
    fr = FreqResult(FREQ, N, [est], [True] * 3, [[False]] * 3, [float(r.objective) for r in fits], 0.0)
    (row,) = summarize(study, fr)
    assert (row.label, row.name, row.truth) == ("MA", "sqrt_q", SQRT_Q)
    assert row.bias == pytest.approx(sum(e / SQRT_Q - 1 for e in est) / 3, rel=1e-12)
    assert abs(row.bias) < 0.05 and row.identifiable
    assert "| MA.sqrt_q |" in summary_markdown(StudyResult(study, [fr]), figures=False)


def test_app_model_boxes_and_help(toy):
    from app import help, results

    assert "MA" in results.model_boxes()
    assert results.model_string(["MA", "GM", "WN"], 2) == "WN+GM+GM+MA"
    assert help.cards()["MA"] == ("Moving Average (MA)", toy.help_card)
    assert "<b>MA - Moving Average</b>" in help.intro()
    pytest.importorskip("shiny")
    from app.server import build_ui

    html = str(build_ui())
    assert 'value="MA"' in html and "Moving Average (MA)" in html


def test_report_rows_of_the_toy(toy):
    from estimator import report

    d = {
        "components": [
            {
                "kind": "MA",
                "estimated": {"sigma2": 4e-4},
                "kf": {"sqrt_q": 2e-3},
                "units": dict(toy.kf_units),
                "at_boundary": False,
                "ci": {"sqrt_q": [1e-3, None]},
                "estimated_ci": {"sigma2": [1e-4, None]},
            }
        ],
        "inference": {"method": "asymptotic", "level": 0.95},
    }
    head, rows = report.kf_table(d, "rad/s")
    assert rows == [["MA", "sqrt_q", "2.000000e-03", "[1.0000e-03, inf)", "rad/s/√Hz"]]
    assert head[-2] == "95% CI (asymptotic)"


def test_registration_is_checked_and_undone(toy):
    class Other(MovingAverage):
        kind: ClassVar[str] = "MA"

    with pytest.raises(ValueError, match="'MA' is already registered by MovingAverage"):
        register(Other)
    Other.kind = "MB"
    with registered(Other):
        assert list(PROCESSES)[-2:] == ["MA", "MB"] and parse_model("MB+MA") == ("MA", "MB")
    assert "MB" not in PROCESSES and "MA" in PROCESSES
    with pytest.raises(ValueError, match="unknown model term 'MB'"):
        parse_model("WN+MB")
