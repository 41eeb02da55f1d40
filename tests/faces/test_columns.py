"""The column is never guessed wrong (issue 20): one column is used; of several, the first that is
not a time stamp, said on stderr; all time stamps: refused with the list; the JSON names it."""

import json

import pytest

from faces.cli import main
from faces.columns import choose, constant_step


def test_constant_step():
    assert constant_step([0.0, 0.01, 0.02, 0.03])
    assert constant_step([k / 100.0 for k in range(64)])  # %.17g times: steps equal to 1e-6
    assert constant_step([5, 6, 7])
    assert not constant_step([0.0, 0.01])  # two values prove nothing
    assert not constant_step([1.0, 1.0, 1.0])  # constant is not increasing
    assert not constant_step([3.0, 2.0, 1.0])
    assert not constant_step([0.0, 0.01, 0.0200001])  # 1e-5 relative: not a clock
    assert not constant_step([0.1, -0.3, 0.2, 0.05])


def test_choose():
    rows = [["0", "0.3", "9.8"], ["0.01", "-0.1", "9.7"], ["0.02", "0.2", "9.9"]]
    assert choose(["gyro"], [["1"], ["2"], ["3"]]) == (0, [])  # one column: used, even if it steps
    assert choose(["t", "gyro", "accel"], rows) == (1, ["t"])
    assert choose(["Time", "gyro"], [["5", "1"], ["1", "4"], ["9", "2"]]) == (1, ["Time"])  # by name
    assert choose(["0", "1", "2"], rows) == (1, ["0"])  # no header: by the step
    assert choose(["idx", "t", "x"], [["1", "0", "4"], ["2", "0.5", "1"], ["3", "1", "7"]]) == (2, ["idx", "t"])
    with pytest.raises(ValueError, match=r"every column looks like a time stamp \('t', 'k'\); pass --column"):
        choose(["t", "k"], [["0", "1"], ["1", "2"], ["2", "3"]])


@pytest.mark.parametrize(
    "text, sep, header, column, skipped",
    [
        (
            "t,gyro_x,gyro_y\n" + "".join(f"{k / 100},{(k * 37) % 11 - 5},{k % 3}\n" for k in range(40)),
            "comma",
            True,
            "gyro_x",
            "'t'",
        ),
        ("".join(f"{k} {(k * 37) % 11 - 5}\n" for k in range(40)), "whitespace", False, 1, "'0'"),
        ("gyro\n" + "".join(f"{(k * 37) % 11 - 5}\n" for k in range(40)), "comma", True, "gyro", None),
    ],
)
def test_the_json_names_the_column_and_stderr_says_which(tmp_path, capsys, text, sep, header, column, skipped):
    f = tmp_path / "imu.txt"
    f.write_text(text)
    argv = ["wv", str(f), "--json", "--sep", sep] + ([] if header else ["--no-header"])
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["column"] == column
    if skipped is None:
        assert cap.err == ""  # one column: nothing to say
    else:
        assert cap.err.startswith(f"gmwm: no --column given: reading column {column!r} of imu.txt (skipped {skipped}")
    assert main(argv + ["--column", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["column"] == "0"  # given: named as given
