"""The library grades in ``sim/library/``: every file parses, has the agreed keys and SI units, and
its Kalman-filter values follow from the datasheet figures stored beside them.

The conversions are coded here independently of whatever produced the files (and of
``sim.imu_spec``): the test reads JSON only and imports no jax.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

LIBRARY = Path(__file__).resolve().parents[2] / "sim" / "library"
GRADES = ("consumer-mems", "industrial-mems", "tactical-mems", "navigation-grade")
FILES = sorted(LIBRARY.glob("*.json"))

TOP_KEYS = {"name", "title", "description", "freq", "duration", "sources", "gyro", "accel"}
AXIS_BLOCKS = {f"{s}_{a}" for s in ("gyro", "accel") for a in "xyz"}
UNITS = {"gyro": "rad/s", "accel": "m/s^2"}
KF_KEYS = {
    "WN": {"sqrt_q"},
    "RW": {"sqrt_q"},
    "GM": {"sqrt_q", "tau"},
    "QN": {"Q"},
    "DR": {"omega"},
    "OS": {"sigma", "f0", "tau"},
}
DOC_KEYS = {"kind", "source", "datasheet", "note"}
ONCE = ("WN", "RW", "QN", "DR")

G0 = 9.80665  # standard gravity, m/s^2 per g
DEG = math.pi / 180.0
REL = 1e-12

# Datasheet unit -> SI factor, per kind of figure (see sim/library/README.md).
WHITE = {  # -> unit/sqrt(Hz)
    "deg/sqrt(h)": DEG / 60.0,  # ARW: 1 deg/sqrt(h) = (pi/180) rad / sqrt(3600 s)
    "m/s/sqrt(h)": 1.0 / 60.0,  # VRW
    "deg/s/sqrt(Hz)": DEG,
    "ug/sqrt(Hz)": 1e-6 * G0,
}
RANDOM_WALK = {"deg/h/sqrt(h)": DEG / 3600.0 / 60.0, "m/s/h/sqrt(h)": 1.0 / 3600.0 / 60.0}  # -> unit/sqrt(s)
BIAS = {"deg/h": DEG / 3600.0, "deg/s": DEG, "mg": 1e-3 * G0, "ug": 1e-6 * G0}  # -> unit
OSC = {"deg/s (stationary sd)": DEG, "mg (stationary sd)": 1e-3 * G0}  # OS sigma -> unit


def _lsb(value: float, unit: str) -> float:
    """The output step (one LSB) in SI from a printed resolution or scale factor."""
    if unit == "LSB/(deg/s)":
        return DEG / value
    if unit == "LSB/g":
        return G0 / value
    if unit == "deg/s/LSB":
        return value * DEG
    if unit == "mg/LSB":
        return value * 1e-3 * G0
    raise AssertionError(f"no conversion for a resolution in {unit!r}")


def _gm_adev_peak() -> float:
    """max_T ADEV(T) / sigma_b of a first-order Gauss-Markov process (scale-free: T/tau = u).

    AVAR(T) = sigma_b^2 (tau/T)^2 (2T/tau - 3 + 4 exp(-T/tau) - exp(-2T/tau)); golden-section search.
    """

    def f(u: float) -> float:
        return (2.0 * u - 3.0 + 4.0 * math.exp(-u) - math.exp(-2.0 * u)) / (u * u)

    lo, hi = 1.0, 3.0
    r = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(120):
        a, b = hi - r * (hi - lo), lo + r * (hi - lo)
        if f(a) > f(b):
            hi = b
        else:
            lo = a
    return math.sqrt(f(0.5 * (lo + hi)))


GM_PEAK = _gm_adev_peak()


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def _blocks(spec: dict):
    for key in ("gyro", "accel", *sorted(AXIS_BLOCKS & set(spec))):
        yield key, spec[key]


def _terms(spec: dict):
    for key, block in _blocks(spec):
        for i, term in enumerate(block["terms"]):
            yield f"{key}.terms[{i}]", key.split("_")[0], term


def _positive_finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= REL * abs(b)


def test_all_grades_present():
    names = {p.stem for p in FILES}
    assert set(GRADES) <= names, f"missing grades: {sorted(set(GRADES) - names)}"


def test_gm_peak_constant():
    assert GM_PEAK == pytest.approx(0.6173642831, rel=1e-9)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_top_level(path: Path):
    spec = _load(path)
    assert TOP_KEYS <= set(spec), f"missing keys {sorted(TOP_KEYS - set(spec))}"
    assert set(spec) <= TOP_KEYS | AXIS_BLOCKS, f"unknown keys {sorted(set(spec) - TOP_KEYS - AXIS_BLOCKS)}"
    assert spec["name"] == path.stem
    for key in ("title", "description"):
        assert isinstance(spec[key], str) and spec[key].strip()
    assert _positive_finite(spec["freq"]) and 100.0 <= spec["freq"] <= 1000.0
    assert _positive_finite(spec["duration"]) and 3600.0 <= spec["duration"] <= 6 * 3600.0
    assert isinstance(spec["sources"], dict) and spec["sources"]
    for key, text in spec["sources"].items():
        assert isinstance(key, str) and key and isinstance(text, str) and text.strip()
    for key, block in _blocks(spec):
        assert set(block) - {"chain"} == {"unit", "terms"}, f"{key}: keys {sorted(block)}"
        if "chain" in block:  # a signal chain (sim/chain.py): every figure has its source
            chain = block["chain"]
            assert chain.get("source") in spec["sources"], f"{key}.chain: source {chain.get('source')!r}"
            assert isinstance(chain.get("note"), str) and len(chain["note"]) > 40, f"{key}.chain needs a note"
            assert isinstance(chain.get("datasheet"), dict) and chain["datasheet"], f"{key}.chain: no figures"
        assert block["unit"] == UNITS[key.split("_")[0]], f"{key}: unit {block['unit']!r}"
        assert isinstance(block["terms"], list) and block["terms"], f"{key}: no terms"
        kinds = [t.get("kind") for t in block["terms"]]
        for kind in ONCE:
            assert kinds.count(kind) <= 1, f"{key}: {kind} appears {kinds.count(kind)} times"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_terms(path: Path):
    spec = _load(path)
    for at, _sensor, term in _terms(spec):
        kind = term.get("kind")
        assert kind in KF_KEYS, f"{at}: kind {kind!r}"
        params = set(term) - DOC_KEYS
        assert params == KF_KEYS[kind], f"{at}: {kind} takes {sorted(KF_KEYS[kind])}, got {sorted(params)}"
        for k in params:
            assert _positive_finite(term[k]), f"{at}.{k} = {term[k]!r}"
        assert term.get("source") in spec["sources"], f"{at}: source {term.get('source')!r} not in sources"
        sheet = term.get("datasheet")
        assert isinstance(sheet, dict), f"{at}: no datasheet figure"
        assert isinstance(sheet.get("figure"), str) and sheet["figure"].strip(), at
        assert isinstance(sheet.get("unit"), str) and sheet["unit"].strip(), at
        assert _positive_finite(sheet.get("value")), f"{at}: datasheet value {sheet.get('value')!r}"
        if kind in ("GM", "QN", "OS"):  # a modelling choice was made: it must be stated
            assert isinstance(term.get("note"), str) and len(term["note"]) > 40, f"{at}: {kind} needs a note"
        if "note" in term:
            assert isinstance(term["note"], str) and term["note"].strip(), at


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_kf_values_follow_from_datasheet(path: Path):
    """Re-derive every term's KF parameters from its printed figure."""
    spec = _load(path)
    for at, _sensor, term in _terms(spec):
        kind, sheet = term["kind"], term["datasheet"]
        value, unit = sheet["value"], sheet["unit"]
        if kind == "WN":
            assert unit in WHITE, f"{at}: no white-noise conversion for {unit!r}"
            expected = {"sqrt_q": value * WHITE[unit]}
        elif kind == "RW":
            assert unit in RANDOM_WALK, f"{at}: no random-walk conversion for {unit!r}"
            expected = {"sqrt_q": value * RANDOM_WALK[unit]}
        elif kind == "QN":
            expected = {"Q": _lsb(value, unit) / math.sqrt(12.0)}
        elif kind == "GM":
            assert unit in BIAS, f"{at}: no bias conversion for {unit!r}"
            relation = sheet.get("relation")
            assert relation in ("allan_peak", "one_sigma"), f"{at}: relation {relation!r}"
            sigma_b = value * BIAS[unit] / (GM_PEAK if relation == "allan_peak" else 1.0)
            # stationary std sigma_b = sqrt(q tau / 2)
            expected = {"sqrt_q": sigma_b * math.sqrt(2.0 / term["tau"])}
            assert _close(math.sqrt(term["sqrt_q"] ** 2 * term["tau"] / 2.0), sigma_b), at
        elif kind == "OS":  # a fitted resonance: its stationary sd in the data's unit
            assert unit in OSC, f"{at}: no oscillator conversion for {unit!r}"
            expected = {"sigma": value * OSC[unit]}
        else:  # DR: printed as a rate in the SI unit per second
            expected = {"omega": value}
        for k, v in expected.items():
            assert _close(term[k], v), f"{at}.{k} = {term[k]!r}, datasheet {value} {unit} gives {v!r}"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_discrete_parameters_are_sane(path: Path):
    """At the grade's own frequency the discrete parameters are finite, and GM is a slow AR(1)."""
    spec = _load(path)
    f = spec["freq"]
    for at, _sensor, term in _terms(spec):
        if term["kind"] == "WN":
            assert math.isfinite(term["sqrt_q"] ** 2 * f)
        elif term["kind"] == "GM":
            beta = 1.0 / term["tau"]
            phi = math.exp(-beta / f)
            sigma2 = term["sqrt_q"] ** 2 * (1.0 - math.exp(-2.0 * beta / f)) / (2.0 * beta)
            assert 0.0 < phi < 1.0 and sigma2 > 0.0, at
            assert term["tau"] * f >= 100.0, f"{at}: tau = {term['tau']} s is under 100 samples"
            assert spec["duration"] >= 2.0 * term["tau"], f"{at}: recording shorter than 2 tau"


def test_readme_lists_every_grade():
    text = (LIBRARY / "README.md").read_text()
    for path in FILES:
        assert path.stem in text, f"README.md does not mention {path.stem}"
