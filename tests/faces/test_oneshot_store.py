"""faces.oneshot: the JAX-free warm `gmwm fit` builds the estimator's JSON object exactly (notes and
all), its key changes with everything the program depends on, and (slow) a warm process that imports
no JAX prints the bytes that the traced path and the old code path print; a stored executable that
fails to load is set aside and the answer is still the same."""

import copy
import json
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.chain import honest_notes, lag_one_core
from estimator.gmwm import fit
from estimator.report import fit_object
from faces import oneshot, programs
from faces.io import dumps, read_column

ROOT = Path(__file__).resolve().parents[2]


def _obj(components):
    return {"model": "+".join(c["kind"] for c in components), "components": components, "file": "f", "column": "x"}


def _gm(tau, edge=False):
    return {"kind": "GM", "kf": {"sqrt_q": 0.3, "tau": tau}, "at_boundary": edge}


@pytest.mark.parametrize("freq", [100.0, 0.5, 1234.5])
@pytest.mark.parametrize("rho1", [None, 0.0, 0.049, 0.051, -0.3, 0.6])
@pytest.mark.parametrize("n", [64, 1000, 10**6])
def test_notes_are_honest_notes(freq, rho1, n):
    comps = [
        {"kind": "WN", "kf": {"sqrt_q": 1e-3}, "at_boundary": False},
        _gm(0.5 / freq),
        _gm(1.999 / freq),
        _gm(2.0 / freq),
        _gm(30.0 / freq),
        _gm(0.1 / freq, edge=True),
    ]
    for pick in ([0], [0, 1], [1, 4], [0, 2, 3, 5], list(range(6))):
        obj = _obj([copy.deepcopy(comps[i]) for i in pick])
        outs = [np.float64(0.0 if rho1 is None else rho1)]
        got = oneshot.notes(copy.deepcopy(obj), freq, None if rho1 is None else 0, outs, n)
        want = honest_notes(copy.deepcopy(obj), freq, rho1, n)
        assert dumps(got) == dumps(want)
    # the grid reaches every branch: a white-equivalent note and a lag-one note
    both = oneshot.notes(_obj([_gm(0.5 / freq)]), freq, 0, [np.float64(0.9)], n)
    assert "white_equivalent" in both["components"][0] and both["lag_one"] == 0.9 and len(both["notes"]) == 2


def _smoothed(n, seed):
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(n + 2)
    return (w[2:] + w[1:-1] + w[:-2]) / 3 + np.cumsum(1e-3 * rng.standard_normal(n))  # lag-one ~ 2/3: a note


def test_builder_is_fit_object():
    x, freq, n = _smoothed(2048, 4), 50.0, 2048
    result = fit(jnp.asarray(x), "WN+GM+RW", freq)
    kf, rho = result.kf(), lag_one_core(jnp.asarray(x))
    leaves, treedef = jax.tree.flatten((result, kf, rho))
    meta = oneshot.output_meta(treedef, result)
    assert meta is not None
    outs = [np.asarray(v) for v in leaves]
    got = oneshot.notes(oneshot.object_from_outputs(meta, outs, "rec.csv", "gyro"), freq, meta["rho1"], outs, n)
    kf_floats = [{k: float(v) for k, v in row.items()} for row in kf]
    want = honest_notes(fit_object(result, "rec.csv", "gyro", kf=kf_floats), freq, float(rho), n)
    assert dumps(got) == dumps(want)
    assert "lag_one" in want  # the diagnostic branch was exercised, not only the plain object
    # the meta pickles (it is stored) and holds no JAX object
    assert pickle.loads(pickle.dumps(meta)) == meta


def test_key_changes_with_everything_the_program_depends_on(monkeypatch):
    opts = {"robust": False, "eff": 0.6, "weighting": "diag", "levels": None}
    base = oneshot._key("WN+RW", opts, 4096, True)
    assert oneshot._key("WN+RW", dict(opts), 4096, True) == base
    changed = [
        oneshot._key("WN+GM", opts, 4096, True),
        oneshot._key("WN+RW", opts | {"robust": True}, 4096, True),
        oneshot._key("WN+RW", opts | {"eff": 0.7}, 4096, True),
        oneshot._key("WN+RW", opts | {"weighting": "full"}, 4096, True),
        oneshot._key("WN+RW", opts | {"levels": 8}, 4096, True),
        oneshot._key("WN+RW", opts, 4097, True),
        oneshot._key("WN+RW", opts, 4096, False),
    ]
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    changed.append(oneshot._key("WN+RW", opts, 4096, True))
    monkeypatch.delenv("XLA_FLAGS")
    monkeypatch.setattr(programs, "code_fingerprint", lambda: "another tree")
    changed.append(oneshot._key("WN+RW", opts, 4096, True))
    assert len(set(changed)) == len(changed) and base not in changed


RUN = r"""
import json, sys
import faces.cli
code = faces.cli.main(sys.argv[1:])
print(json.dumps({"code": code, "jax": "jax" in sys.modules}), file=sys.stderr)
"""


def _gmwm(argv, cache, **env):
    env = dict(os.environ, PYTHONPATH=str(ROOT), GMWM_CACHE_DIR=str(cache), **env)
    proc = subprocess.run([sys.executable, "-c", RUN, *argv], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    info = json.loads(proc.stderr.strip().splitlines()[-1])
    assert info["code"] == 0, proc.stderr[-2000:]
    return proc.stdout, info["jax"]


@pytest.mark.slow  # a fresh process compiles the fit (about 30-60 s on the shared 2-core machine)
def test_warm_process_without_jax_prints_the_same_bytes(tmp_path):
    x = _smoothed(4096, 9)
    f = tmp_path / "rec.csv"
    f.write_text("t,gyro\n" + "\n".join(f"{i / 100},{v:.10e}" for i, v in enumerate(x)) + "\n")
    argv = ["fit", str(f), "--column", "gyro", "--freq", "100", "--model", "WN+RW", "--json"]
    values = read_column(f, "gyro")  # the old code path: csv module, a list, the estimator's fit
    r = fit(jnp.asarray(values), "WN+RW", 100.0, robust=False, eff=0.6, weighting="diag", levels=None)
    rho1 = float(lag_one_core(jnp.asarray(values)))
    old = honest_notes(r.to_dict() | {"file": str(f), "column": "gyro"}, 100.0, rho1, len(values))
    expected = dumps(old) + "\n"
    assert "notes" in old
    cache = tmp_path / "cache"
    cold, cold_jax = _gmwm(argv, cache)
    (entry,) = (cache / "programs").glob("oneshot-*.pkl")
    warm, warm_jax = _gmwm(argv, cache)
    assert (cold_jax, warm_jax) == (True, False)
    assert cold == warm == expected
    # an executable that does not load: set aside, the traced path answers, and it is not written again
    data = pickle.loads(entry.read_bytes())
    data["executable"] = b"not an executable"
    entry.write_bytes(pickle.dumps(data))
    again, again_jax = _gmwm(argv, cache)
    assert again == expected and again_jax
    assert entry.with_suffix(".failed").exists() and not entry.exists()
    assert _gmwm(argv, cache) == (expected, True) and not entry.exists()
    # the store off: the program store's path, the same bytes
    assert _gmwm(argv, tmp_path / "off", GMWM_PROGRAM_CACHE="0")[0] == expected
    assert not math.isnan(json.loads(warm)["objective"])
