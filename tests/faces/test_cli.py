"""The gmwm command: file reading errors name the row and column; wv prints one JSON object."""

import json

import pytest

from faces.cli import main
from faces.io import read_column, write_atomic


def test_read_column_reports_bad_cells(tmp_path):
    f = tmp_path / "imu.csv"
    f.write_text("a;b\n1;2\n3;x\n")
    assert read_column(f, "a", sep=";") == [1.0, 3.0]
    with pytest.raises(ValueError, match=r"row 3, column 'b': 'x' is not a number"):
        read_column(f, "b", sep=";")
    g = tmp_path / "nohead.txt"
    g.write_text("1 2\n3 nan\n")
    with pytest.raises(ValueError, match=r"row 2, column 1: 'nan' is not finite"):
        read_column(g, 1, sep=None, header=False)
    with pytest.raises(ValueError, match="no column 'c'"):
        read_column(f, "c", sep=";")


def test_write_atomic_leaves_no_partial_file(tmp_path):
    target = tmp_path / "out.json"
    write_atomic(target, "{}")
    assert target.read_text() == "{}"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_wv_json(tmp_path, capsys):
    f = tmp_path / "x.csv"
    f.write_text("gyro\n" + "\n".join(str((i * 7919) % 13 - 6.0) for i in range(256)) + "\n")
    assert main(["wv", str(f), "--column", "gyro", "--freq", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 256 and len(out["levels"]) == 7
    assert out["levels"][0]["tau_s"] == pytest.approx(0.02)
    assert main(["wv", str(f), "--freq", "0"]) == 2
    assert "--freq must be > 0 Hz, got 0.0" in capsys.readouterr().err
