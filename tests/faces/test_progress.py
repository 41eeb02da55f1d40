"""faces.progress: the stage bar is drawn on stderr only when asked (or on a terminal)."""

from faces.fit_cmd import not_converged_reason
from faces.progress import Stages, close_all


def test_bar_on_stderr_when_forced(capsys, monkeypatch):
    monkeypatch.setenv("GMWM_PROGRESS", "1")
    with Stages("gmwm select", 2) as bar:
        bar.step("reading x.csv")
        bar.step("fitting 63 candidates")
    out = capsys.readouterr()
    assert out.out == ""
    assert "gmwm select: reading x.csv" in out.err and "gmwm select: fitting 63 candidates" in out.err


def test_no_bar_off_a_terminal_and_close_all(capsys, monkeypatch):
    monkeypatch.delenv("GMWM_PROGRESS", raising=False)
    bar = Stages("gmwm fit", 3)
    bar.step("reading")
    close_all()
    bar.close()  # closing twice is harmless
    assert capsys.readouterr().err == ""  # pytest's stderr is not a terminal


def test_not_converged_reason_names_the_cause():
    obj = {"model": "WN+GM+GM+GM+GM+GM+GM+RW", "num_steps": 64}
    assert "reached its step limit (64 of 64)" in not_converged_reason(obj)
    obj["num_steps"] = 12
    assert "stopped after 12 steps" in not_converged_reason(obj)
