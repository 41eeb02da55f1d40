"""IMU specifications: the continuous-time noise model of each channel, from a JSON or YAML file.

A specification (the format of the library grades in ``sim/library/``)::

    {"name": "industrial-mems", "title": "...", "freq": 100.0, "duration": 7200.0,
     "gyro":  {"unit": "rad/s",  "terms": [{"kind": "WN", "sqrt_q": 3.5e-4},
                                           {"kind": "GM", "sqrt_q": 2e-6, "tau": 100.0},
                                           {"kind": "RW", "sqrt_q": 1e-6}]},
     "accel": {"unit": "m/s^2", "terms": [...]},
     "gyro_z": {...}}

``gyro`` and ``accel`` apply to the x, y and z axes alike; ``gyro_x`` ... ``accel_z`` override one
axis. Terms carry the KF parameters of the GMWM application (SI units): WN ``sqrt_q``
[unit/sqrt(Hz)], RW ``sqrt_q`` [unit/sqrt(s)], GM ``sqrt_q`` [unit/sqrt(s)] and ``tau`` [s],
DR ``omega`` [unit/s], QN ``Q`` [unit]; any other key of a term (``source``, ``datasheet``,
``note``) is documentation. A channel with no terms is noise-free.

A sensor block may carry a ``chain`` (internal rate, filter, LSB, range; see :mod:`sim.chain`):
its noise is then drawn at the internal rate and passed through the chain. Without one, nothing
changes (today's exact path).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .chain import Chain, parse_chain
from .conventions import components
from .files import read_config
from .imu_models import PROCESSES, NoiseModel

LIBRARY_DIR = Path(__file__).resolve().parent / "library"
DEFAULT_GRADE = "industrial-mems"
"""What ``gmwm simulate`` draws when no ``--imu`` is given (a library grade, 100 Hz, 2 h)."""
DEFAULT_IMU = "default"
"""``--imu default``: the embedded default IMU of ``gmwm run`` (sim/default_imu.py, 200 Hz)."""
AXES = ("x", "y", "z")
CHANNELS = tuple(f"{s}_{a}" for s in ("gyro", "accel") for a in AXES)
UNITS = {"gyro": "rad/s", "accel": "m/s^2"}
_DOC_KEYS = {"kind", "source", "datasheet", "note", "notes"}


@dataclass(frozen=True)
class ChannelSpec:
    """One channel's noise: a model string and its KF table, in the signal's unit."""

    channel: str
    unit: str
    terms: tuple[tuple[str, dict[str, float]], ...]
    chain: Chain | None = None
    """The signal chain (:mod:`sim.chain`), or None: the noise is sampled at the output rate."""

    @property
    def model(self) -> str:
        return "+".join(kind for kind, _ in self.terms)

    def active_terms(self) -> tuple[tuple[str, dict[str, float]], ...]:
        """The terms with a non-zero amplitude: a zero term is not drawn (a process's ``kf_positive``
        parameters, GM's tau, are not amplitudes)."""
        return tuple(
            (k, p) for k, p in self.terms if any(v != 0 for name, v in p.items() if name not in PROCESSES[k].kf_positive)
        )

    def noise_model(self, freq: float) -> NoiseModel | None:
        """The discrete model at ``freq`` of the active terms; ``None`` when the channel is noise-free."""
        active = self.active_terms()
        if not active:
            return None
        return NoiseModel.from_continuous("+".join(k for k, _ in active), [p for _, p in active], freq)


@dataclass(frozen=True)
class IMUSpec:
    """A whole IMU: six channels, the recording's default frequency (Hz) and duration (s)."""

    name: str
    title: str
    freq: float | None
    duration: float | None
    channels: tuple[ChannelSpec, ...]
    sources: dict[str, str]
    origin: str
    """Where it came from: a file path or ``library:NAME``."""
    range: dict[str, float] = field(default_factory=dict)
    """Full-scale output range per sensor (``{"gyro": rad/s, "accel": m/s^2}``, optional key
    ``range`` of the file): the measured output saturates at +-range."""

    def channel(self, name: str) -> ChannelSpec:
        for c in self.channels:
            if c.channel == name:
                return c
        raise ValueError(f"no channel {name!r}; channels: {', '.join(CHANNELS)}")

    def truth(self, freq: float) -> dict:
        """Continuous and discrete parameters of every channel at ``freq``, for the truth file."""
        out = {}
        for c in self.channels:
            model = c.noise_model(freq)
            discrete = []
            if model is not None:
                discrete = [{k: float(v) for k, v in comp.params.items()} for comp in model.components]
            out[c.channel] = {
                "unit": c.unit,
                "model": c.model,
                "kf": [{"kind": k, **p} for k, p in c.terms],
                "drawn": model.spec if model is not None else "",
                "discrete": [{"kind": comp.kind, **d} for comp, d in zip(model.components, discrete, strict=True)]
                if model is not None
                else [],
                "components": components(model, c.active_terms(), c.unit),  # the layout of gmwm fit --json
            }
            if c.chain is not None:
                out[c.channel] |= _chain_truth(c, freq)
        return out


def _chain_truth(c: ChannelSpec, freq: float) -> dict:
    """The chain and the discrete parameters actually drawn, at the internal rate."""
    model = c.noise_model(c.chain.internal_freq)
    discrete = (
        []
        if model is None
        else [{"kind": comp.kind, **{k: float(v) for k, v in comp.params.items()}} for comp in model.components]
    )
    return {"chain": c.chain.to_dict(freq), "discrete_internal": discrete}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{where}: expected a finite, non-negative number, got {value!r}")
    return value


def parse_terms(block, where: str) -> tuple[tuple[str, dict[str, float]], ...]:
    if not isinstance(block, Mapping) or "terms" not in block:
        raise ValueError(f"{where}: expected an object with a 'terms' list, got {block!r}")
    terms = block["terms"]
    if not isinstance(terms, list):
        raise ValueError(f"{where}.terms: expected a list of terms, got {terms!r}")
    out = []
    for i, term in enumerate(terms):
        at = f"{where}.terms[{i}]"
        if not isinstance(term, Mapping) or "kind" not in term:
            raise ValueError(f"{at}: expected an object with a 'kind' (one of {', '.join(PROCESSES)}), got {term!r}")
        kind = str(term["kind"]).upper()
        if kind not in PROCESSES:
            raise ValueError(f"{at}: unknown kind {term['kind']!r}; expected one of {', '.join(PROCESSES)}")
        expected = set(PROCESSES[kind].kf_units)
        given = {k for k in term if k not in _DOC_KEYS}
        if given != expected:
            raise ValueError(f"{at}: {kind} takes the KF parameters {sorted(expected)}, got {sorted(given)}")
        params = {k: _number(term[k], f"{at}.{k}") for k in sorted(expected)}
        for name in PROCESSES[kind].kf_positive:
            if params[name] == 0:
                raise ValueError(f"{at}.{name}: {PROCESSES[kind].title} {name} must be positive, got 0")
        out.append((kind, params))
    kinds = [k for k, _ in out]
    for kind, cls in PROCESSES.items():
        if not cls.repeatable and kinds.count(kind) > 1:
            raise ValueError(f"{where}: {kind} appears {kinds.count(kind)} times; it may appear at most once")
    return tuple(out)


def _check_nyquist(terms, rate, internal: bool, where: str) -> None:
    """A term's frequency (OS's f0) must lie below the Nyquist frequency of the rate it is sampled at:
    the chain's internal_freq, else the spec's freq (unchecked here when the spec gives none)."""
    if rate is None:
        return
    for i, (kind, params) in enumerate(terms):
        for name in PROCESSES[kind].kf_below_nyquist:
            if not params[name] < 0.5 * float(rate):
                which = "the chain's internal_freq" if internal else "freq"
                raise ValueError(
                    f"{where}.terms[{i}].{name}: {params[name]:g} Hz is not below the Nyquist frequency "
                    f"{which} / 2 = {0.5 * float(rate):g} Hz of the rate the {kind} term is sampled at"
                )


def spec_from_dict(raw: Mapping, origin: str = "<dict>") -> IMUSpec:
    """Validate a specification (see the module docstring); errors name the bad entry."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{origin}: an IMU specification is an object, got {type(raw).__name__}")
    known = {"name", "title", "description", "freq", "duration", "sources", "range", "gyro", "accel", *CHANNELS}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"{origin}: unknown key {unknown[0]!r}; expected some of {', '.join(sorted(known))}")
    freq = raw.get("freq")
    duration = raw.get("duration")
    if freq is not None and not _number(freq, f"{origin}: freq") > 0:
        raise ValueError(f"{origin}: freq must be positive (Hz), got {freq!r}")
    if duration is not None and not _number(duration, f"{origin}: duration") > 0:
        raise ValueError(f"{origin}: duration must be positive (s), got {duration!r}")
    channels = []
    for name in CHANNELS:
        sensor = name.split("_")[0]
        block = raw.get(name, raw.get(sensor))
        if block is None:
            channels.append(ChannelSpec(name, UNITS[sensor], ()))
            continue
        unit = block.get("unit", UNITS[sensor]) if isinstance(block, Mapping) else UNITS[sensor]
        if unit != UNITS[sensor]:
            raise ValueError(f"{origin}: {name} must be given in {UNITS[sensor]} (SI), got unit {unit!r}")
        where = f"{origin}: {name if name in raw else sensor}"
        chain = parse_chain(block["chain"], f"{where}.chain") if "chain" in block else None
        if chain is not None and freq is not None:
            chain.decimation(float(freq))
        terms = parse_terms(block, where)
        _check_nyquist(terms, chain.internal_freq if chain is not None else freq, chain is not None, where)
        channels.append(ChannelSpec(name, unit, terms, chain))
    sources = raw.get("sources", {})
    rng = raw.get("range", {})
    if not isinstance(rng, Mapping) or set(rng) - set(UNITS):
        raise ValueError(f"{origin}: range must map some of {', '.join(UNITS)} to a full scale, got {rng!r}")
    rng = {k: _number(v, f"{origin}: range.{k}") for k, v in rng.items()}
    if any(v == 0 for v in rng.values()):
        raise ValueError(f"{origin}: a range must be positive, got {rng!r}")
    return IMUSpec(
        name=str(raw.get("name", Path(origin).stem)),
        title=str(raw.get("title", raw.get("name", ""))),
        freq=None if freq is None else float(freq),
        duration=None if duration is None else float(duration),
        channels=tuple(channels),
        sources=dict(sources) if isinstance(sources, Mapping) else {},
        origin=origin,
        range=rng,
    )


def library_grades() -> list[str]:
    """The names of the library's IMU grades."""
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.json"))


def load_spec(spec: str | Path | None = None) -> IMUSpec:
    """A specification from a JSON/YAML file, a library grade by name (default: the
    industrial-MEMS grade), or ``"default"``: the embedded default IMU of ``gmwm run``."""
    if spec is None:
        spec = DEFAULT_GRADE
    if str(spec) == DEFAULT_IMU:  # the embedded default IMU of gmwm run (sim/default_imu.py)
        from .default_imu import default_spec

        return default_spec()
    path = Path(spec)
    if path.suffix.lower() not in (".json", ".yaml", ".yml"):
        lib = LIBRARY_DIR / f"{spec}.json"
        if not lib.is_file():
            raise ValueError(
                f"unknown IMU {str(spec)!r}: neither a .json/.yaml file, 'default' (the embedded IMU of gmwm run) "
                f"nor a library grade ({', '.join(library_grades()) or 'none installed'})"
            )
        return spec_from_dict(json.loads(lib.read_text()), origin=f"library:{spec}")
    if not path.is_file():
        raise FileNotFoundError(f"IMU specification {path} does not exist")
    return spec_from_dict(read_config(path), origin=str(path))
