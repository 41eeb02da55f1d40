"""Where each component's parameters sit in the estimator's unconstrained vector.

A model ``WN+GM+RW`` is optimised as one vector ``u`` in R^p, the concatenation of the
components' ``to_unconstrained`` vectors in canonical order. The layout is static (it only
depends on the model's kinds), hashable, and shared by the objective, the starting values and
the reports.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import jax.numpy as jnp
from jaxtyping import Array, Float

from sim.imu_models import PROCESSES, NoiseProcess, parse_model
from sim.imu_models.registry import ON_CHANGE

# Clamps on the unconstrained parameters that keep every formula finite. A GM term's
# log(beta dt) lies in [log 1e-12, log 30]: beyond 1e12 samples of correlation time phi rounds
# to 1 in float64, and below 1/30 sample it is white noise to 13 digits. Log-amplitudes stay in
# the float64 exponent range. (math.log, not jnp.log: the same float64 values, -27.631021115928547
# and 3.4011973816621555, without a JAX operation when the module is imported.)
LOG_BETA_DT_RANGE = (math.log(1e-12), math.log(30.0))
LOG_AMPLITUDE_RANGE = (-690.0, 690.0)


@dataclasses.dataclass(frozen=True)
class Layout:
    kinds: tuple[str, ...]
    classes: tuple[type[NoiseProcess], ...] = dataclasses.field(default=(), repr=False)
    """The registered classes of ``kinds`` (looked up when not given): part of the layout's
    identity, so that compiled functions of a process that is registered again are not reused."""

    first_level = 1
    """The level of the first scale fitted (``estimator.chain.ChainLayout`` may start higher)."""
    chain = None
    """A declared signal chain (``estimator.chain.ChainLayout``); None: the processes are observed directly."""

    def __post_init__(self):
        if not self.classes:
            object.__setattr__(self, "classes", tuple(PROCESSES[k] for k in self.kinds))

    @functools.cached_property
    def slices(self) -> tuple[tuple[int, int], ...]:
        bounds = list(itertools.accumulate((c.n_params for c in self.classes), initial=0))
        return tuple(zip(bounds[:-1], bounds[1:], strict=True))

    @property
    def n_components(self) -> int:
        return len(self.kinds)

    @property
    def n_params(self) -> int:
        return self.slices[-1][1]

    @functools.cached_property
    def owner(self) -> tuple[int, ...]:
        """The component index of every entry of ``u`` (``u[i]`` belongs to component ``owner[i]``)."""
        return tuple(c for c, (a, b) in enumerate(self.slices) for _ in range(a, b))

    @functools.cached_property
    def amplitude(self) -> tuple[int, ...]:
        """The index in ``u`` of each component's log-amplitude."""
        return tuple(s + c.amplitude_index for c, (s, _) in zip(self.classes, self.slices, strict=True))

    @functools.cached_property
    def gm(self) -> tuple[int, ...]:
        """Indices of the GM components."""
        return tuple(i for i, k in enumerate(self.kinds) if k == "GM")

    @functools.cached_property
    def gm_log_beta_dt(self) -> tuple[int, ...]:
        """The index in ``u`` of each GM component's log(beta dt)."""
        return tuple(self.slices[i][0] for i in self.gm)

    def clamp(self, u: Float[Array, " p"]) -> Float[Array, " p"]:
        lo = jnp.full(self.n_params, LOG_AMPLITUDE_RANGE[0])
        hi = jnp.full(self.n_params, LOG_AMPLITUDE_RANGE[1])
        if self.gm:
            idx = jnp.asarray(self.gm_log_beta_dt)
            lo = lo.at[idx].set(LOG_BETA_DT_RANGE[0])
            hi = hi.at[idx].set(LOG_BETA_DT_RANGE[1])
        return jnp.clip(u, lo, hi)

    def components(self, u: Float[Array, " p"]) -> tuple[NoiseProcess, ...]:
        u = self.clamp(u)
        return tuple(c.from_unconstrained(u[a:b]) for c, (a, b) in zip(self.classes, self.slices, strict=True))

    def component_wv(self, u: Float[Array, " p"], tau: Float[Array, " J"]) -> Float[Array, "K J"]:
        """Each component's theoretical wavelet variance at the scales ``tau`` (samples)."""
        return jnp.stack([c.theoretical_wv(tau) for c in self.components(u)])

    def difference_spectrum(self, u: Float[Array, " p"], mask=None):
        """The first-difference spectrum ``f -> S_d(f)`` of the model (components weighted by ``mask``)."""
        comps = self.components(u)
        mask = (1.0,) * len(comps) if mask is None else mask
        return lambda f: sum(m * c.difference_spectrum(f) for m, c in zip(mask, comps, strict=True))

    def sort_gm(self, u: Float[Array, " p"]) -> Float[Array, " p"]:
        """Reorder the GM components by increasing correlation time (decreasing beta dt)."""
        if len(self.gm) < 2:
            return u
        starts = jnp.asarray(self.gm_log_beta_dt)
        order = jnp.argsort(-u[starts])
        blocks = jnp.stack([u[s : s + 2] for s in self.gm_log_beta_dt])[order]
        for i, s in enumerate(self.gm_log_beta_dt):
            u = u.at[s : s + 2].set(blocks[i])
        return u

    def sort_gm_within(self, u: Float[Array, " p"], mask) -> Float[Array, " p"]:
        """:meth:`sort_gm` among the GM terms of the sub-model ``mask`` (0/1 per component) only: its GM
        blocks are reordered by increasing correlation time over the slots they occupy, and the
        blocks of the GM terms outside the sub-model stay where they are. A sort over all GM slots
        would move a fitted GM into a slot the mask leaves out (and an absent term's start into the
        sub-model), so that ``u`` and ``mask`` no longer describe the fit whose objective was taken.
        With every GM in the sub-model it is :meth:`sort_gm`."""
        if len(self.gm) < 2:
            return u
        starts = jnp.asarray(self.gm_log_beta_dt)
        off = jnp.asarray(mask)[jnp.asarray(self.gm)] <= 0
        index = jnp.arange(len(self.gm), dtype=u.dtype)
        # the sub-model's blocks by decreasing beta dt, then the others in slot order; their slots likewise
        order = jnp.lexsort((jnp.where(off, index, -u[starts]), off))
        slots = jnp.lexsort((index, off))
        blocks = jnp.stack([u[s : s + 2] for s in self.gm_log_beta_dt])
        blocks = blocks.at[slots].set(blocks[order])
        for i, s in enumerate(self.gm_log_beta_dt):
            u = u.at[s : s + 2].set(blocks[i])
        return u


@functools.lru_cache(maxsize=64)
def layout_of(model: str | tuple[str, ...]) -> Layout:
    kinds = parse_model(model) if isinstance(model, str) else tuple(model)
    return Layout(kinds)


ON_CHANGE.append(layout_of.cache_clear)  # a process (un)registered: no stale layout of its kind
