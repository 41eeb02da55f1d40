"""The real ADIS16405 recording: ``gmwm select`` per channel with the default criterion (``hq``), and
chain-aware on the gyros (issue 17, item 6; the section "The real ADIS16405 recording" of
``results/selection.md``).

    python -m validation.adis16405_select [--data PATH] [--channels gyro_x,...] [--chain-grade adis16405-run1]
        [--json-dir DIR] [--out FILE.md]

Per channel, two selections through :func:`estimator.selection.select` (what ``gmwm select`` runs):

* ``plain``: the default candidates (every subset of {WN, QN, RW, DR, up to 3 GM}, 63 models, fitted
  as sub-models of the 7-component union), the default criterion;
* ``chain`` (gyros only, where the chain-aware grade of ``results/adis16405.md`` was fitted): the
  candidates of :data:`validation.study_adis16405.SELECT_CANDIDATES` with every candidate's WV and
  weighting taken through the grade's signal chain (``gmwm select --chain adis16405-run1``).

Each selection's JSON object (``Selection.to_dict()``, the one of ``gmwm select --json``, plus its wall
time) is written to ``DIR/CHANNEL_MODE.json`` as soon as it is done; an existing file is read instead
of recomputed, so a cut run resumes. The WIC's (``asymptotic``) and ``bic``'s choices are recomputed
from the same fits (each candidate's objective and optimism are in the JSON object) with
:func:`estimator.criteria.choose`, the rules of ``select`` included.

Where the data folder is absent the script says so and exits 0 (the data are read, never copied).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from estimator.criteria import DEFAULT_CRITERION, choose
from estimator.report import p_value_text, selection_kf_table

FREQ = 100.0
CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
UNITS = {"gyro": "deg/s", "accel": "g"}
COMPARED = ("asymptotic", DEFAULT_CRITERION, "bic")


def data_path() -> Path:
    from validation.study_adis16405 import DATA

    return DATA


def run_one(x, mode: str, channel: str, grade: str) -> dict:
    """One selection's JSON object (``gmwm select --json``) with its wall time [s]."""
    import jax.numpy as jnp

    from estimator.selection import select

    t = time.perf_counter()
    if mode == "plain":
        sel = select(jnp.asarray(x), FREQ)
    else:
        from estimator.chain import ChainOperator
        from sim.imu_spec import load_spec
        from validation.study_adis16405 import SELECT_CANDIDATES

        op = ChainOperator.from_chain(load_spec(grade).channel(channel).chain, FREQ)
        sel = select(jnp.asarray(x), FREQ, list(SELECT_CANDIDATES), chain=op)
    d = sel.to_dict()
    d["seconds"] = time.perf_counter() - t
    d["mode"] = mode
    d["chain_grade"] = grade if mode == "chain" else None
    return d


def choices(d: dict) -> dict[str, str]:
    """Per criterion of :data:`COMPARED`, the model it picks on the fits of ``d`` (a select JSON object)."""
    r = d["ranking"]
    args = (
        [e["n_params"] for e in r],
        [e["objective"] if e["objective"] is not None else float("inf") for e in r],
        [e["optimism"] if e["optimism"] is not None else float("inf") for e in r],
        [bool(e.get("white_in_disguise")) for e in r],
    )
    rw = [bool(e.get("rw_in_disguise")) for e in r]
    names = [e["model"] for e in r]
    return {c: names[choose(c, *args, n=d["n"], names=names, rw_disguised=rw)] for c in COMPARED}


def section(results: dict[str, dict[str, dict]], grade: str) -> list[str]:
    """The markdown section: a summary table, then per channel and mode the best three and the chosen KF table."""
    lines = [
        "| channel | mode | candidates | chosen (`hq`) | its GOF p | WIC's choice on the same fits | `bic`'s | degenerate "
        "| wall time [s] |",
        "|---|---|---:|---|---:|---|---|---|---:|",
    ]
    detail = []
    for ch, modes in results.items():
        unit = UNITS[ch[: ch.index("_")]]
        for mode, d in modes.items():
            best = d["ranking"][0]
            pick = choices(d)
            assert pick[d["criterion"]] == d["best"], (ch, mode, pick, d["best"])
            what = "default" if mode == "plain" else f"chain `{grade}`"
            lines.append(
                f"| {ch} | {what} | {len(d['ranking'])} | **{d['best']}** | {p_value_text(best['p_value'])} | "
                f"{pick['asymptotic']} | {pick['bic']} | {'yes' if best['degenerate'] else 'no'} | {d['seconds']:.0f} |"
            )
            head, rows = selection_kf_table(best, unit)
            top = "; ".join(
                f"{e['model']} ({d['criterion']} {e['wic']:.2f}, objective {e['objective']:.2f}, "
                f"p {p_value_text(e['p_value'])})"
                for e in d["ranking"][:3]
            )
            detail += [
                "",
                f"### {ch}, {what}: chosen {d['best']}",
                "",
                f"Best three: {top}.",
                "",
                "| " + " | ".join(head) + " |",
                "|" + "---|" * len(head),
                *("| " + " | ".join(r) + " |" for r in rows),
            ]
    return lines + detail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=None, help="run 1's csv.gz (default ../shared/data/adis16405/adis16405_run1.csv.gz)")
    ap.add_argument("--channels", default=",".join(CHANNELS))
    ap.add_argument("--chain-grade", default="adis16405-run1", help="the chain-aware grade of the gyros ('' for none)")
    ap.add_argument("--modes", default="plain,chain", help="which selections: plain (default candidates), chain")
    ap.add_argument("--json-dir", default="/tmp/adis16405_select", help="per-selection JSON objects (resumable)")
    ap.add_argument("--out", default=None, help="write the markdown section here")
    ap.add_argument("--report-only", action="store_true", help="only the selections already in --json-dir")
    args = ap.parse_args(argv)
    path = Path(args.data) if args.data else data_path()
    chans = [c for c in args.channels.split(",") if c]
    bad = [c for c in chans if c not in CHANNELS]
    if bad:
        ap.error(f"unknown channel(s) {bad}; expected some of {CHANNELS}")
    if not set(args.modes.split(",")) <= {"plain", "chain"}:
        ap.error(f"--modes must be a comma-separated subset of plain,chain, got {args.modes!r}")
    if not path.exists() and not args.report_only:
        print(f"adis16405_select: skipped, {path} is absent (the real data are not part of the repository)")
        return 0
    if os.environ.get("GMWM_CACHE_DIR"):
        import jax

        jax.config.update("jax_compilation_cache_dir", os.environ["GMWM_CACHE_DIR"])
    from validation.study_adis16405 import read_run

    os.makedirs(args.json_dir, exist_ok=True)
    run = None
    results: dict[str, dict[str, dict]] = {}
    for ch in chans:
        modes = [m for m in args.modes.split(",") if m == "plain" or (ch.startswith("gyro") and args.chain_grade)]
        for mode in modes:
            out = Path(args.json_dir) / f"{ch}_{mode}.json"
            if out.exists():
                d = json.loads(out.read_text())
            elif args.report_only:
                continue
            else:
                run = run or read_run(path)
                d = run_one(run[ch], mode, ch, args.chain_grade)
                tmp = out.with_suffix(".tmp")
                tmp.write_text(json.dumps(d))
                os.replace(tmp, out)
                print(f"{ch} {mode}: {d['best']} ({d['seconds']:.0f} s)", flush=True)
            results.setdefault(ch, {})[mode] = d
    text = "\n".join(section(results, args.chain_grade)) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
