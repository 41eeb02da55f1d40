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

from estimator.core import at_boundary, masked_wv
from estimator.gmwm import fit_core
from estimator.layout import LOG_BETA_DT_RANGE, layout_of
from estimator.selection import (
    MIN_GM_TAU_SAMPLES,
    candidates_core,
    equivalent_masks,
    parse_candidates,
    pick_fits,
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
    for trial in range(3):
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
    """A fast GM (tau = 0.5 dt: white noise in disguise) plus a RW, fitted with the union GM+GM (the
    smallest union with two GM slots, to keep the compile short): the sub-model GM_2 fits the fast GM
    in the second slot, whose absent first slot holds a slower start (the case the old sort over
    all slots swapped: its objective was 907, Q of its listed parameters 5559)."""
    model = NoiseModel.from_continuous("GM+RW", [{"sqrt_q": 0.3, "tau": 0.005}, {"sqrt_q": 2e-2}], FREQ)
    x = model.simulate(jax.random.key(0), 2**12)
    wv = wavelet_variance(x)
    cands = parse_candidates(["GM", "GM+GM"])
    union = union_of(cands)
    layout = layout_of(union)
    core, whiten, _ = fit_core(wv.nu2, wv.scales, layout, "diag", 4, 64, 1e-8, wv.n, wv.eff)
    return wv, cands, union, layout, core, whiten


def _q(layout, wv, whiten, u, mask):
    r = whiten @ (wv.nu2 - masked_wv(layout, u, wv.scales, mask))
    return r @ r


@pytest.mark.slow  # the union's fit and the criteria compile: ~60 s on the shared 2-core machine
def test_every_sub_model_objective_belongs_to_its_parameters(fast_gm_fits):
    wv, _, _, layout, core, whiten = fast_gm_fits
    masks = jnp.asarray(subsets(layout.n_components), dtype=float)
    q = jax.vmap(lambda u, m: _q(layout, wv, whiten, u, m))(core.u, masks)
    assert bool(jnp.all(jnp.isfinite(core.objective)))
    assert jnp.max(jnp.abs(q - core.objective) / core.objective) < 1e-9
    # the sub-models GM_1 and GM_2 are one model: the same fit, the same fast GM in the slot the mask holds
    i1, i2 = (subsets(layout.n_components).index(m) for m in ((True, False), (False, True)))
    assert float(core.objective[i2]) == pytest.approx(float(core.objective[i1]), rel=1e-6)
    lb = layout.gm_log_beta_dt
    tau1, tau2 = (float(jnp.exp(-core.u[i, lb[g]])) for i, g in ((i1, 0), (i2, 1)))  # tau / dt = 1 / (beta dt)
    assert tau1 == pytest.approx(tau2, rel=1e-4) and tau2 < MIN_GM_TAU_SAMPLES


@pytest.mark.slow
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
    assert sel.white_in_disguise[sel.candidates.index("GM")]


def _pick(layout, cands, u_all, nu_hat, tau, whiten):
    masks = jnp.asarray(subsets(layout.n_components), dtype=float)
    obj_all = jax.vmap(lambda u, m: _q_raw(layout, nu_hat, tau, whiten, u, m))(u_all, masks)
    eq = jnp.asarray(equivalent_masks(union_of(cands), cands))
    counts = jnp.asarray([[float(c.count(k)) for k in PROCESSES] for c in cands])
    # one compiled program for both calls (op by op it takes ~20 s on the shared machine)
    return obj_all, jax.jit(pick_fits, static_argnums=0)(layout, u_all, obj_all, nu_hat, tau, whiten, eq, counts)


def _q_raw(layout, nu_hat, tau, whiten, u, mask):
    r = whiten @ (nu_hat - masked_wv(layout, u, tau, mask))
    return r @ r


def test_a_clamped_gm_that_carries_wv_is_not_dropped_from_a_larger_fit():
    """Constructed sub-model fits of the union GM+GM (no fitting: fast): the pair's first GM sits at
    its log(beta dt) clamp (tau = dt / 30, white noise in disguise) with most of the WV at the first
    scales. At its boundary by the clamp rule, but dropping it does not leave a fit of the smaller
    model, so the candidate GM keeps its own sub-model's fit (the old rule took the pair's slow GM
    alone, a fit no GM sub-model had reached). A GM under ``BOUNDARY_SHARE`` of the WV is dropped."""
    layout = layout_of(("GM", "GM"))
    cands = parse_candidates(["GM", "GM+GM"])
    tau = 2.0 ** jnp.arange(1, 12)
    clamp, slow = [LOG_BETA_DT_RANGE[1], jnp.log(1.0)], [jnp.log(0.01), jnp.log(1e-4)]  # slow: tau = 100 dt
    nu_hat = masked_wv(layout, jnp.asarray(clamp + slow), tau, jnp.ones(2))
    whiten = jnp.diag(1.0 / nu_hat)
    own = [jnp.log(0.05), jnp.log(2e-4)]  # a poor single-GM fit (tau = 20 dt, twice the amplitude)
    u_all = jnp.asarray([own + slow, clamp + own, clamp + slow])  # masks (1,0), (0,1), (1,1)
    obj_all, (u_c, obj_c, mask_c) = _pick(layout, cands, u_all, nu_hat, tau, whiten)
    alone = _q_raw(layout, nu_hat, tau, whiten, u_all[2], jnp.asarray([0.0, 1.0]))
    assert alone < obj_all[0]  # the precondition: the old rule (drop every GM at its clamp) took this
    assert at_boundary(layout, u_all[2], layout.component_wv(u_all[2], tau)).tolist() == [True, False]
    assert mask_c[0].tolist() == [1.0, 0.0] and float(obj_c[0]) == float(obj_all[0])
    # the same pair with a negligible first GM (a share ~1e-10 of the WV): dropped, and the better fit
    tiny = [jnp.log(0.5), jnp.log(1e-14)]
    u_all = jnp.asarray([own + slow, clamp + own, tiny + slow])
    obj_all, (u_c, obj_c, mask_c) = _pick(layout, cands, u_all, nu_hat, tau, whiten)
    assert mask_c[0].tolist() == [0.0, 1.0] and bool(jnp.all(u_c[0] == u_all[2]))
    assert float(obj_c[0]) < float(obj_all[0])
    for u, q, m in zip(u_c, obj_c, mask_c, strict=True):
        assert float(q) == pytest.approx(float(_q_raw(layout, nu_hat, tau, whiten, u, m)), rel=1e-12)
