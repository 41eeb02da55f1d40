"""The app's replicates: several uploaded files or dataset folders of one sensor, fitted together.

The checks are ``gmwm fit FILE1 FILE2 ...``'s (:mod:`faces.replicates_cmd`), each error naming the
recording: the recordings must have the same columns, the sampling frequencies their metadata give
must agree (with each other and with the one asked), and every column must parse and pass the
single fit's checks. The joint fit, its intervals and its JSON object are
:func:`faces.replicates_cmd.joint_fit_object`'s, and the figure is the per-run WVs over the joint
model's (:func:`faces.replicates_cmd.plot_replicates`)."""

from __future__ import annotations

import math
from pathlib import Path

from app.data import Source, open_folder, open_upload

FOLDER_SEPARATOR = ";"
"""Several dataset folders are given in one text field, separated by this character."""


def open_folders(text: str) -> list[Source]:
    """The dataset folders of ``text`` (``a; b; c``), each by :func:`app.data.open_folder`."""
    paths = [p.strip() for p in text.split(FOLDER_SEPARATOR) if p.strip()]
    if not paths:
        raise ValueError("give the path of a dataset folder (several separated by ';' are fitted jointly)")
    return [open_folder(p) for p in paths]


def open_uploads(files: list[dict], sep: str, header: bool) -> list[Source]:
    """The uploaded files (Shiny's ``[{"datapath", "name"}, ...]``), each by :func:`app.data.open_upload`."""
    return [open_upload(f["datapath"], f["name"], sep, header) for f in files]


def name_of(src: Source) -> str:
    """What a recording is called in errors, tables and the figure: the upload's own name, or the path."""
    return src.display_name or str(src.path)


def read_replicates(sources: list[Source], column: str, freq: float | None) -> list[list[float]]:
    """The column ``column`` of every recording, after the checks of the module docstring."""
    first = sources[0]
    for src in sources[1:]:
        if src.columns != first.columns:
            raise ValueError(
                f"{name_of(src)}: its columns {src.columns} differ from those of {name_of(first)} {first.columns}: "
                "replicates must be recordings of the same channels"
            )
    for src in sources:
        if src.freq and freq and not math.isclose(src.freq, freq, rel_tol=1e-6):
            raise ValueError(f"{name_of(src)}: its metadata give a sampling frequency of {src.freq:g} Hz, not {freq:g} Hz")
    if column not in first.columns:
        raise ValueError(f"{column!r} is not a column of the recordings; they have {', '.join(first.columns)}")
    return [src.read(column, check=True) for src in sources]


def run_joint_fit(
    sources: list[Source],
    column: str,
    model: str,
    freq: float,
    *,
    robust: bool = False,
    weighting: str = "diag",
    ci: str | None = None,
    B: int = 100,
    progress=lambda s: None,
):
    """``(JointFit, JSON object)`` of ``model`` fitted jointly to the recordings' ``column`` at ``freq`` Hz."""
    if not (freq and freq > 0 and math.isfinite(freq)):
        raise ValueError(f"the sampling frequency must be a finite number of Hz > 0, got {freq!r}")
    from sim.imu_models import parse_model

    parse_model(model)
    values = read_replicates(sources, column, freq)
    from faces.replicates_cmd import joint_fit_object

    progress(f"joint fit of {len(sources)} recordings (the first fit of a model compiles for 15-60 s)")
    res, obj = joint_fit_object(
        values, [name_of(s) for s in sources], column, model, freq, robust=robust, weighting=weighting, ci=ci, n_boot=B
    )
    progress("plotting")
    return res, obj


def plot_joint(res, obj: dict, path: str | Path) -> None:
    """Each run's WV (points) over the joint model's WV (line), written to ``path`` (PNG)."""
    from faces.replicates_cmd import plot_replicates

    names = [r["file"] for r in obj["replicates"]]
    plot_replicates(res, names, path, title=f"{len(names)} recordings [{obj['column']}]: joint {obj['model']}")


def replicate_table(obj: dict) -> tuple[list[str], list[list[str]], str]:
    """``(headers, rows, verdict)``: the per-run agreement table and the test's one-line verdict."""
    from faces.replicates_cmd import replicate_rows, verdict

    headers, rows = replicate_rows(obj)
    return headers, rows, verdict(obj, obj["model"])
