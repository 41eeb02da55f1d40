"""Every subcommand, every kind of bad input (issue 20): exit code 2, a one-line ``gmwm: ...``
message naming the bad value, no traceback, and nothing left behind. The checks fire before any
JAX work, so the whole table runs in-process in a few seconds."""

from __future__ import annotations

import json
import os

import pytest

from faces.cli import main

GOOD = "t,gyro\n" + "".join(f"{k / 100:.2f},{((k * 7919) % 13 - 6) / 10}\n" for k in range(64))

FILES = {
    "good.csv": GOOD,
    "empty.csv": "",
    "header.csv": "t,gyro\n",
    "nan.csv": "gyro\n0.1\n0.2\nnan\n0.3\n0.4\n",
    "inf.csv": "gyro\n0.1\n-inf\n0.3\n0.4\n",
    "text.csv": "gyro\n0.1\n0.2\nabc\n0.3\n",
    "three.csv": "gyro\n0.1\n0.2\n0.3\n",
    "const.csv": "gyro\n" + "0.5\n" * 32,
    "semi.csv": "t;gyro\n" + "".join(f"{k};0.{k}257\n" for k in range(16)),
    "times.csv": "t,k\n" + "".join(f"{k / 100},{k}\n" for k in range(16)),
    "study.toml": "name = 'x'\n",
}


@pytest.fixture
def box(tmp_path, monkeypatch):
    """A folder of bad inputs (the cwd, so that a default output would land here and be seen)."""
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00name")
    (tmp_path / "afile").write_text("x")
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "keep.txt").write_text("mine")
    (tmp_path / "ds").mkdir()  # an existing dataset
    (tmp_path / "ds" / "truth.json").write_text(json.dumps({"seed": 1, "files": ["imu.csv"]}))
    (tmp_path / "ds" / "imu.csv").write_text(GOOD)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path


def snapshot(root):
    return sorted(
        (str(p.relative_to(root)), p.is_dir() or p.read_bytes()) for p in root.rglob("*") if "cache" not in p.parts
    )


def _recording_cases(cmd: str, extra: list[str]) -> list:
    c = [cmd]
    return [
        (c + ["missing.csv"] + extra, "no such file: missing.csv"),
        (c + ["folder"] + extra, "folder is a folder"),
        (c + ["binary.csv"] + extra, "binary.csv is a binary file"),
        (c + ["empty.csv"] + extra, "empty.csv: no data rows"),
        (c + ["header.csv"] + extra, "header.csv: no data rows"),
        (c + ["nan.csv"] + extra, "row 4, column 'gyro': 'nan' is not finite"),
        (c + ["inf.csv"] + extra, "row 3, column 'gyro': '-inf' is not finite"),
        (c + ["text.csv"] + extra, "row 4, column 'gyro': 'abc' is not a number"),
        (c + ["three.csv"] + extra, "column 'gyro' has 3 value(s); at least 4"),
        (c + ["const.csv"] + extra, "column 'gyro' is constant (every value is 0.5)"),
        (c + ["semi.csv"] + extra, "pass --sep semicolon"),
        (c + ["times.csv"] + extra, "every column looks like a time stamp ('t', 'k')"),
        (c + ["good.csv", "--column", "nope"] + extra, "no column 'nope'"),
        (c + ["good.csv", "--column", "7"] + extra, "column index 7 out of range"),
        (c + ["good.csv", "--eff", "1.5", "--robust"] + extra, "--eff must be a Gaussian efficiency in (0, 1), got 1.5"),
        (c + ["good.csv", "--levels", "0"] + extra, "--levels must be a number of scales >= 1, got 0"),
    ]


