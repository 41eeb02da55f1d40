"""``gmwm validate``: run a Monte Carlo recovery study and write its results."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("validate", help="Monte Carlo recovery study: bias, RMSE and identifiability per frequency")
    p.add_argument(
        "study",
        nargs="?",
        default=None,
        help="a .toml/.yaml study file or a shipped study (quick, gyro-mems, gyro-mems-3h, accel-mems, replicates)",
    )
    p.add_argument("--quick", action="store_true", help="run the small shipped study (under a minute)")
    p.add_argument("--out", default="results/studies", metavar="DIR", help="results folder (default results/studies)")
    p.add_argument("--no-resume", action="store_true", help="redo frequencies finished by an earlier run")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--shard", action="store_true", help="shard the replications over every device JAX sees")
    p.add_argument(
        "--batch-samples",
        type=int,
        default=None,
        metavar="N",
        help="samples per vmapped batch, replications x length (default 2^23 = 8388608; a GPU takes more); "
        "the results do not depend on it (to the solver's tolerance)",
    )
    p.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="multi-process run through jax.distributed (implies --shard)",
    )
    p.add_argument("--num-processes", type=int, default=1)
    p.add_argument("--process-id", type=int, default=0)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.coordinator is not None:
        # Before anything else touches JAX: initialize must precede any backend start (module
        # imports of the estimator build constants on the device).
        from validation.distributed import initialize

        initialize(args.coordinator, args.num_processes, args.process_id)
    from faces.fit_cmd import enable_compile_cache
    from validation.report import write_report
    from validation.study import BATCH_ELEMENTS, load_study, run_study

    if args.quick == (args.study is not None):
        raise ValueError("give a study (file or shipped name) or --quick, not both or neither")
    if args.study is not None:  # kind = "replicates": the joint fit's recovery and agreement study
        from validation.replicates_config import load_replicates_study, run_replicates_study

        rep = load_replicates_study(args.study)
        if rep is not None:
            enable_compile_cache()
            print(f"{rep.name}: results in {run_replicates_study(rep, Path(args.out))}")
            return 0
    study = load_study("quick" if args.quick else args.study)
    batch_elements = BATCH_ELEMENTS if args.batch_samples is None else args.batch_samples
    if batch_elements < 1:
        raise ValueError(f"--batch-samples {args.batch_samples}: expected a positive number of samples")
    mesh = None
    if args.shard or args.coordinator is not None:
        from validation.distributed import replication_mesh

        mesh = replication_mesh()
    enable_compile_cache()
    out = Path(args.out)
    res = run_study(
        study, out, progress=args.process_id == 0, resume=not args.no_resume, mesh=mesh, batch_elements=batch_elements
    )
    if args.process_id != 0:
        return 0 if res.passed else 1
    folder = write_report(res, out, figures=not args.no_figures)
    for fr, sums in zip(res.freqs, res.summaries().values(), strict=True):
        cells = []
        for s in sums:
            tag = ("ok" if s.passed else "BIAS") if s.identifiable else "n/i"
            cells.append(f"{s.label}.{s.name} {s.rmse:.1%} {tag}")
        print(f"{fr.freq:>7g} Hz  N={fr.n:<9,} " + "  ".join(cells))
    print(
        f"{study.name}: {'PASS' if res.passed else 'FAIL'} (relative RMSE per parameter; n/i = not identifiable "
        f"at this rate and length); results in {folder}"
    )
    return 0 if res.passed else 1
