"""A dataset folder is complete or absent (issue 20): gmwm simulate writes into a hidden sibling and
swaps it in whole; replacing needs --force and leaves nothing of the old dataset; a run killed by
SIGTERM or Ctrl-C at any point leaves the old dataset as it was and no temporary file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim import files
from sim.files import staged_dir

ROOT = Path(__file__).resolve().parents[2]
SPEC = {"name": "wn", "freq": 100.0, "gyro": {"unit": "rad/s", "terms": [{"kind": "WN", "sqrt_q": 1e-2}]}}


def old_dataset(folder: Path) -> dict[str, bytes]:
    """A dataset of seed 1 with a CSV and an NPZ (the new one, CSV only, must not keep the NPZ)."""
    folder.mkdir()
    (folder / "imu.csv").write_text("t,gyro_x\n0,1\n")
    (folder / "imu.npz").write_bytes(b"old npz")
    (folder / "truth.json").write_text(json.dumps({"seed": 1, "files": ["imu.csv", "imu.npz"]}))
    return contents(folder)


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def siblings(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name != folder.name and p.name.startswith("."))


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_staged_dir_replaces_whole_or_not_at_all(tmp_path, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    out = tmp_path / "ds"
    old = old_dataset(out)
    with pytest.raises(FileExistsError):
        with staged_dir(out):
            pass
    with pytest.raises(RuntimeError):
        with staged_dir(out, replace=True) as tmp:
            (tmp / "imu.csv").write_text("half")
            raise RuntimeError("killed")
    assert contents(out) == old and siblings(out) == []
    with staged_dir(out, replace=True) as tmp:
        (tmp / "imu.csv").write_text("new")
        (tmp / "truth.json").write_text("{}")
    assert contents(out) == {"imu.csv": b"new", "truth.json": b"{}"} and siblings(out) == []
    assert oct(out.stat().st_mode & 0o777) != oct(0o700)  # the usual permissions, not mkdtemp's
    with staged_dir(tmp_path / "fresh" / "ds") as tmp:
        (tmp / "a").write_text("a")
    assert contents(tmp_path / "fresh" / "ds") == {"a": b"a"}


def _start(tmp_path: Path, out: Path) -> subprocess.Popen:
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    env = dict(os.environ, PYTHONPATH=str(ROOT), GMWM_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [
        sys.executable,
        "-m",
        "faces.cli",
        "simulate",
        "--imu",
        str(spec),
        "--n",
        "300000",
        "--seed",
        "2",
        "--format",
        "csv",
        "--out",
        str(out),
        "--force",
    ]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, ready, timeout=120.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if ready():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.002)
    return False


def _staging(out: Path) -> list[Path]:
    return [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.") and p.is_dir()]


POINTS = {
    "starting": lambda out: True,  # during the imports
    "simulating": lambda out: bool(_staging(out)),  # the sibling folder exists
    "writing-csv": lambda out: any(any(d.glob(".imu.csv.*.tmp")) for d in _staging(out)),
}


KILLS = [
    pytest.param(
        point,
        sig,
        id=f"{point}-{sig.name}",
        marks=() if (point, sig) == ("writing-csv", signal.SIGTERM) else pytest.mark.slow,
    )
    for point in POINTS
    for sig in (signal.SIGTERM, signal.SIGINT)
]
"""Every point and signal with -m slow; by default the issue's case (SIGTERM while the CSV is written)."""


@pytest.mark.parametrize("point, sig", KILLS)
def test_a_killed_run_leaves_the_old_dataset(tmp_path, point, sig):
    out = tmp_path / "ds"
    old = old_dataset(out)
    proc = _start(tmp_path, out)
    reached = _wait_for(proc, lambda: POINTS[point](out))
    if point == "starting":
        time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if not reached or proc.returncode == 0:  # the run was faster than the poll: then it must be the new one
        assert json.loads((out / "truth.json").read_text())["seed"] == 2
        return
    if point != "starting":  # once gmwm runs (not while Python itself starts), the boundary answers
        assert proc.returncode == 128 + sig, err
        assert "Traceback" not in err and err.strip().splitlines()[-1] in ("gmwm: terminated", "gmwm: interrupted")
    assert contents(out) == old  # the old dataset, whole
    assert siblings(out) == []  # no temporary folder or file left


@pytest.mark.slow
def test_a_complete_run_replaces_the_old_dataset_whole(tmp_path):
    out = tmp_path / "ds"
    old_dataset(out)
    proc = _start(tmp_path, out)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    truth = json.loads((out / "truth.json").read_text())
    assert truth["seed"] == 2 and sorted(contents(out)) == sorted([*truth["files"], "truth.json"]) == [
        "imu.csv",
        "truth.json",
    ]  # the old imu.npz is gone
    assert siblings(out) == []
