"""The ``--chain SPEC`` / ``--scales JMIN:JMAX`` options of ``gmwm fit`` and ``gmwm select``: one
argument block and one check, so that both subcommands spell and refuse them alike."""

from __future__ import annotations

import argparse

VERBS = {"fit": ("fit through", "fit"), "select": ("rank every candidate through", "rank on")}
"""Per subcommand: how its help text says what the chain and the scale range do."""


def add_chain_arguments(p, command: str) -> None:
    """Add ``--chain`` and ``--scales`` to the parser ``p`` of ``command`` (a key of :data:`VERBS`)."""
    through, on = VERBS[command]
    p.add_argument(
        "--chain",
        default=None,
        metavar="SPEC",
        help=f"{through} the signal chain of the --column channel, from an IMU spec file, a "
        "library grade or a dataset's truth.json (its filter and decimation; see sim/chain.py)",
    )
    p.add_argument(
        "--scales",
        default=None,
        metavar="JMIN:JMAX",
        help=f"{on} the levels JMIN..JMAX only (e.g. 3:18: drop the scales an output filter shapes)",
    )


def checked_chain(args: argparse.Namespace, bootstrap: str | None, instead: str, n_files: int = 1):
    """The ``ChainOperator`` of ``--chain`` (None without one), everything checked before a file is
    read: ``--scales``' syntax, the spec and its channel. ``bootstrap`` is the option that asked for a
    bootstrap (e.g. ``"--ci bootstrap"``), refused with either option (its replications are simulated
    without the chain; ``instead`` names the alternative); so are several files (the joint fit of
    replicates has no chain)."""
    if args.chain is None and args.scales is None:
        return None
    from estimator.chain import as_operator, check_scales_syntax, load_chain

    if n_files > 1:
        raise ValueError(
            f"--chain and --scales are not available with several files ({n_files} replicates): the joint fit "
            "uses every scale of each run, without a chain"
        )
    if bootstrap is not None:
        raise ValueError(f"{bootstrap} is not available with --chain or --scales (use {instead})")
    if args.scales is not None:
        check_scales_syntax(args.scales)  # the syntax now; the range once the file's length is known
    if args.chain is None:
        return None
    return as_operator(load_chain(args.chain, args.column), args.freq)