FIT = ["--freq", "100", "--model", "WN+RW"]
SELECT = ["--freq", "100", "--candidates", "WN,WN+RW"]
CASES = (
    _recording_cases("fit", FIT)
    + _recording_cases("wv", ["--freq", "100"])
    + _recording_cases("select", SELECT)
    + [
        (["fit", "good.csv", "--freq", "inf", "--model", "WN"], "--freq must be a finite frequency > 0 Hz, got inf"),
        (["fit", "good.csv", "--freq", "nan", "--model", "WN"], "got nan"),
        (["wv", "good.csv", "--freq", "inf"], "--freq must be a finite frequency > 0 Hz, got inf"),
        (["wv", "good.csv", "--freq", "-1"], "got -1.0"),
        (["select", "good.csv", "--freq", "0"], "got 0.0"),
        (["fit", "good.csv", *FIT, "--out", "folder"], "--out folder is a folder"),
        (["fit", "good.csv", *FIT, "--out", "afile/fit.json"], "--out afile/fit.json is under afile, which is a file"),
        (["fit", "good.csv", *FIT, "--plot", "afile/x/fit.png"], "--plot afile/x/fit.png is under afile"),
        (["select", "good.csv", *SELECT, "--out", "afile/s.json"], "--out afile/s.json is under afile"),
        (["wv", "good.csv", "--plot", "folder"], "--plot folder is a folder"),
        (["simulate", "--out", "afile"], "--out afile is an existing file"),
        (["simulate", "--out", "afile/ds"], "--out afile/ds is under afile"),
        (["simulate", "--out", "new", "--duration", "1e9"], "needs at least"),
        (["simulate", "--out", "new", "--n", str(10**13)], "10,000,000,000,000 samples"),
        (["simulate", "--out", "new", "--duration", "inf"], "--duration must be a finite number > 0, got inf"),
        (["simulate", "--out", "new", "--freq", "nan"], "--freq must be a finite number > 0, got nan"),
        (["simulate", "--out", "new", "--imu", "no-such"], "unknown IMU 'no-such'"),
        (["simulate", "--out", "new", "--imu", "missing.json"], "missing.json does not exist"),
        (["simulate", "--out", "new", "--seed", "-1"], "--seed must be a non-negative integer, got -1"),
        (["simulate", "--out", "new", "--scene", "no-scene", "--n", "10"], "no-scene"),
        (["simulate", "--out", "ds", "--n", "100"], "--out ds already holds a dataset; pass --force"),
        (["simulate", "--out", "folder", "--n", "100", "--force"], "--out folder is a folder that is not empty"),
        (["datasets", "generate", "nope"], "unknown dataset 'nope'"),
        (["datasets", "generate", "consumer-mems", "--out", "afile"], "--out afile is an existing file"),
        (["datasets", "generate", "consumer-mems", "--out", "new", "--duration", "1e9"], "needs at least"),
        (["datasets", "generate", "consumer-mems", "--out", "ds"], "pass --force"),
        (["validate", "--quick", "--out", "afile"], "--out afile is an existing file"),
        (["validate", "--quick", "--out", "afile/r"], "--out afile/r is under afile"),
        (["validate", "missing.toml", "--out", "r"], "no such file: missing.toml"),
        (["validate", "binary.toml", "--out", "r"], "binary.toml is a binary file"),
        (["validate", "no-such-study", "--out", "r"], "unknown study 'no-such-study'"),
        (["validate", "--out", "r"], "give a study"),
        (["bench", "--out-md", "afile/p.md"], "--out-md afile/p.md is under afile"),
        (["bench", "--out-md", "p.md", "--out-png", "folder"], "--out-png folder is a folder"),
        (["bench", "--reps", "0", "--out-md", "p.md"], "--reps must be a number of replications >= 1, got 0"),
        (["bench", "--lengths", "3", "--out-md", "p.md"], "--lengths"),
        (["plan", "--fit", "missing.json", "--freq", "100"], "missing.json"),
        (["plan", "--imu", "no-such", "--freq", "100"], "unknown IMU 'no-such'"),
        (["run", "--n", "3"], "--n must be at least 64 samples, got 3"),
        (["run", "--seed", "-2"], "--seed must be a non-negative integer, got -2"),
        (["run", "--n", str(10**13)], "needs at least"),
    ]
)


def _id(case):
    argv, _ = case
    return "-".join(a for a in argv if not a.startswith("--") and a not in ("100", "WN+RW", "WN,WN+RW"))[:48]


@pytest.mark.parametrize("argv, expected", CASES, ids=[_id(c) for c in CASES])
def test_bad_input_is_one_line_exit_2_nothing_left(box, capsys, argv, expected):
    before = snapshot(box)
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("gmwm: warning:") and not ln.startswith("gmwm: no --")]
    assert len(lines) == 1 and lines[0].startswith("gmwm: error: "), err
    assert expected in lines[0]
    assert "Traceback" not in err
    assert snapshot(box) == before  # no output, no temporary file, the old dataset untouched


