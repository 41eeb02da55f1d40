"""``gmwm bench``: run time against error over a grid of GMWM settings and the Allan slope fit
(``validation.bench_pareto``, which says what is timed and how); writes the Pareto table and plot.
The flags live in ``validation.pareto_flags`` (no JAX imported by ``gmwm --help``), shared with
``python -m validation.bench_pareto``."""

from __future__ import annotations

import argparse
import shlex
import sys

from validation.pareto_flags import add_arguments


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="time per fit against relative RMSE: GMWM settings and the Allan slope fit")
    add_arguments(p)
    p.add_argument("--no-cache", action="store_true", help="do not use JAX's persistent compilation cache")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from faces.fit_cmd import enable_compile_cache
    from validation.bench_pareto import run as run_bench

    cache = "no persistent compilation cache"
    if not args.no_cache:
        enable_compile_cache()
        cache = "JAX's persistent compilation cache on, so a first call may be a cache load"
    argv = sys.argv[1:] if sys.argv[1:2] == ["bench"] else ["bench"]
    run_bench(args, command="gmwm " + " ".join(shlex.quote(a) for a in argv), cache=cache)
    return 0
