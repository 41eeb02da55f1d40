"""The lag-one note of ``gmwm select --chain``: with a declared chain the candidates were fitted
through it, so the note says so; it advised "fit with --chain" even when a chain was given."""

from __future__ import annotations

import pytest

from estimator.chain import output_filter_note
from faces.cli import main


def test_the_note_of_a_chained_fit_does_not_advise_the_chain():
    plain = output_filter_note(0.625, 512)
    chained = output_filter_note(0.625, 512, chained=True)
    assert "fit with --chain" in plain
    assert chained == (
        "the lag-one autocorrelation of the detrended data is 0.625: the fit takes the declared chain into account"
    )
    assert output_filter_note(0.01, 512, chained=True) is None  # nothing to say: no note either way


def _smoothed(path, n=512):
    # a 3-sample moving average of white noise: lag-one correlation 2/3
    import random

    rng = random.Random(3)
    e = [rng.gauss(0.0, 1.0) for _ in range(n + 2)]
    path.write_text("gyro_x\n" + "".join(f"{(e[i] + e[i + 1] + e[i + 2]) / 3:.10f}\n" for i in range(n)))
    return path


@pytest.mark.slow  # one chain-aware selection: about 15 s of CPU for its compile (the sibling above is instant)
def test_select_with_a_chain_says_the_chain_is_taken_into_account(tmp_path, capsys):
    f = _smoothed(tmp_path / "x.csv")
    argv = ["select", str(f), "--column", "gyro_x", "--freq", "100", "--candidates", "WN"]
    assert main(argv + ["--chain", "adis16405"]) == 0
    out = capsys.readouterr().out
    assert "note: the lag-one autocorrelation of the detrended data is 0.6" in out
    assert "the fit takes the declared chain into account" in out and "fit with --chain" not in out
