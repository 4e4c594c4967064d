"""The ``sweep`` and ``report`` subcommands: thin handlers over lct_opt.studies.sweep, no numerics.

Wire them into the main parser with :func:`register`::

    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lct_opt.cli.common import default_out
from lct_opt.parallel.executors import EXECUTORS

DEFAULT_OUT_ROOT = default_out("sweeps")
"""``--out`` defaults to ``out/sweeps/<spec name>`` under the working directory."""


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep spec, then write its report; 130 when interrupted (cells stay cached)."""
    from lct_opt.io.progress import progress_bar
    from lct_opt.parallel.executors import ExecutorOptions
    from lct_opt.report.sweep.page import write_report
    from lct_opt.studies.sweep.results import SweepProgress
    from lct_opt.studies.sweep.run import SweepOptions, run_sweep
    from lct_opt.studies.sweep.spec import load_sweep_spec

    spec = load_sweep_spec(args.spec)
    out = Path(args.out) if args.out else DEFAULT_OUT_ROOT / spec.name
    kind = args.executor or ("dask" if args.cluster else "local")
    if args.cluster and kind != "dask":
        print("lct-opt: error: --cluster needs --executor dask", file=sys.stderr)
        return 2
    if args.workers < 0 or args.batch_runs < 0:
        print("lct-opt: error: --workers and --batch-runs must be >= 0", file=sys.stderr)
        return 2
    options = SweepOptions(
        ExecutorOptions(
            kind=kind,
            workers=args.workers,
            cluster=args.cluster,
            tune_allocator=not args.keep_allocator,
        ),
        **({"batch_runs": args.batch_runs} if args.batch_runs else {}),
    )
    total = spec.n_grid_cells + spec.n_param_cells
    quiet = getattr(args, "json", False)
    with progress_bar(total, f"sweep {spec.name}", "cell", disable=quiet) as bar:

        def progress(p: SweepProgress) -> None:
            bar.n = p.cells_done
            eta = "" if p.eta_s is None else f", ETA {p.eta_s:.0f} s"
            bar.set_postfix_str(
                f"{p.cells_cached} cached, {p.cells_computed} computed, "
                f"task {p.batches_done}/{p.batches_total}{eta}",
                refresh=False,
            )
            bar.refresh()

        try:
            res = run_sweep(spec, out, options, progress)
        except KeyboardInterrupt:
            print(
                f"lct-opt: interrupted; finished cells are cached under {out / 'cache'}; run the "
                "same command again to continue",
                file=sys.stderr,
            )
            return 130
    files = write_report(out, args.pareto)
    s = res.stats
    summary = {
        "results": str(res.results_file),
        "report": str(files.html),
        "cells_total": s.cells_total,
        "cells_cached": s.cells_cached,
        "cells_computed": s.cells_computed,
        "runs_computed": s.runs_computed,
        "wall_s": s.wall_s,
        "executor": s.executor,
        "workers": s.workers,
        "headline": list(files.headline),
    }
    if quiet:
        print(json.dumps(summary, indent=2))
    else:
        lines = list(files.headline) + [
            "",
            f"{s.cells_total} cells ({s.cells_cached} cached, {s.cells_computed} computed, "
            f"{s.runs_computed} runs) in {s.wall_s:.1f} s on {s.executor} ({s.workers} "
            f"worker(s), {s.batches} tasks)",
            f"results: {res.results_file}",
            f"report:  {files.html}",
        ]
        print("\n".join(lines))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """Re-render a sweep's report from its saved results.json."""
    from lct_opt.report.sweep.page import write_report

    files = write_report(args.dir, args.pareto)
    if getattr(args, "json", False):
        print(json.dumps({"report": str(files.html), "headline": list(files.headline)}))
    else:
        print("\n".join([*files.headline, "", f"report: {files.html}"]))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``sweep`` and ``report`` to the ``lct-opt`` subcommands."""
    p = subparsers.add_parser(
        "sweep", help="run a wind / gain sweep spec (cached, batched) and write its report"
    )
    p.add_argument("spec", help="sweep spec (TOML), or a shipped name such as 'envelope'")
    p.add_argument("--out", default=None, help="output folder (default out/sweeps/<spec name>)")
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=None,
        help="serial, local process pool (default) or dask (default with --cluster)",
    )
    p.add_argument(
        "--cluster",
        default=None,
        help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster on "
        "127.0.0.1)",
    )
    p.add_argument("--workers", type=int, default=0, help="worker processes (0: one per core)")
    p.add_argument(
        "--batch-runs",
        type=int,
        default=0,
        help="closed-loop runs per task (default lct_opt.studies.sweep.batch.BATCH_RUNS)",
    )
    p.add_argument(
        "--keep-allocator",
        action="store_true",
        help="leave the workers' malloc settings as their environment set them (slower under "
        "Dask, whose nanny sets MALLOC_TRIM_THRESHOLD_; see lct_opt.parallel.allocator)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _pareto_option(p)
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser("report", help="re-render a sweep's report from its results.json")
    p.add_argument("dir", help="the sweep's output folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _pareto_option(p)
    p.set_defaults(func=cmd_report)


def _pareto_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--pareto",
        default=None,
        metavar="DIR",
        help="show the Pareto fronts of `lct-opt tune --pareto --out DIR` (its pareto.json) "
        "in the report",
    )
