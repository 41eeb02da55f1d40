"""faces.io.read_column_array (numpy's C reader) gives read_column's values and messages exactly."""

import gzip

import numpy as np
import pytest

from faces.io import read_column, read_column_array

CASES = {
    # name: (file text, column, sep, header)
    "header": ("t,a,b\n0,1.5,2\n1,-3e-7,4\n", "a", ",", True),
    "index, no header": ("0.1 2\n0.3 4.25\n", 1, None, False),
    "blank lines and spaces": ("a;b\n\n1; 2.5 \n   \n3;4\n\n", "b", ";", True),
    "quoted": ('"a","b"\n"1","2"\n"3.5","-4"\n', "b", ",", True),
    "crlf": ("a,b\r\n1,2\r\n3,4\r\n", "b", ",", True),
    "tab": ("a\tb\n1\t0.125\n2\t1e300\n", "b", "\t", True),
    "first column by default": ("x,y\n7,8\n9,10\n", None, ",", True),
    # Python's float() takes underscores, numpy's reader does not: the csv path decides
    "underscores": ("a\n1_000\n2\n", "a", ",", True),
    # a row of empty cells is skipped by read_column; the C reader declines it
    "empty-cell row": ("a,b\n1,2\n,\n3,4\n", "a", ",", True),
    "ragged other columns": ("a,b,c\n1,2\n3,4,5\n", "a", ",", True),
}


FAST = ("header", "index, no header", "quoted", "crlf", "tab", "first column by default")


@pytest.mark.parametrize("name", FAST)
def test_the_c_reader_takes_plain_files(tmp_path, name, monkeypatch):
    text, column, sep, header = CASES[name]
    f = tmp_path / "x.csv"
    f.write_bytes(text.encode())
    ref = np.asarray(read_column(f, column, sep=sep, header=header), dtype=np.float64)
    monkeypatch.setattr("faces.io.read_column", lambda *a, **k: pytest.fail("fell back to the csv module"))
    assert read_column_array(f, column, sep=sep, header=header).tobytes() == ref.tobytes()


@pytest.mark.parametrize("name", list(CASES))
def test_same_values_bit_for_bit(tmp_path, name):
    text, column, sep, header = CASES[name]
    f = tmp_path / "x.csv"
    f.write_bytes(text.encode())
    ref = np.asarray(read_column(f, column, sep=sep, header=header), dtype=np.float64)
    got = read_column_array(f, column, sep=sep, header=header)
    assert got.dtype == np.float64 and got.tobytes() == ref.tobytes()


def test_many_digits_parse_as_python_float(tmp_path):
    rng = np.random.default_rng(3)
    vals = rng.standard_normal(2000) * 10.0 ** rng.integers(-300, 300, 2000)
    f = tmp_path / "x.csv"
    f.write_text("v\n" + "\n".join(repr(float(v)) for v in vals) + "\n" + "0.1000000000000000055511151231257827\n")
    got = read_column_array(f, "v")
    assert got.tobytes() == np.asarray(read_column(f, "v")).tobytes()
    assert got[:-1].tobytes() == vals.tobytes()


def test_gz(tmp_path):
    f = tmp_path / "x.csv.gz"
    with gzip.open(f, "wt") as fh:
        fh.write("a,b\n1,2\n3,4.5\n")
    assert read_column_array(f, "b").tolist() == read_column(f, "b") == [2.0, 4.5]


ERRORS = {
    "not a number": ("a;b\n1;2\n3;x\n", "b", ";", True),
    "not finite": ("1 2\n3 nan\n", 1, None, False),
    "inf in the middle": ("a\n1\ninf\n2\n", "a", ",", True),
    "short row": ("a,b\n1,2\n3\n", "b", ",", True),
    "no column": ("a;b\n1;2\n", "c", ";", True),
    "index out of range": ("1,2\n3,4\n", 5, ",", False),
    "name without header": ("1,2\n3,4\n", "b", ",", False),
    "no data rows": ("a,b\n\n", "a", ",", True),
    "empty file": ("", None, ",", True),
    "empty cell": ("a,b\n1,\n3,4\n", "b", ",", True),
}


@pytest.mark.parametrize("name", list(ERRORS))
def test_same_errors(tmp_path, name):
    text, column, sep, header = ERRORS[name]
    f = tmp_path / "x.csv"
    f.write_text(text)
    with pytest.raises(ValueError) as ref:
        read_column(f, column, sep=sep, header=header)
    with pytest.raises(ValueError) as got:
        read_column_array(f, column, sep=sep, header=header)
    assert str(got.value) == str(ref.value)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_column_array(tmp_path / "nope.csv")
