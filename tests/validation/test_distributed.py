"""Replications sharded over 4 host devices, and over 2 processes joined by jax.distributed,
give the same estimates as one device (replication r always draws from fold_in(root, r))."""

import csv
import os
import socket
import subprocess
import sys

import pytest

STUDY = """name = "tiny"
freqs = [100]
samples = 1024
replications = 8
seed = 3
terms = [{ kind = "WN", sqrt_q = 1e-3 }, { kind = "RW", sqrt_q = 1e-4 }]
"""


def _gmwm(args, devices, tmp_path, **popen):
    env = {
        **os.environ,
        "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}",
        "JAX_PLATFORMS": "cpu",
        "GMWM_CACHE_DIR": str(tmp_path / "cache"),
    }
    cmd = [sys.executable, "-m", "faces.cli", "validate", str(tmp_path / "tiny.toml"), "--no-figures", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **popen)


def _estimates(folder):
    with open(folder / "tiny" / "replications.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [(float(r["WN.sqrt_q"]), float(r["RW.sqrt_q"])) for r in rows]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    (tmp / "tiny.toml").write_text(STUDY)
    p = _gmwm(["--out", str(tmp / "one")], 1, tmp)
    out, _ = p.communicate(timeout=600)
    assert p.returncode in (0, 1) and "Traceback" not in out, out
    return tmp, _estimates(tmp / "one")


def _same(a, b):
    # The same rows through a differently partitioned program: equal to rounding (1e-10 relative).
    assert len(a) == len(b) == 8
    for (w1, r1), (w2, r2) in zip(a, b, strict=True):
        assert abs(w1 / w2 - 1) < 1e-10 and abs(r1 / r2 - 1) < 1e-10


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_sharded_over_four_host_devices(reference):
    tmp, ref = reference
    p = _gmwm(["--out", str(tmp / "four"), "--shard"], 4, tmp)
    out, _ = p.communicate(timeout=600)
    assert p.returncode in (0, 1) and "Traceback" not in out, out
    _same(_estimates(tmp / "four"), ref)


@pytest.mark.slow  # 30-70 s on 2 cores: run with pytest -m slow (suite time)
def test_two_processes_with_jax_distributed(reference):
    tmp, ref = reference
    port = _free_port()
    common = ["--out", str(tmp / "multi"), "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2"]
    procs = [_gmwm([*common, "--process-id", str(i)], 2, tmp) for i in (0, 1)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    for p, out in zip(procs, outs, strict=True):
        assert p.returncode in (0, 1) and "Traceback" not in out, out
    _same(_estimates(tmp / "multi"), ref)
