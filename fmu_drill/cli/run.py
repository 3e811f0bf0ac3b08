"""``fmu-drill run`` / ``fmu-drill report``: the main job (:mod:`fmu_drill.studies.pipeline`).

Every part of the project, end to end, into one folder: the stages' figures, ``summary.json``,
``summary.md`` and the report ``index.html`` (the paper's claims against this run, the speed
figures, every figure). A stage that fails is reported in the summary with its error, the
others still run, and the exit status is 1. The output folder is checked (created, writable)
before any stage runs.
"""

from __future__ import annotations

from ..studies.pipeline import STAGES
from .common import OutDir

STAGE_NAMES = tuple(STAGES)


def register(sub) -> None:
    p = sub.add_parser("run", help="the main job: simulate, analyze, build and co-simulate "
                       "the FMUs; write figures and a summary",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=OutDir(), default="results",
                   help="output folder, existing or new in an existing folder (default: results)")
    p.add_argument("--only", nargs="*", choices=STAGE_NAMES, help="run only these stages")
    p.set_defaults(func=run_main)
    r = sub.add_parser("report", help="the main job, for its report: every stage, then "
                       "index.html with the paper's claims against this run and every figure",
                       description="Run every stage of the main job and write index.html "
                       "(self-contained apart from the PNG figures beside it), summary.json "
                       "and summary.md into --out.")
    r.add_argument("--out", type=OutDir(), default="results",
                   help="output folder, existing or new in an existing folder (default: results)")
    r.set_defaults(func=run_main, only=None)


def run_main(args) -> int:
    from ..studies.pipeline import check_output_folder, run_job, write_job

    check_output_folder(args.out)  # before any work: one line, exit 2
    job = run_job(args.out, args.only)
    report = write_job(job)
    for name in job.failed():
        print(f"fmu-drill run: stage {name} failed: {job.records[name].error}")
    print(f"wrote {report}, {report.parent / 'summary.json'}, {report.parent / 'summary.md'} "
          f"and {len(job.figures)} figures")
    return 1 if job.failed() else 0
