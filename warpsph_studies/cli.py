"""The studies' commands on the core's command line: ``warpsph study CASES_DIR ...`` (the paper's baffle
study) and ``warpsph chart accuracy|stability ...`` (charts/). Registered through the
``warpsph.commands`` entry point (pyproject.toml); ``python -m warpsph_studies study|chart ...`` does
the same without an installation (the package on PYTHONPATH).
"""

from __future__ import annotations

import os
import sys

from warpsph import cli
from warpsph.config import CaseError

from .sweeps import SchedulerUnreachable


def register(sub) -> None:
    """Add ``study`` and ``chart`` to the core's sub-parsers, each with its handler."""
    st = sub.add_parser("study", help="run a folder of cases (the paper's baffle study: cases/paper) and write "
                        "its figures and table")
    st.add_argument("cases_dir", metavar="CASES_DIR")
    st.add_argument("--spacing", type=float, nargs="+", default=[0.01], metavar="DX",
                    help="particle spacings [m] to run every case at (default 0.01; two show convergence)")
    st.add_argument("--end", type=float, default=None, metavar="SECONDS", help="simulated end time (default: the cases')")
    st.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    st.add_argument("--jobs", type=int, default=1, help="runs at a time (local Dask worker processes)")
    st.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="submit the runs to a running Dask scheduler (tcp://host:8786) instead of local workers")
    st.add_argument("--runs", default=os.path.join("runs", "study"), help="where the runs go (default runs/study)")
    st.add_argument("--out", default="docs", help="where the figures and table go (default docs)")
    st.add_argument("--window-start", type=float, default=5.0, metavar="PERIODS",
                    help="fluctuation window starts after this many forcing periods (default 5)")
    st.add_argument("--checkpoint-interval", type=float, default=0.0, metavar="SECONDS",
                    help="each run writes a checkpoint this often [s simulated]; a cut run then goes on "
                    "from it when the study is run again (default 0: a cut run starts over)")
    st.add_argument("--report-only", action="store_true", help="no runs: figures and table from RUNS as they are")
    st.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides")
    st.set_defaults(handler=_guarded(_study))
    from .charts.command import add_chart_parser, run_chart

    add_chart_parser(sub, handler=_guarded(run_chart))


def _guarded(handler):
    """A --scheduler nobody answers at, or the studies extra missing, is bad input too: one line,
    exit 2 (the core prints it)."""
    def run(args) -> int:
        try:
            return handler(args)
        except SchedulerUnreachable as err:
            raise CaseError(str(err)) from None
        except ModuleNotFoundError as err:  # the studies extra is not installed: say which, on one line
            if (err.name or "").split(".")[0] not in STUDIES_EXTRA:
                raise
            raise CaseError(f"warpsph {args.command} needs {err.name} (the studies extra): "
                            'python3 -m pip install -e ".[studies]"') from None
    return run


STUDIES_EXTRA = ("distributed", "dask", "matplotlib")  # pyproject.toml's studies extra


def _study(args) -> int:
    from .study import run_study
    from .study_report import PERIOD, write_report

    if args.jobs < 1:
        raise CaseError(f"--jobs = {args.jobs}: must be >= 1")
    if args.checkpoint_interval < 0:
        raise CaseError(f"--checkpoint-interval = {args.checkpoint_interval}: must be >= 0")
    if not os.path.isdir(args.cases_dir):
        raise CaseError(f"{args.cases_dir}: not a folder of case files")
    if not args.report_only:
        if args.device == "cuda":
            cli._device("cuda")
        run_study(args.cases_dir, args.runs, args.spacing, args.end, args.device, args.jobs, args.overrides,
                  log=lambda m: print(m, file=sys.stderr, flush=True), scheduler=args.scheduler,
                  checkpoint_interval=args.checkpoint_interval)
    rep = write_report(args.runs, args.out, window_start=args.window_start * PERIOD)
    print(rep["table"])
    for f in rep["files"]:
        print(f"wrote {f}")
    return 0


def main(argv=None) -> int:
    """``python -m warpsph_studies study|chart ...``: the core's command line with these commands."""
    saved = cli._plugins
    cli._plugins = lambda: [register]
    try:
        return cli.main(argv)
    finally:
        cli._plugins = saved
