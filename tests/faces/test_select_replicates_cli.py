"""``gmwm select FILE1 FILE2 ...``: every candidate fitted jointly, ranked by the single selection's
criterion, the chosen model's agreement test, and bad input as for ``gmwm fit FILE1 FILE2 ...``."""

import json

import jax
import jax.numpy as jnp
import pytest

from faces.cli import main
from faces.io import read_column
from tests.faces.test_replicates_cli import MODEL, _file, error_cases

CANDS = "WN,WN+RW"


def test_select_replicates_json_and_text(tmp_path, capsys):
    from estimator.replicates import fit_replicates

    files = [_file(tmp_path / f"run{i}.csv", 2048, i) for i in range(3)]  # one length: shares the compile below
    out_file = tmp_path / "sel.json"
    args = ["select", *map(str, files), "--column", "gyro", "--freq", "100", "--candidates", CANDS]
    assert main(args + ["--json", "--out", str(out_file), "--criterion", "hq"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == json.loads(out_file.read_text())
    assert out["best"] == "WN+RW" and out["n"] == 6144 and out["levels"] == 30
    assert [r["model"] for r in out["ranking"]] == ["WN+RW", "WN"]
    assert out["file"] == [str(f) for f in files]
    assert [r["file"] for r in out["replicates"]] == [str(f) for f in files]
    assert [r["n"] for r in out["replicates"]] == [2048] * 3
    # the agreement test is the joint fit of the chosen model, exactly `gmwm fit FILES --model BEST`
    xs = [jnp.asarray(read_column(f, "gyro")) for f in files]
    ref = fit_replicates(xs, "WN+RW", 100.0).to_dict([str(f) for f in files])
    assert out["joint_p_value"] == pytest.approx(ref["joint_p_value"], rel=1e-9)
    assert [r["p_value"] for r in out["replicates"]] == pytest.approx([r["p_value"] for r in ref["replicates"]])
    assert out["agreement"]["model"] == "WN+RW"
    wn, rw = (next(r for r in out["ranking"] if r["model"] == m) for m in ("WN", "WN+RW"))
    assert rw["wic"] < wn["wic"] and wn["objective"] > rw["objective"] and rw["penalty"] > wn["penalty"] > 0
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "joint fit of 3 recordings" in text and "chosen model: WN+RW" in text
    assert "agreement test: joint p-value" in text and str(files[1]) in text


@pytest.mark.slow  # 25-70 s on 2 cores (suite time): run with pytest -m slow
def test_identical_copies_keep_the_single_optimism():
    """R copies of one series: the stacked objective is R times the single one and, by the algebra of
    the block-diagonal stack (H and the cross term R times, V and Omega R blocks), the optimism
    ``2 tr(Omega G S V)`` is the single run's: a check of the stacking independent of the code path."""
    from estimator.replicates_select import select_replicates

    x = MODEL.simulate(jax.random.key(11), 2048)
    three = select_replicates([x, x, x], 100.0, ["WN", "WN+RW"], criterion="hq").selection
    one = select_replicates([x], 100.0, ["WN", "WN+RW"], criterion="hq").selection
    assert three.objective == pytest.approx([3.0 * q for q in one.objective], rel=1e-8)
    assert three.optimism == pytest.approx(one.optimism, rel=1e-6)
    assert three.n == 3 * one.n and three.levels == 3 * one.levels


def test_select_on_one_run_equals_single_select():
    """With one run, the stacked ranking is the single selection's (same union fit, same criterion)."""
    from estimator.replicates_select import select_replicates
    from estimator.selection import select

    x = MODEL.simulate(jax.random.key(7), 4096)
    one = select_replicates([x], 100.0, ["WN", "WN+RW"], criterion="hq").selection
    ref = select(x, 100.0, ["WN", "WN+RW"], criterion="hq")
    assert one.order == ref.order
    assert one.wic == pytest.approx(ref.wic, rel=1e-9) and one.objective == pytest.approx(ref.objective, rel=1e-9)


def test_select_replicate_errors_name_the_file(tmp_path, capsys):
    a, cases = error_cases(tmp_path)  # the checks of gmwm fit FILE1 FILE2 ...
    cases += [
        ([a, a, "--criterion", "bootstrap"], "--criterion bootstrap is not available with several files"),
        ([a, a, "--scales", "2:8"], "--chain and --scales are not available with several files"),
    ]
    out_file = tmp_path / "never.json"
    for extra, msg in cases:
        code = main(["select", *map(str, extra), "--freq", "100", "--candidates", CANDS, "--out", str(out_file)])
        err = capsys.readouterr().err
        assert code == 2 and msg in err and "Traceback" not in err, (extra, err)
        assert err.startswith("gmwm: error: ") and err.count("\n") == 1
    assert not out_file.exists()
