"""``python -m validation.crlb_tables``'s argument parser: ``--help`` is help (it was read as a study
name), a misspelt study or option is one line and exit code 2, before any work."""

from __future__ import annotations

import pytest

from validation import crlb_tables


def _exit(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        crlb_tables.main(argv)
    return stop.value.code, capsys.readouterr()


def test_help_lists_the_shipped_studies(capsys):
    code, out = _exit(["--help"], capsys)
    assert code == 0
    assert "usage: python -m validation.crlb_tables" in out.out and "--summary" in out.out
    for name in crlb_tables.shipped_results():
        assert name in out.out
    assert "quick" in crlb_tables.shipped_results()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nope"], "unknown study 'nope': expected one of "),
        (["quick", "gyro-memz"], "unknown study 'gyro-memz'"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_arguments_are_one_line(argv, message, capsys, monkeypatch):
    monkeypatch.setattr(crlb_tables, "table", lambda name: pytest.fail(f"worked on {name} before the check"))
    code, out = _exit(argv, capsys)
    lines = out.err.strip().splitlines()
    assert code == 2 and out.out == ""
    assert len(lines) == 1 and lines[0].startswith("python -m validation.crlb_tables: error: ") and message in lines[0]
