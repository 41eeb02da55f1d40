"""faces/cold_stage_timer.py's Timeline: each interval goes to the innermost open stage, the rows add up to
the elapsed time, and a wrapped call that raises leaves the stack as it was."""

import time
import types

import pytest

from faces.cold_stage_timer import Timeline


def _spin(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def test_nested_intervals_go_to_the_innermost_stage_and_add_up():
    tl = Timeline()
    t0 = tl.last[0]
    tl.switch("outer")
    _spin(0.02)
    tl.push("inner")
    _spin(0.05)
    tl.pop()
    _spin(0.02)
    tl.switch("end")
    elapsed = tl.last[0] - t0  # contiguous intervals: the rows must add up to this
    rows = tl.rows
    assert set(rows) == {"Python start-up and numpy", "outer", "inner"}
    assert rows["inner"][0] >= 0.05
    assert rows["outer"][0] >= 0.04  # its two parts; the inner one counted once (the sum below)
    assert sum(w for w, _ in rows.values()) == pytest.approx(elapsed, rel=1e-9)
    assert rows["inner"][1] > 0.0  # spinning costs CPU time


def test_wrap_labels_a_call_and_survives_an_exception():
    tl = Timeline()
    owner = types.SimpleNamespace(work=lambda s: _spin(s), fail=lambda: 1 / 0)
    tl.wrap(owner, "work", "work")
    tl.wrap(owner, "fail", lambda: "failing")
    tl.wrap(owner, "absent", "never")  # nothing to wrap: left alone
    owner.work(0.03)
    with pytest.raises(ZeroDivisionError):
        owner.fail()
    assert tl.stack == ["Python start-up and numpy"]
    assert tl.rows["work"][0] >= 0.03 and "failing" in tl.rows and not hasattr(owner, "absent")