def test_every_subcommand_is_covered():
    from faces.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    covered = {argv[0] for argv, _ in CASES}
    assert set(sub.choices) - covered <= {"scenes", "app"}  # no input (scenes) or tested in tests/app


def test_unreadable_input_and_unwritable_output(box, capsys, monkeypatch):
    """Permissions (root reads everything, so os.access is told what a user would be told)."""
    import faces.checks

    real = os.access
    monkeypatch.setattr(faces.checks.os, "access", lambda p, mode: False if "locked" in str(p) else real(p, mode))
    (box / "locked.csv").write_text(GOOD)
    (box / "locked").mkdir()
    before = snapshot(box)
    assert main(["fit", "locked.csv", *FIT]) == 2
    assert "gmwm: error: locked.csv: permission denied" in capsys.readouterr().err
    assert main(["validate", "--quick", "--out", "locked"]) == 2
    assert "gmwm: error: locked: permission denied (--out: cannot write into it)" in capsys.readouterr().err
    assert main(["fit", "good.csv", *FIT, "--out", "locked/fit.json"]) == 2
    assert "permission denied (--out: cannot write into locked)" in capsys.readouterr().err
    assert snapshot(box) == before


def test_os_errors_become_one_line(capsys):
    from faces.errors import run_guarded

    def isdir():
        open(".", encoding="utf-8").read()

    def memory():
        raise MemoryError("Unable to allocate 745. GiB for an array with shape (100000000000, 1)")

    def interrupted():
        raise KeyboardInterrupt

    assert run_guarded(isdir) == 2
    assert capsys.readouterr().err == "gmwm: error: .: is a folder, not a file\n"
    assert run_guarded(memory) == 2
    assert "gmwm: error: out of memory: Unable to allocate 745. GiB" in capsys.readouterr().err
    assert run_guarded(interrupted) == 130
    assert capsys.readouterr().err == "gmwm: interrupted\n"

    def device_oom():
        raise RuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate 745.06GiB.\nmore")

    def bug():
        raise RuntimeError("a bug")

    assert run_guarded(device_oom) == 2
    assert capsys.readouterr().err.startswith("gmwm: error: out of memory on the device (RESOURCE_EXHAUSTED: Out")
    with pytest.raises(RuntimeError, match="a bug"):  # a bug keeps its traceback
        run_guarded(bug)


def test_warnings_for_options_that_do_nothing(box, capsys):
    # the warning comes before the work; the run then fails on its bad file (no JAX work needed)
    assert main(["wv", "const.csv", "--eff", "0.9"]) == 2
    err = capsys.readouterr().err
    assert "gmwm: warning: --eff 0.9 does nothing without --robust" in err
    assert main(["fit", "const.csv", *FIT, "--seed", "3"]) == 2
    assert "gmwm: warning: --seed 3 does nothing without --ci bootstrap" in capsys.readouterr().err
    assert main(["select", "const.csv", *SELECT, "--json", "--top", "2"]) == 2
    assert "gmwm: warning: --top does nothing with --json" in capsys.readouterr().err


def test_imu_default_is_the_embedded_default_imu():
    from sim import default_imu
    from sim.imu_spec import load_spec

    spec = load_spec("default")
    assert spec.freq == default_imu.DEFAULT_FREQ == 200.0 and spec.name == "default"
    assert spec.duration * spec.freq == default_imu.DEFAULT_N  # the length of gmwm run
    assert spec.channel("gyro_x").model == default_imu.GYRO_MODEL
    assert load_spec(None).name == "industrial-mems"  # gmwm simulate with no --imu: the library grade


def test_a_recording_too_large_for_memory_is_refused_before_reading(box, capsys, monkeypatch):
    import faces.checks

    monkeypatch.setattr(faces.checks, "available_memory", lambda: 4096)  # 4 KiB: 64 rows at 64 bytes do not fit
    assert main(["wv", "good.csv"]) == 2
    err = capsys.readouterr().err
    assert "gmwm: error: reading good.csv (about 65 rows) needs at least" in err and "is available" in err


def test_an_explicit_time_stamp_column_is_read_with_a_warning(box, capsys):
    assert main(["wv", "good.csv", "--column", "t", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["column"] == "t"
    assert "gmwm: warning: column 't' of good.csv looks like a time stamp" in cap.err
