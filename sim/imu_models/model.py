"""A model: the sum of independent noise processes, named by a string such as ``WN+QN+GM+GM+RW+DR``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, PRNGKeyArray

from ._base import NoiseProcess
from .registry import PROCESSES


def parse_model(spec: str) -> tuple[str, ...]:
    """Split a model string into process names, e.g. ``"WN+GM+GM+RW"``.

    Terms are case-insensitive and separated by ``+``; ``k*GM`` (or ``kGM``) repeats a term.
    The terms are the kinds of the registry (:data:`PROCESSES`); a kind that is not
    ``repeatable`` (WN, RW, DR, QN: two of them would be unidentifiable) may appear at most
    once, GM any number of times. The result is in canonical order (WN, QN, GM..., RW, DR), so
    the same set of terms always gives the same model whatever the order of the string.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"model must be a non-empty string such as 'WN+GM+RW', got {spec!r}")
    valid = ", ".join(PROCESSES)
    kinds: list[str] = []
    for raw in spec.split("+"):
        term = raw.strip().upper().replace(" ", "")
        count = 1
        if "*" in term:
            n, _, term = term.partition("*")
            count = int(n) if n.isdigit() else -1
        elif term[:1].isdigit():
            digits = len(term) - len(term.lstrip("0123456789"))
            count, term = int(term[:digits]), term[digits:]
        if term not in PROCESSES or count < 1:
            raise ValueError(f"unknown model term {raw.strip()!r} in {spec!r}; valid terms: {valid}")
        kinds.extend([term] * count)
    repeat = "/".join(k for k, c in PROCESSES.items() if c.repeatable) or "none"
    for kind, cls in PROCESSES.items():
        if not cls.repeatable and kinds.count(kind) > 1:
            raise ValueError(
                f"model {spec!r} has {kinds.count(kind)} {kind} terms; {kind} may appear at most once "
                f"(only {repeat} may repeat)"
            )
    order = list(PROCESSES)
    return tuple(sorted(kinds, key=order.index))


class NoiseModel(eqx.Module):
    """The sum of independent processes; its wavelet variance is the sum of theirs."""

    components: tuple[NoiseProcess, ...]

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(c.kind for c in self.components)

    @property
    def spec(self) -> str:
        return "+".join(self.kinds)

    @classmethod
    def from_continuous(cls, spec: str, kf: Sequence[Mapping[str, ArrayLike]], freq: ArrayLike) -> NoiseModel:
        """Build a model from its Kalman-filter table: one mapping per term of ``spec``, in the
        string's order, e.g. ``("WN+GM", [{"sqrt_q": 1e-3}, {"sqrt_q": 1e-5, "tau": 100.0}], 100.0)``.
        """
        terms = [t.strip().upper() for t in spec.split("+")]
        parse_model(spec)  # validates the terms, with a clear message
        if any(not t.isalpha() for t in terms):
            raise ValueError(f"give one KF entry per term: write {spec!r} with each term spelled out")
        if len(kf) != len(terms):
            raise ValueError(f"model {spec!r} has {len(terms)} terms but {len(kf)} KF entries were given")
        comps = []
        for term, params in zip(terms, kf, strict=True):
            proc = PROCESSES[term]
            expected = set(proc.kf_units)
            if set(params) != expected:
                raise ValueError(f"{term} takes the KF parameters {sorted(expected)}, got {sorted(params)}")
            comps.append(proc.from_continuous(**params, freq=freq))
        order = list(PROCESSES)
        comps.sort(key=lambda c: order.index(c.kind))
        return cls(tuple(comps))

    def to_continuous(self, freq: ArrayLike) -> list[dict[str, Array]]:
        return [c.to_continuous(freq) for c in self.components]

    def difference_spectrum(self, f: ArrayLike) -> Array:
        """The sum of the components' difference spectra."""
        return sum(c.difference_spectrum(f) for c in self.components)

    def theoretical_wv(self, tau: ArrayLike) -> Array:
        """``nu2(tau) = sum_i nu2_i(tau)``."""
        return sum(c.theoretical_wv(tau) for c in self.components)

    def simulate(self, key: PRNGKeyArray, n: int) -> Array:
        """The sum of independent simulations of the components (one subkey each)."""
        keys = jax.random.split(key, len(self.components))
        return sum(c.simulate(k, n) for c, k in zip(self.components, keys, strict=True))

    def simulate_components(self, key: PRNGKeyArray, n: int) -> Array:
        """Each component's path separately, shape ``(n_components, n)``; their sum is ``simulate``."""
        keys = jax.random.split(key, len(self.components))
        return jnp.stack([c.simulate(k, n) for c, k in zip(self.components, keys, strict=True)])
