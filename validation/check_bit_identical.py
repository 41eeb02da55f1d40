"""Dump the estimator's numbers (fits, asymptotic and bootstrap intervals, a selection) as float hex,
to show that a refactor changed no number bit for bit: run it under two trees and compare the files::

    git archive BASE | tar -x -C /tmp/base
    (cd /tmp/base && PYTHONPATH=$PWD python /path/to/validation/check_bit_identical.py /tmp/a.json)
    PYTHONPATH=$PWD python -m validation.check_bit_identical /tmp/b.json && cmp /tmp/a.json /tmp/b.json

(N = 8192 at 100 Hz; about 20 minutes on a loaded 2-core CPU, mostly compilation.)
"""

from __future__ import annotations

import json
import sys

import jax
import jax.numpy as jnp

import sim.imu_models  # noqa: F401  (switches float64 on, in this tree and in older ones)

IV = ("est", "est_low", "est_high", "est_se", "kf", "kf_low", "kf_high", "kf_se")


def _hex(a) -> list[str]:
    return [float(v).hex() for v in jnp.ravel(jnp.asarray(a, dtype=jnp.float64))]


def main(path: str) -> None:
    from estimator.gmwm import fit
    from estimator.inference import asymptotic_intervals, bootstrap
    from estimator.selection import select
    from sim.imu_models import NoiseModel

    truth = NoiseModel.from_continuous(
        "WN+QN+GM+RW+DR",
        [{"sqrt_q": 1e-3}, {"Q": 3e-4}, {"sqrt_q": 3e-4, "tau": 0.5}, {"sqrt_q": 3e-5}, {"omega": 1e-5}],
        100.0,
    )
    x = truth.simulate(jax.random.key(7), 8192)
    out = {}
    for model in ("WN+QN+GM+RW+DR", "WN+GM+GM+RW"):
        r = fit(x, model, 100.0)
        iv = asymptotic_intervals(r)
        out[model] = {
            "u": _hex(r.u),
            "obj": _hex(r.objective),
            "p": _hex(r.p_value),
            "edge": _hex(r.at_boundary),
            "iv": {k: _hex(getattr(iv, k)) for k in IV},
            "json": json.dumps(r.to_dict()),
        }
    b = bootstrap(fit(x, "WN+GM+RW", 100.0), 1, 4)
    out["boot"] = {k: _hex(getattr(b.intervals, k)) for k in IV if k[-2:] != "se"} | {"p": _hex(b.p_value)}
    out["select"] = json.dumps(select(x, 100.0, None, max_gm=1).to_dict())
    with open(path, "w") as fh:
        json.dump(out, fh)
    print("written", path)


if __name__ == "__main__":
    main(sys.argv[1])
