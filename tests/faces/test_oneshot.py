"""The one-shot `gmwm fit` path (issue 18): what it computes inside its stored program is what the
eager code computes, bit for bit; the LAPACK preload leaves scipy.linalg out and the kernels working;
no tqdm without a bar; and (slow) a warm process runs no JAX program but its stored fit."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from estimator.chain import lag_one, lag_one_core
from faces import progress
from sim.imu_models import PROCESSES, NoiseModel

ROOT = Path(__file__).resolve().parents[2]


def _bits(tree):
    return [np.asarray(v).tobytes() for v in jax.tree.leaves(tree)]


def test_kf_table_in_a_program_is_the_eager_table():
    # every registered process, at parameters that are not round numbers, at a frequency that is not
    rng = np.random.default_rng(18)
    kinds = [k for k in PROCESSES if k in ("WN", "QN", "GM", "RW", "DR")]
    freq = 123.456
    tables = []
    for k in kinds:
        cls = PROCESSES[k]
        u = jnp.asarray(rng.uniform(-8.0, -1.0, cls.n_params))
        tables.append(cls.from_unconstrained(u))
    model = NoiseModel(tuple(tables))
    eager = model.to_continuous(jnp.asarray(freq))
    traced = jax.jit(lambda m, f: m.to_continuous(f))(model, jnp.asarray(freq))
    assert _bits(eager) == _bits(traced)


def test_lag_one_in_a_program_is_the_eager_value():
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.standard_normal(5000)) * 1e-3 + rng.standard_normal(5000)
    got = jax.jit(lag_one_core)(jax.device_put(x))
    assert float(got) == lag_one(x)
    assert abs(float(got)) < 0.2  # white noise plus a slow walk: small, not a filter's 0.5+


def test_no_tqdm_object_without_a_bar(monkeypatch):
    monkeypatch.delenv("GMWM_PROGRESS", raising=False)
    bar = progress.Stages("gmwm fit", 2)
    assert isinstance(bar._bar, progress._NoBar)  # pytest's stderr is not a terminal
    bar.step("reading")
    bar.close()
    monkeypatch.setenv("GMWM_PROGRESS", "1")
    with progress.Stages("gmwm fit", 1) as shown:
        assert not isinstance(shown._bar, progress._NoBar)


PRELOAD = r"""
import sys
from faces.programs import preload_lapack
preload_lapack()
assert "scipy.linalg" not in sys.modules and "scipy.linalg.cython_lapack" in sys.modules
import jax, jax.numpy as jnp
from jax._src.lax import linalg
linalg.initialize_lapack()  # what calling a stored program does on the CPU
a = jnp.asarray([[4.0, 1.0], [1.0, 3.0]])
x = jnp.linalg.solve(a, jnp.asarray([1.0, 2.0]))
assert jnp.allclose(a @ x, jnp.asarray([1.0, 2.0]), rtol=0, atol=1e-14), x
assert "scipy.linalg" not in sys.modules
import scipy.linalg  # a later ordinary import still works and reuses the preloaded modules
from scipy.linalg import cython_lapack
assert cython_lapack is sys.modules["scipy.linalg.cython_lapack"]
assert abs(scipy.linalg.solve([[4.0, 1.0], [1.0, 3.0]], [1.0, 2.0])[1] - 7.0 / 11.0) < 1e-15
print("ok")
"""


def test_lapack_preload_leaves_scipy_linalg_out():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", PRELOAD], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


@pytest.mark.slow  # two fresh processes, the first compiles a fit (about 30-60 s on the shared 2-core machine)
def test_warm_one_shot_fit_runs_only_its_stored_program(tmp_path):
    rng = np.random.default_rng(3)
    x = 1e-2 * rng.standard_normal(4096) + np.cumsum(1e-4 * rng.standard_normal(4096))
    f = tmp_path / "rec.csv"
    f.write_text("t,gyro\n" + "\n".join(f"{i / 100},{v:.10e}" for i, v in enumerate(x)) + "\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), GMWM_CACHE_DIR=str(tmp_path / "cache"), JAX_LOG_COMPILES="1")
    argv = [sys.executable, "-m", "faces.cli", "fit", str(f), "--column", "gyro", "--freq", "100", "--model", "WN+RW"]
    outs = []
    for _ in range(2):
        proc = subprocess.run(argv + ["--json"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        outs.append(proc)
    assert outs[0].stdout == outs[1].stdout
    compiled = [ln.split()[1] for ln in outs[1].stderr.splitlines() if ln.startswith("Compiling ")]
    assert compiled == [], compiled  # faces.oneshot: the stored executable runs through jaxlib, nothing is traced
