"""Check that every candidate of a ``gmwm select`` lists one fit: its objective equals ``Q`` recomputed
from its listed parameters and mask (to 1e-9 relative), on a channel of the real ADIS16405 run 1.

    python -m validation.check_select_consistency [--channel gyro_x] [--candidates GM+RW+DR,...]

Without ``--candidates`` the 63 default candidates (minutes at N ~ 1e6). Prints the ranking's head
(objective, Q recomputed, white-in-disguise flag, the listed KF parameters) and exits 1 when the
invariant fails; without the data folder it says so and exits 0 (nothing to check). The bug it
guards against: the GM terms of every sub-model were sorted over all GM slots after the fits, so a
sub-model such as ``GM_2 + RW + DR`` listed the absent ``GM_1``'s start (a 2 dt GM of negligible
amplitude) under the objective of its fitted 5 ms GM, and escaped the white-in-disguise rule.
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp

from estimator.core import masked_wv
from estimator.gmwm import fit_core
from estimator.layout import layout_of
from estimator.selection import (
    candidates_core,
    default_candidates,
    equivalent_masks,
    parse_candidates,
    rank_candidates,
    union_of,
)
from estimator.wavelet_variance import wavelet_variance
from sim.imu_models import PROCESSES

from .study_adis16405 import DATA, read_run

FREQ = 100.0
TOL = 1e-9


def check(x, cands, freq: float = FREQ):
    """``(selection, rel)``: the hq ranking of ``cands`` on the series ``x`` and, per candidate,
    ``|Q(u, mask) - objective| / objective`` of its listed fit."""
    wv = wavelet_variance(x)
    union = union_of(cands)
    layout = layout_of(union)
    eq = equivalent_masks(union, cands)
    counts = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
    core, whiten, _ = fit_core(wv.nu2, wv.scales, layout, "diag", 4, 64, 1e-8, wv.n, wv.eff)
    f = jnp.asarray(freq)
    out = candidates_core(core.u, core.objective, wv.nu2, wv.scales, whiten, f, layout, eq, counts, wv.n, wv.eff, 0.95)
    sel = rank_candidates(cands, out, out["trace"] + out["charge"], "hq", union, freq, wv, "diag", None)

    def q(u, m):
        r = whiten @ (wv.nu2 - masked_wv(layout, u, wv.scales, m))
        return r @ r

    recomputed = jax.vmap(q)(out["u"], out["mask"])
    return sel, recomputed, jnp.abs(recomputed - out["objective"]) / jnp.abs(out["objective"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channel", default="gyro_x")
    ap.add_argument("--candidates", default=None, help="comma-separated models (default: the 63 default candidates)")
    ap.add_argument("--top", type=int, default=8)
    args = ap.parse_args(argv)
    if not DATA.exists():
        print(f"no data folder {DATA}: nothing to check")
        return 0
    cands = default_candidates() if args.candidates is None else parse_candidates(args.candidates)
    t0 = time.perf_counter()
    sel, recomputed, rel = check(jnp.asarray(read_run(DATA)[args.channel]), cands)
    worst = float(jnp.nanmax(rel))
    print(f"{args.channel}, {len(cands)} candidates, union {sel.union}: best {sel.best}")
    print(f"max |Q(u, mask) - objective| / objective = {worst:.3e} ({time.perf_counter() - t0:.0f} s)")
    for r, i in enumerate(sel.order[: args.top], start=1):
        comps = "; ".join(
            f"{c['kind']}{' (b)' if c['at_boundary'] else ''} " + ", ".join(f"{k}={v:.4g}" for k, v in c["kf"].items())
            for c in sel.components[i]
        )
        print(
            f"  {r}. {sel.candidates[i]}: hq {sel.wic[i]:.2f}, objective {sel.objective[i]:.2f} "
            f"(recomputed {float(recomputed[i]):.2f}), white in disguise {sel.white_in_disguise[i]} | {comps}"
        )
    return 0 if worst <= TOL else 1


if __name__ == "__main__":
    sys.exit(main())
