"""``gmwm validate`` on a replicates study (``kind = "replicates"``): the config's checks, the
commands it runs, and (slow) a tiny study end to end."""

from __future__ import annotations

import re

import pytest

from validation.replicates_config import load_replicates_study, replicates_study_from_dict

TINY = """kind = "replicates"
name = "tiny-replicates"
model = "WN+RW"
samples = 1024
runs = 2
replications = 4
seed = 3
[agreement]
samples = 1024
replications = 4
replications_power = 2
wn = [2]
rw = [4]
"""


def test_shipped_replicates_study_and_its_commands(tmp_path):
    st = load_replicates_study("replicates")
    assert st is not None and st.runs == 3 and st.samples == 65536 and st.agreement["samples"] == 262144
    rec = st.recovery_argv(tmp_path / "r.md")
    assert rec[:4] == ["--model", "WN+RW", "--n", "65536"] and rec[-2:] == ["--out", str(tmp_path / "r.md")]
    agr = st.agreement_argv(tmp_path / "a.md")
    assert agr[agr.index("--wn") + 1] == "1,1.05,1.1,2" and agr[agr.index("--rw") + 1] == "1.5,2,4"
    assert load_replicates_study("quick") is None  # an ordinary recovery study goes to load_study


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"runs": 1}, "runs must be an integer >= 2, got 1"),
        ({"model": "WN+QN"}, "model 'WN+QN' is not one of"),
        ({"bogus": 1}, "unknown key 'bogus'"),
        ({"agreement": {"wn": [0]}}, "agreement.wn must be a list of positive factors"),
        ({"agreement": {"size": 3}}, "agreement: unknown key 'size'"),
        ({"kind": "other"}, "kind must be 'replicates'"),
    ],
)
def test_bad_replicates_study_names_the_entry(patch, message):
    raw = {"kind": "replicates", "name": "x", "samples": 1024} | patch
    with pytest.raises(ValueError, match=re.escape(message)):
        replicates_study_from_dict(raw, "x.toml")


@pytest.mark.slow
def test_tiny_replicates_study_end_to_end(tmp_path):
    from faces.cli import main

    (tmp_path / "tiny.toml").write_text(TINY)
    assert main(["validate", str(tmp_path / "tiny.toml"), "--out", str(tmp_path / "out")]) == 0
    folder = tmp_path / "out" / "tiny-replicates"
    rec, agr = (folder / "recovery.md").read_text(), (folder / "agreement.md").read_text()
    assert "| WN sqrt_q | joint (2 runs) |" in rec and "| RW sqrt_q | one long run (2 x N) |" in rec
    assert "| WN | 1 | 4 |" in agr and "| RW | 4 | 2 |" in agr
    assert "study_replicates_rmse --model WN+RW --n 1024" in (folder / "README.md").read_text()
