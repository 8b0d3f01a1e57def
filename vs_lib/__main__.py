"""Command line: ``python -m vs_lib check``, ``python -m vs_lib reproduce`` and ``python -m vs_lib exercises``."""

from __future__ import annotations

import argparse
import sys


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {v}")
    return v


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vs_lib", description="vs-workbook command line")
    sub = parser.add_subparsers(dest="command", required=True)
    chk = sub.add_parser("check", help="evaluate the generated model at the paper's nominal state and report")
    chk.add_argument("--no-regenerate", action="store_true",
                     help="skip the comparison of vs_lib/model/_generated.py with a fresh SymPy generation")
    rep = sub.add_parser("reproduce", help="run the paper's comparative study and write results and figures",
                         description="Fly every method of the paper's comparison in every case over several "
                                     "seeds; write results.json, results.csv, results.md (tables and computed "
                                     "verdicts on the paper's claims) and figures/ to --out.")
    rep.add_argument("--quick", action="store_true",
                     help="1 seed and the first 3 segments (--segments) of the simulation track, every method and case")
    rep.add_argument("--segments", type=_positive_int, default=3,
                     help="with --quick: segments of the simulation track to fly, 1-8 (default 3)")
    rep.add_argument("--extended", action="store_true",
                     help="beside the paper's rows: the noise on chi too (robustness), and the other ESKF tunings")
    rep.add_argument("--tuning", choices=("authors", "as-printed", "step-scaled"), default="authors",
                     help="the ESKF tuning of the paper's rows (default: the numbers of the authors' code)")
    rep.add_argument("--seeds", type=_positive_int, default=None,
                     help="seeds per method and case (default 5, or 1 with --quick)")
    rep.add_argument("--jobs", type=_positive_int, default=None, help="worker processes (default: every core)")
    rep.add_argument("--out", default="results", help="output directory (default: results/)")
    rep.add_argument("--weights", choices=("paper", "aggressive", "conservative"), default="paper",
                     help="Table III weights as the paper applied them per method (default), or one setting "
                          "for every MPC method")
    rep.add_argument("--noise-for-all", action="store_true",
                     help="add the sigma^2 = 0.001 measurement noise to IBVS and IBVS-MPC too")
    rep.add_argument("--dask", metavar="ADDRESS", default=None,
                     help="run on the Dask scheduler at ADDRESS (e.g. tcp://host:8786) instead of local processes")
    exs = sub.add_parser("exercises", help="instructor check: every exercise's reference solution through its checker",
                         description="Run each exercise's reference solution through its checker (the answers "
                                     "VS_INSTRUCTOR=1 puts into the notebooks) and list the exercises.")
    exs.add_argument("keys", nargs="*", help="exercises to check (default: all)")
    exs.add_argument("--list", action="store_true", help="only list the exercises and their statements")
    ns = parser.parse_args(argv)
    if ns.command == "exercises":
        # lazy: each subcommand imports only what it runs, so `python -m vs_lib --help` answers at once
        from vs_lib.teaching import exercises
        if ns.list:
            for k, e in exercises.REGISTRY.items():
                print(f"{k:20s} {e.notebook:30s} {e.topic}: {e.statement}")
            return 0
        try:
            results = exercises.instructor_check(ns.keys or None)
        except ValueError as exc:
            print(exc, file=sys.stderr)
            return 2
        for fb in results:
            print(fb)
        n_ok = sum(fb.passed for fb in results)
        print(f"{n_ok}/{len(results)} reference solutions pass their checks")
        return 0 if n_ok == len(results) else 1
    if ns.command == "check":
        # lazy: each subcommand imports only what it runs, so `python -m vs_lib --help` answers at once
        from vs_lib.derivation.model_report import report
        text, ok = report(regenerate=not ns.no_regenerate)
        print(text, end="")
        return 0 if ok else 1
    if ns.command == "reproduce":
        # lazy: each subcommand imports only what it runs, so `python -m vs_lib --help` answers at once
        from vs_lib.study import StudyConfig, reproduce
        try:
            config = StudyConfig(quick=ns.quick, seeds=ns.seeds, weights=ns.weights, noise_for_all=ns.noise_for_all,
                                 quick_segments=ns.segments, tuning=ns.tuning, extended=ns.extended)
        except ValueError as exc:
            print(f"vs_lib reproduce: {exc}", file=sys.stderr)
            return 2
        print(f"vs_lib reproduce: {config.describe()}", flush=True)
        client = None
        if ns.dask:
            # lazy: Dask is an optional extra (vs-workbook[cluster]), needed only with --dask
            from distributed import Client
            client = Client(ns.dask)
        try:
            res = reproduce(ns.out, config, jobs=ns.jobs, client=client)
        finally:
            if client is not None:
                client.close()
        n_fail = sum(not r["success"] for r in res.records)
        print(f"{len(res.records)} runs ({n_fail} failed) in {res.wall_time_s:.0f} s; wrote {len(res.files)} files "
              f"to {ns.out}/")
        for c in res.claims:
            print(f"  claim ({c.key}): {c.verdict}")
        return 0
    return 2  # pragma: no cover


if __name__ == "__main__":
    sys.exit(main())
