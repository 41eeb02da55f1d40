"""The app's data and results layers without a browser (fast): parsing and preview, dataset folders,
row-naming errors under the upload's own name, the model string, the Summary rows and the downloads."""

from __future__ import annotations

import csv
import io
import json

import pytest
import yaml

from app import data, results


def test_preview_semicolon_without_header(tmp_path):
    f = tmp_path / "x.txt"
    f.write_text("\n".join(f"{i};{2 * i};{3 * i}" for i in range(9)) + "\n")
    names, rows = data.preview(f, "semicolon", False)
    assert names == ["0", "1", "2"] and rows == [[str(i), str(2 * i), str(3 * i)] for i in range(5)]
    names, rows = data.preview(f, "comma", False)  # the wrong separator shows as one column, as parsed
    assert names == ["0"] and rows[0] == ["0;0;0"]


def test_preview_whitespace_and_header(tmp_path):
    f = tmp_path / "x.dat"
    f.write_text("a  b\n\n1 2\n3\t4\n")
    assert data.preview(f, "whitespace", True) == (["a", "b"], [["1", "2"], ["3", "4"]])


def test_upload_errors_name_the_upload_and_its_row(tmp_path):
    f = tmp_path / "0.csv"  # Shiny's temporary name; the message must use the user's
    f.write_text("a,b\n1,2\n3,x\n5,nan\n")
    src = data.open_upload(f, "mine.csv", "comma", True)
    assert src.columns == ["a", "b"] and src.read("a") == [1.0, 3.0, 5.0]
    with pytest.raises(ValueError, match=r"^mine\.csv: row 3, column 'b': 'x' is not a number$"):
        src.read("b")
    g = tmp_path / "1.csv"
    g.write_text("1\ninf\n")
    with pytest.raises(ValueError, match=r"^up\.csv: row 2, column 0: 'inf' is not finite$"):
        data.open_upload(g, "up.csv", "comma", False).read("0")
    h = tmp_path / "2.csv"
    h.write_bytes(b"\xff\xfe\x00\x01binary")
    with pytest.raises(ValueError, match=r"^bin\.csv: not a text file"):
        data.open_upload(h, "bin.csv", "comma", True)
    e = tmp_path / "3.csv"
    e.write_text("\n\n")
    with pytest.raises(ValueError, match="empty"):
        data.open_upload(e, "empty.csv", "comma", True)


def test_dataset_folder(tmp_path):
    (tmp_path / "imu.csv").write_text("t,gyro_x,accel_x\n0,0.1,9.8\n0.01,0.2,9.7\n")
    (tmp_path / "truth.json").write_text(json.dumps({"freq": 100.0, "files": ["imu.csv"]}))
    src = data.open_folder(tmp_path)
    assert src.freq == 100.0 and src.columns == ["t", "gyro_x", "accel_x"] and src.default_column() == "gyro_x"
    assert src.units == {"t": "◇", "gyro_x": "rad/s", "accel_x": "m/s^2"}
    assert src.read("accel_x") == [9.8, 9.7]
    with pytest.raises(ValueError, match="not a folder"):
        data.open_folder(tmp_path / "nope")


def test_model_string():
    assert results.model_string(["RW", "GM", "WN"]) == "WN+GM+RW"
    assert results.model_string(["DR", "QN", "GM", "WN", "RW"], 2) == "WN+QN+GM+GM+RW+DR"
    with pytest.raises(ValueError, match="at least one"):
        results.model_string([])
    with pytest.raises(ValueError, match="1 to 5"):
        results.model_string(["GM"], 6)


FIT = {
    "model": "WN+GM+RW",
    "freq": 200.0,
    "n": 1000,
    "levels": 8,
    "robust": False,
    "weighting": "diag",
    "objective": 1.25,
    "dof": 3,
    "p_value": 0.5,
    "converged": True,
    "num_steps": 4,
    "file": "f.csv",
    "column": "gyro_z",
    "components": [
        {
            "kind": "WN",
            "estimated": {"sigma2": 2e-4},
            "kf": {"sqrt_q": 0.001},
            "units": {"sqrt_q": "◇/√Hz"},
            "at_boundary": False,
        },
        {
            "kind": "GM",
            "estimated": {"phi": 0.99, "sigma2": 1e-9},
            "kf": {"sqrt_q": 3e-5, "tau": 50.0},
            "units": {"sqrt_q": "◇/√s", "tau": "s"},
            "at_boundary": True,
        },
        {
            "kind": "RW",
            "estimated": {"gamma2": 1e-12},
            "kf": {"sqrt_q": 1.4142135623730951e-05},
            "units": {"sqrt_q": "◇/√s"},
            "at_boundary": False,
        },
    ],
}


def test_tables_and_downloads():
    eh, er, kh, kr = results.tables(FIT, "rad/s")
    assert kh == ["term", "parameter", "value", "unit"]
    assert kr == [
        ["WN", "sqrt_q", "1.000000e-03", "rad/s/√Hz"],
        ["GM", "sqrt_q", "3.000000e-05", "rad/s/√s"],
        ["GM", "tau", "5.000000e+01", "s"],
        ["RW", "sqrt_q", "1.414214e-05", "rad/s/√s"],
    ]
    assert er[1][-1].startswith("at boundary") and er[2][-1] == ""
    rows = list(csv.DictReader(io.StringIO(results.kf_csv(FIT, "rad/s"))))
    assert float(rows[3]["value"]) == FIT["components"][2]["kf"]["sqrt_q"]  # full precision, not the 7 digits shown
    assert json.loads(results.kf_json(FIT)) == FIT
    k = yaml.safe_load(results.kalibr_yaml({"gyroscope": FIT}, 200.0))
    assert k["gyroscope_noise_density"] == 0.001 and k["gyroscope_random_walk"] == FIT["components"][2]["kf"]["sqrt_q"]
    assert k["accelerometer_noise_density"] is None and k["accelerometer_random_walk"] is None
    assert k["update_rate"] == 200.0
    no_rw = FIT | {"components": FIT["components"][:2]}
    nd, rw, how = results.kalibr_terms(no_rw)
    assert (nd, rw) == (0.001, 3e-5) and "GM term with tau = 50 s" in how
    assert results.sensor_of("gyro_x") == "gyroscope" and results.sensor_of("acc_y") == "accelerometer"
    assert results.sensor_of("col3") is None


