"""faces.programs: a fit served from the store of traced programs is the in-process fit, bit for
bit, and `gmwm fit --json` prints what the old code path (csv module, list, estimator.gmwm.fit)
printed, in this process and in a fresh one that loads the stored program."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.gmwm import fit
from faces import programs
from faces.cli import main
from faces.io import dumps, read_column

ROOT = Path(__file__).resolve().parents[2]
N = 2048


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from sim.imu_models import NoiseModel

    model = NoiseModel.from_continuous("WN+RW", [{"sqrt_q": 1e-2}, {"sqrt_q": 1e-2}], 100.0)
    x = model.simulate(jax.random.key(1), N)
    f = tmp_path_factory.mktemp("rec") / "gyro.csv"
    f.write_text("t,gyro\n" + "\n".join(f"{i},{float(v):.10e}" for i, v in enumerate(x)) + "\n")
    return f


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    if len(la) != len(lb):
        return False
    return all(np.asarray(u).tobytes() == np.asarray(v).tobytes() for u, v in zip(la, lb, strict=True))


@pytest.mark.slow  # three compiles of a fit (about 60 s on the shared 2-core machine); the JSON test below covers the CLI
def test_stored_program_is_the_same_fit(recording, tmp_path, monkeypatch):
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path))
    x = np.asarray(read_column(recording, "gyro"))
    ref = fit(jnp.asarray(x), "WN", 100.0)
    opts = {"robust": False, "eff": 0.6, "weighting": "diag", "levels": None}

    def program(s, g):
        return fit(s, "WN", g, **opts)

    static = ("WN", tuple(sorted(opts.items())))
    args = (jnp.asarray(x), jnp.asarray(100.0))
    first, how1 = programs.load_or_export(program, "test.fit", static, *args)
    again, how2 = programs.load_or_export(program, "test.fit", static, *args)
    assert (how1, how2) == ("traced", "loaded")
    assert len(list((tmp_path / "programs").glob("*.pkl"))) == 1
    got1, got2 = first(*args), again(*args)
    assert type(got2) is type(ref) and got2.kinds == ref.kinds and got2.dof == ref.dof
    assert _leaves_equal(got1, ref) and _leaves_equal(got2, ref)
    # another static argument is another program
    _, how3 = programs.load_or_export(program, "test.fit", static + ("x",), *args)
    assert how3 == "traced"


def test_broken_entry_is_traced_again(tmp_path, monkeypatch):
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path))
    args = (jnp.arange(4.0),)
    _, how = programs.load_or_export(lambda a: a * 2.0, "test.double", (), *args)
    (entry,) = (tmp_path / "programs").glob("*.pkl")
    entry.write_bytes(b"not a pickle")
    prog, how = programs.load_or_export(lambda a: a * 2.0, "test.double", (), *args)
    assert how == "traced" and prog(*args).tolist() == [0.0, 2.0, 4.0, 6.0]


def _old_json(recording, argv_column="gyro"):
    """What `gmwm fit --json` printed before faces.programs and read_column_array."""
    values = read_column(recording, argv_column)
    r = fit(jnp.asarray(values), "WN+RW", 100.0, robust=False, eff=0.6, weighting="diag", levels=None)
    return dumps(r.to_dict() | {"file": str(recording), "column": argv_column}) + "\n"


@pytest.mark.slow  # a fresh process, about 25 s on 2 cores
def test_fit_json_is_unchanged_in_process_and_in_a_fresh_process(recording, tmp_path, monkeypatch, capsys):
    cache = tmp_path / "cache"
    monkeypatch.setenv("GMWM_CACHE_DIR", str(cache))
    argv = ["fit", str(recording), "--column", "gyro", "--freq", "100", "--model", "WN+RW", "--json"]
    expected = _old_json(recording)
    assert main(argv) == 0
    assert capsys.readouterr().out == expected
    assert len(list((cache / "programs").glob("*.pkl"))) == 1
    env = dict(os.environ, PYTHONPATH=str(ROOT), GMWM_CACHE_DIR=str(cache))
    proc = subprocess.run(
        [sys.executable, "-m", "faces.cli", *argv], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == expected
    assert json.loads(proc.stdout)["n"] == N
