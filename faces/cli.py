"""The ``gmwm`` command. Heavy modules (jax, mujoco, matplotlib) are imported inside the
subcommands that need them, so that ``gmwm --help`` answers at once."""

from __future__ import annotations

import argparse
import sys


def _cmd_run(args: argparse.Namespace) -> int:
    from faces.report import run_default

    return run_default(n=args.n, seed=args.seed)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gmwm",
        description="IMU noise modelling testbed: noise processes, wavelet variance and GMWM estimation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="the main job on the embedded default IMU (gmwm simulate --imu default)")
    run.add_argument("--n", type=int, default=2**20, help="samples to simulate per channel (default 2^20)")
    run.add_argument("--seed", type=int, default=0)
    run.set_defaults(func=_cmd_run)

    from faces import fit_cmd, sim_cmd, validate_cmd, wv_cmd

    wv_cmd.add_parser(sub)
    fit_cmd.add_parser(sub)
    from faces import select_cmd

    select_cmd.add_parser(sub)
    sim_cmd.add_parsers(sub)
    validate_cmd.add_parser(sub)
    from app import add_parser as add_app_parser  # gmwm app: the web app (Shiny imported only when it runs)

    add_app_parser(sub)
    from faces import bench_cmd

    bench_cmd.add_parser(sub)
    from faces import plan_cmd

    plan_cmd.add_parser(sub)
    return parser


FAST_EXIT = ("fit", "wv", "select")
"""One-shot subcommands whose process ends by ``os._exit`` once its output is flushed (see :func:`main`)."""


def main(argv: list[str] | None = None) -> int:
    """``gmwm ARGS``: the exit code. Called as the program (``argv`` None: ``gmwm`` or ``python -m
    faces.cli``), a one-shot ``fit``/``wv``/``select`` ends its process by ``os._exit`` after
    flushing stdout and stderr. Why: the ordinary exit tears down the XLA client and finalises
    jax's module graph, about 0.45 s of CPU, a quarter of a warm ``gmwm fit`` at 1e6 samples
    (validation/bench_cli.py). Nothing is lost: every file the command writes is written and
    closed atomically before it returns (``sim.files``), JAX's compilation cache and the program
    store write when they compile, and the bars are closed. Called with ``argv`` (tests, other
    Python code), ``main`` returns as usual."""
    from faces.errors import run_guarded

    as_program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    command = []

    def work() -> int:
        from faces.checks import precheck

        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 0
        command.append(args.command)
        precheck(args, argv)  # every check that needs no JAX work, before the work
        return int(args.func(args) or 0)

    # one boundary: expected failures are one line and exit 2, Ctrl-C 130, SIGTERM 143 (faces/errors.py)
    code = run_guarded(work)
    if as_program and command and command[0] in FAST_EXIT:
        import os

        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe (``| head``): nothing more can be said there
                pass
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
