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


def main(argv: list[str] | None = None) -> int:
    from faces.errors import run_guarded

    argv = sys.argv[1:] if argv is None else list(argv)

    def work() -> int:
        from faces.checks import precheck

        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 0
        precheck(args, argv)  # every check that needs no JAX work, before the work
        return int(args.func(args) or 0)

    # one boundary: expected failures are one line and exit 2, Ctrl-C 130, SIGTERM 143 (faces/errors.py)
    return run_guarded(work)


if __name__ == "__main__":
    sys.exit(main())
