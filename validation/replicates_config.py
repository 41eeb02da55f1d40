"""``gmwm validate`` on a replicates study: a config file with ``kind = "replicates"``.

A replicates study asks two questions of the joint fit (:mod:`estimator.replicates`) and writes the
answers to ``OUT/NAME/``:

* **recovery** (``recovery.md``, :mod:`validation.study_replicates_rmse`): ``B`` sets of ``R``
  replicates of ``N`` samples each, fitted jointly, against each run alone and against one long
  recording of ``R N`` samples (the same total length): relative bias and RMSE of every KF
  parameter, each with its Monte Carlo SE;
* **agreement** (``agreement.md``, :mod:`validation.study_replicates`): the agreement test's size
  (all runs from one model) and its power (run 0's WN variance or RW gamma2 times a factor).

The file's keys (``validation/studies/replicates.toml`` is the shipped one)::

    kind = "replicates"
    name = "replicates"
    description = "..."
    model = "WN+RW"          # a model of validation.study_replicates_rmse.MODELS (its KF truth)
    samples = 65536          # N per run (recovery)
    runs = 3                 # R
    replications = 200       # B (recovery)
    seed = 16
    [agreement]              # optional: the size and power study (WN+RW, sigma2 = 1, gamma2 = 1e-6)
    samples = 262144
    replications = 400       # B at factor 1 (size)
    replications_power = 100 # B at every other factor
    wn = [1.05, 1.1, 2]      # factors of run 0's WN variance
    rw = [1.5, 2, 4]         # factors of run 0's RW gamma2

The figures are those of the two study scripts run with the same arguments (each file says the
command), so a study can be rerun by either route.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from sim.files import read_config

from .study import STUDIES_DIR

KIND = "replicates"
KEYS = {"kind", "name", "description", "model", "samples", "runs", "replications", "seed", "agreement"}
AGREEMENT_KEYS = {"samples", "replications", "replications_power", "wn", "rw", "levels"}


@dataclasses.dataclass(frozen=True)
class ReplicatesStudy:
    name: str
    description: str
    model: str
    samples: int
    runs: int
    replications: int
    seed: int
    agreement: dict | None
    origin: str

    def recovery_argv(self, out: Path) -> list[str]:
        """The arguments of ``python -m validation.study_replicates_rmse`` for the recovery part."""
        return [
            "--model",
            self.model,
            "--n",
            str(self.samples),
            "--r",
            str(self.runs),
            "--b",
            str(self.replications),
            "--seed",
            str(self.seed),
            "--out",
            str(out),
        ]

    def agreement_argv(self, out: Path) -> list[str] | None:
        """The arguments of ``python -m validation.study_replicates`` (None without ``[agreement]``)."""
        a = self.agreement
        if a is None:
            return None
        argv = ["--n", str(a["samples"]), "--r", str(self.runs), "--b", str(a["replications"])]
        argv += ["--b-power", str(a["replications_power"])]
        argv += ["--wn", ",".join(f"{v:g}" for v in [1.0, *a["wn"]]), "--rw", ",".join(f"{v:g}" for v in a["rw"])]
        if a.get("levels") is not None:
            argv += ["--levels", str(a["levels"])]
        return argv + ["--out", str(out)]


def _int(origin: str, key: str, v, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"{origin}: {key} must be an integer >= {lo}, got {v!r}")
    return v


def _factors(origin: str, key: str, v) -> list[float]:
    if not isinstance(v, list) or not all(
        isinstance(f, int | float) and not isinstance(f, bool) and 0 < f < math.inf for f in v
    ):
        raise ValueError(f"{origin}: agreement.{key} must be a list of positive factors, got {v!r}")
    return [float(f) for f in v]


def replicates_study_from_dict(raw: dict, origin: str = "<dict>") -> ReplicatesStudy:
    """Validate a replicates study; errors name the file and the bad entry."""
    from .study_replicates_rmse import MODELS

    unknown = sorted(set(raw) - KEYS)
    if unknown:
        raise ValueError(f"{origin}: unknown key {unknown[0]!r}; expected some of {', '.join(sorted(KEYS))}")
    if raw.get("kind") != KIND:
        raise ValueError(f"{origin}: kind must be {KIND!r}, got {raw.get('kind')!r}")
    model = raw.get("model", "WN+RW")
    if model not in MODELS:
        raise ValueError(f"{origin}: model {model!r} is not one of {', '.join(sorted(MODELS))}")
    agreement = raw.get("agreement")
    if agreement is not None:
        if not isinstance(agreement, dict):
            raise ValueError(f"{origin}: agreement must be a table of settings")
        bad = sorted(set(agreement) - AGREEMENT_KEYS)
        if bad:
            raise ValueError(f"{origin}: agreement: unknown key {bad[0]!r}; expected some of {sorted(AGREEMENT_KEYS)}")
        agreement = {
            "samples": _int(origin, "agreement.samples", agreement.get("samples", 2**18), 64),
            "replications": _int(origin, "agreement.replications", agreement.get("replications", 400), 2),
            "replications_power": _int(origin, "agreement.replications_power", agreement.get("replications_power", 100), 2),
            "wn": _factors(origin, "wn", agreement.get("wn", [1.05, 1.1, 2.0])),
            "rw": _factors(origin, "rw", agreement.get("rw", [1.5, 2.0, 4.0])),
            "levels": agreement.get("levels"),
        }
    return ReplicatesStudy(
        name=str(raw.get("name", KIND)),
        description=str(raw.get("description", "")),
        model=model,
        samples=_int(origin, "samples", raw.get("samples", 2**16), 64),
        runs=_int(origin, "runs", raw.get("runs", 3), 2),
        replications=_int(origin, "replications", raw.get("replications", 200), 2),
        seed=_int(origin, "seed", raw.get("seed", 16), 0),
        agreement=agreement,
        origin=origin,
    )


def load_replicates_study(path_or_name: str | Path) -> ReplicatesStudy | None:
    """The replicates study of a config file (or a shipped one by name), or None when the file is not
    one (no ``kind = "replicates"``: an ordinary recovery study, for :func:`validation.study.load_study`,
    which also reports a missing or unreadable file)."""
    path = Path(path_or_name)
    if path.suffix.lower() not in (".toml", ".yaml", ".yml"):
        path = STUDIES_DIR / f"{path_or_name}.toml"
    if not path.is_file():
        return None
    try:
        raw = read_config(path)
    except (ValueError, OSError, UnicodeDecodeError):
        return None
    if not isinstance(raw, dict) or raw.get("kind") != KIND:
        return None
    return replicates_study_from_dict(raw, origin=str(path))


def run_replicates_study(study: ReplicatesStudy, out: Path) -> Path:
    """Run both parts; writes ``OUT/NAME/recovery.md``, ``agreement.md`` and ``README.md`` (the
    description and the two commands); returns the folder."""
    from . import study_replicates, study_replicates_rmse
    from .files import write_atomic

    folder = Path(out) / study.name
    folder.mkdir(parents=True, exist_ok=True)
    rec = study.recovery_argv(folder / "recovery.md")
    study_replicates_rmse.main(rec)
    lines = [f"# {study.name}", "", study.description, "", f"From {study.origin}:", ""]
    lines.append("- recovery.md: `python -m validation.study_replicates_rmse " + " ".join(rec) + "`")
    agr = study.agreement_argv(folder / "agreement.md")
    if agr is not None:
        study_replicates.main(agr)
        lines.append("- agreement.md: `python -m validation.study_replicates " + " ".join(agr) + "`")
    write_atomic(folder / "README.md", "\n".join(lines) + "\n")
    return folder
