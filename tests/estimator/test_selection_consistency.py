"""Every sub-model fit and every candidate of a selection lists parameters, mask and objective of one
fit: the objective equals Q recomputed from the listed parameters and mask.

The bug this guards against (ADIS16405 gyro_x, issue 17): the GM terms of every sub-model were
sorted by correlation time over all GM slots after the fits, also the slots the sub-model leaves
out, so a sub-model ``GM_2 + RW`` listed the absent ``GM_1``'s start (a 2 dt GM of negligible
amplitude) under the objective of its fitted 5 ms GM, and the white-in-disguise rule, which reads
the listed parameters, let it rank first.
"""

import jax
import jax.numpy as jnp
import pytest

from estimator.core import masked_wv
from estimator.gmwm import fit_core
from estimator.layout import layout_of
from estimator.selection import (
    MIN_GM_TAU_SAMPLES,
    candidates_core,
    equivalent_masks,
    parse_candidates,
    rank_candidates,
    union_of,
)
from estimator.starts import subsets
from estimator.wavelet_variance import wavelet_variance
from sim.imu_models import PROCESSES, NoiseModel

FREQ = 100.0


def _blocks(layout, u):
    return [tuple(float(v) for v in u[s : s + 2]) for s in layout.gm_log_beta_dt]


def test_sort_gm_within_sorts_only_the_sub_models_gm_slots():
    """Against a brute-force reference: the sub-model's GM blocks by decreasing log(beta dt) over the
    slots they hold, the absent ones untouched; with every GM present it is ``sort_gm``."""
    layout = layout_of(("WN", "GM", "GM", "GM", "RW"))
    key = jax.random.key(3)
    for trial in range(6):
        u = jax.random.normal(jax.random.fold_in(key, trial), (layout.n_params,))
        blocks = _blocks(layout, u)
        for mask in subsets(layout.n_components):
            got = _blocks(layout, layout.sort_gm_within(u, jnp.asarray(mask, dtype=float)))
            on = [mask[i] for i in layout.gm]
            slots = [j for j, b in enumerate(on) if b]
            want = list(blocks)
            for j, blk in zip(slots, sorted((blocks[j] for j in slots), key=lambda b: -b[0]), strict=True):
                want[j] = blk
            assert got == want, (mask, got, want)
        full = layout.sort_gm_within(u, jnp.ones(layout.n_components))
        assert jnp.array_equal(full, layout.sort_gm(u))


@pytest.fixture(scope="module")
def fast_gm_fits():
    """A fast GM (tau = 0.5 dt: white noise in disguise) plus a RW, fitted with the union GM+GM+RW:
    the sub-model GM_2 + RW fits the fast GM in the second slot, whose absent first slot holds a
    slower start (the case the old sort over all slots swapped)."""
    model = NoiseModel.from_continuous("GM+RW", [{"sqrt_q": 0.3, "tau": 0.005}, {"sqrt_q": 2e-2}], FREQ)
    x = model.simulate(jax.random.key(0), 2**12)
    wv = wavelet_variance(x)
    cands = parse_candidates(["GM", "RW", "GM+RW", "GM+GM+RW"])
    union = union_of(cands)
    layout = layout_of(union)
    core, whiten, _ = fit_core(wv.nu2, wv.scales, layout, "diag", 4, 64, 1e-8, wv.n, wv.eff)
    return wv, cands, union, layout, core, whiten


def _q(layout, wv, whiten, u, mask):
    r = whiten @ (wv.nu2 - masked_wv(layout, u, wv.scales, mask))
    return r @ r


def test_every_sub_model_objective_belongs_to_its_parameters(fast_gm_fits):
    wv, _, _, layout, core, whiten = fast_gm_fits
    masks = jnp.asarray(subsets(layout.n_components), dtype=float)
    q = jax.vmap(lambda u, m: _q(layout, wv, whiten, u, m))(core.u, masks)
    assert bool(jnp.all(jnp.isfinite(core.objective)))
    assert jnp.max(jnp.abs(q - core.objective) / core.objective) < 1e-9
    # the sub-models GM_1+RW and GM_2+RW are one model: the same fit, the same fast GM in the slot the mask holds
    i1, i2 = (subsets(layout.n_components).index(m) for m in ((True, False, True), (False, True, True)))
    assert float(core.objective[i2]) == pytest.approx(float(core.objective[i1]), rel=1e-6)
    lb = layout.gm_log_beta_dt
    tau1, tau2 = (float(jnp.exp(-core.u[i, lb[g]])) for i, g in ((i1, 0), (i2, 1)))  # tau / dt = 1 / (beta dt)
    assert tau1 == pytest.approx(tau2, rel=1e-4) and tau2 < MIN_GM_TAU_SAMPLES


def test_every_candidate_objective_belongs_to_its_listed_fit(fast_gm_fits):
    """The invariant over all candidates of a small select, and the disguise rule on the listed fit:
    a candidate whose listed GM is faster than 2 dt ranks after every candidate without one."""
    wv, cands, union, layout, core, whiten = fast_gm_fits
    eq = equivalent_masks(union, cands)
    counts = tuple(tuple(float(c.count(k)) for k in PROCESSES) for c in cands)
    f = jnp.asarray(FREQ)
    out = candidates_core(core.u, core.objective, wv.nu2, wv.scales, whiten, f, layout, eq, counts, wv.n, wv.eff, 0.95)
    q = jax.vmap(lambda u, m: _q(layout, wv, whiten, u, m))(out["u"], out["mask"])
    assert jnp.max(jnp.abs(q - out["objective"]) / out["objective"]) < 1e-9
    sel = rank_candidates(cands, out, out["trace"] + out["charge"], "hq", union, FREQ, wv, "diag", None)
    for i, comps in enumerate(sel.components):
        assert [c["kind"] for c in comps] == list(cands[i])
        fast = [c["kf"]["tau"] < MIN_GM_TAU_SAMPLES / FREQ for c in comps if c["kind"] == "GM" and not c["at_boundary"]]
        assert sel.white_in_disguise[i] == any(fast)
    assert sel.white_in_disguise[sel.candidates.index("GM+RW")]
    assert not sel.white_in_disguise[sel.order[0]]
