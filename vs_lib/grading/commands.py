"""The ``assign`` and ``grade`` subcommands of ``python -m vs_lib``: arguments in, files and a summary out."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from vs_lib.grading import gradebook, release
from vs_lib.teaching.instructor import InstructorMaterialMissing


def run_assign(ns) -> int:
    """``python -m vs_lib assign OUT [--notebooks ...]``; 0 on success, 2 on bad input or missing material."""
    try:
        manifest = release.assign(ns.out, ns.notebooks)
    except (ValueError, InstructorMaterialMissing, OSError) as exc:
        print(f"vs_lib assign: {exc}", file=sys.stderr)
        return 2
    n_ex = sum(len(v) for v in manifest["notebooks"].values())
    pts = sum(e["points"] for v in manifest["notebooks"].values() for e in v.values())
    print(f"wrote {ns.out}/student/ ({len(manifest['notebooks'])} notebooks to hand out) and {ns.out}/autograder/ "
          f"({n_ex} exercises, {pts:g} points, hidden tests in autograder/tests/)")
    return 0


def run_grade(ns) -> int:
    """``python -m vs_lib grade SUBMISSIONS --csv FILE``; 0 when every notebook was graded, 2 on bad input."""
    limits = {"time_limit": ns.time_limit if ns.time_limit is not None else gradebook.DEFAULT_TIME_LIMIT,
              "cell_time_limit": (ns.cell_time_limit if ns.cell_time_limit is not None
                                  else gradebook.DEFAULT_CELL_TIME_LIMIT)}
    try:
        with tempfile.TemporaryDirectory(prefix="vs-autograder-") as tmp:
            autograder = ns.autograder
            if autograder is None:
                release.assign(tmp)
                autograder = Path(tmp) / "autograder"
            rows = gradebook.grade_class(ns.submissions, autograder, jobs=ns.jobs, **limits)
        gradebook.write_csv(rows, ns.csv)
    except (ValueError, InstructorMaterialMissing, OSError) as exc:
        print(f"vs_lib grade: {exc}", file=sys.stderr)
        return 2
    for row in rows:
        note = f"  ({len(row.reasons)} notes)" if row.reasons else ""
        print(f"{row.student:24s} {row.total:g}/{row.possible:g}{note}")
    print(f"wrote {ns.csv} ({len(rows)} students)")
    return 0
