"""The flags of the run-time-against-error benchmark (``python -m validation.bench_pareto`` and
``gmwm bench``), in a module of their own that imports nothing heavy: ``gmwm --help`` builds its
parser from here without importing JAX."""

from __future__ import annotations

import argparse

VARIANTS = ("levels", "robust", "full", "starts1", "starts8", "f32")
"""The one-at-a-time variations of the base setting that ``--variants`` may name."""
DEFAULT_VARIANTS = "levels,robust,full,starts1,f32"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--reps", type=int, default=48, help="Monte Carlo replications per setting (default 48)")
    p.add_argument("--lengths", default="14,16,18", help="log2 of the recording lengths (default 14,16,18)")
    p.add_argument("--base", type=int, default=None, help="log2 N of the one-at-a-time variants (default the middle)")
    p.add_argument(
        "--variants",
        default=DEFAULT_VARIANTS,
        help=f"variations at the base length, comma-separated from {','.join(VARIANTS)}, or 'none' "
        f"(default {DEFAULT_VARIANTS})",
    )
    p.add_argument("--levels-drop", type=int, default=3, help="the 'levels' variant uses J = default - this (3)")
    p.add_argument(
        "--extras", action="store_true", help="also 1 start at the shortest length and full weighting at the longest"
    )
    p.add_argument("--no-allan", action="store_true", help="skip the Allan slope fit baseline")
    p.add_argument("--no-mle", action="store_true", help="skip the Whittle maximum-likelihood (efficient) baseline")
    p.add_argument("--seed", type=int, default=952)
    p.add_argument("--batch", type=int, default=8, help="replications per fit_many batch, at every length (default 8)")
    p.add_argument("--out-md", default="results/pareto.md", metavar="FILE")
    p.add_argument("--out-png", default="results/pareto.png", metavar="PNG", help="the figure, or 'none'")