GOOD_ROWS = "".join(f"{k / 100:.2f},{((k * 7919) % 13 - 6) / 10}\n" for k in range(64))
UPLOADS = [  # (file text or bytes, separator, header, column, message): the bad inputs of gmwm fit (issue 20)
    ("", "comma", True, "0", "empty"),
    ("t,gyro\n", "comma", True, "gyro", "no data rows"),
    ("gyro\n0.1\nnan\n0.2\n0.3\n", "comma", True, "gyro", "row 3, column 'gyro': 'nan' is not finite"),
    ("gyro\n0.1\n0.2\ninf\n0.3\n", "comma", True, "gyro", "row 4, column 'gyro': 'inf' is not finite"),
    ("gyro\n0.1\nabc\n0.2\n0.3\n", "comma", True, "gyro", "row 3, column 'gyro': 'abc' is not a number"),
    ("gyro\n0.1\n0.2\n0.3\n", "comma", True, "gyro", "column 'gyro' has 3 value(s); at least 4"),
    ("gyro\n" + "2.5\n" * 20, "comma", True, "gyro", "column 'gyro' is constant (every value is 2.5)"),
    (
        "t;gyro\n0;0.1257\n1;0.3\n2;0.1\n3;0.2\n",
        "comma",
        True,
        "t;gyro",
        "'0;0.1257' is not a number (the file looks semicolon-separated: choose the separator semicolon)",
    ),
    (b"\x89PNG\r\n\x1a\n\xff\x00", "comma", True, "0", "not a text file"),
]


@pytest.mark.parametrize("text, sep, header, column, message", UPLOADS, ids=[u[-1][:24] for u in UPLOADS])
def test_upload_bad_inputs_name_the_upload(tmp_path, text, sep, header, column, message):
    f = tmp_path / "0.csv"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError) as err:
        data.open_upload(f, "mine.csv", sep, header).read(column, check=True)
    assert str(err.value).startswith("mine.csv") and message in str(err.value)
    assert "\n" not in str(err.value) and str(tmp_path) not in str(err.value)
    with pytest.raises(ValueError, match="mine.csv is a folder"):
        data.open_upload(tmp_path, "mine.csv", "comma", True)


def test_folder_bad_inputs(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match=r"afile is not a folder \(it is a file\)"):
        data.open_folder(tmp_path / "afile")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no .csv or .npz data file"):
        data.open_folder(empty)
    odd = tmp_path / "odd"
    (odd / "imu.csv").mkdir(parents=True)  # a folder where the data file should be
    (odd / "truth.json").write_text(json.dumps({"freq": 100.0, "files": ["imu.csv"]}))
    with pytest.raises(ValueError, match="imu.csv is a folder"):
        data.open_folder(odd)
    binary = tmp_path / "bin"
    binary.mkdir()
    (binary / "imu.csv").write_bytes(b"\x00\x01\x02")
    with pytest.raises(ValueError, match="imu.csv is a binary file"):
        data.open_folder(binary)
    bad_truth = tmp_path / "bad"
    bad_truth.mkdir()
    (bad_truth / "truth.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable truth.json"):
        data.open_folder(bad_truth)


def test_default_column_is_never_a_time_stamp(tmp_path):
    f = tmp_path / "0.csv"
    f.write_text("sample,time_s,gyro\n" + "".join(f"{k},{k / 50},{(k * 37) % 11 - 5}\n" for k in range(40)))
    src = data.open_upload(f, "mine.csv", "comma", True)
    assert src.default_column() == "gyro"  # 'sample' and 'time_s' increase by a constant step
    g = tmp_path / "1.csv"
    g.write_text("".join(f"{k} {(k * 37) % 11 - 5}\n" for k in range(40)))
    assert data.open_upload(g, "g.txt", "whitespace", False).default_column() == "1"


def test_open_ended_interval_renders_as_the_cli():
    # an upper bound beyond float64 is null in the JSON: the CLI prints [lo, inf); the app used to raise TypeError
    from faces.fit_cmd import summary

    assert results._ci((1.0, None)) == "[1.0000e+00, inf)"
    assert results._ci(None) == "n/a (at boundary)"
    assert results._ci([2e-3, 3e-3]) == "[2.0000e-03, 3.0000e-03]"
    d = json.loads(json.dumps(FIT))
    for c in d["components"]:
        c["ci"] = {k: None if c["at_boundary"] else [v / 2, None] for k, v in c["kf"].items()}
        c["estimated_ci"] = {k: None if c["at_boundary"] else [v / 2, v * 2] for k, v in c["estimated"].items()}
    d["inference"] = {"method": "asymptotic", "level": 0.95}
    _, er, kh, kr = results.tables(d, "rad/s")
    assert kh[3] == "95% CI" and kr[0][3] == "[5.0000e-04, inf)" and kr[1][3] == "n/a (at boundary)"
    assert er[0][3] == "[1.0000e-04, 4.0000e-04]"

    class Fit:  # what summary() reads besides the JSON object
        def to_dict(self):
            return d

    cli = summary(Fit(), "rad/s", d)
    assert "[5.0000e-04, inf)" in cli  # the same text in the CLI's table
