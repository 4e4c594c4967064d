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

from lct_opt.cli.common import (
    add_cluster_options,
    default_out,
    executor_options,
    nonneg_int,
)
from lct_opt.parallel.executors import EXECUTORS

DEFAULT_OUT_ROOT = default_out("sweeps")
"""``--out`` defaults to ``out/sweeps/<spec name>`` under the working directory."""


def _run(spec, out: Path, options):
    """Run the sweep with a progress bar; None when interrupted (finished cells are cached)."""
    from lct_opt.io.progress import progress_bar
    from lct_opt.studies.sweep.results import SweepProgress
    from lct_opt.studies.sweep.run import run_sweep

    total = spec.n_grid_cells + spec.n_param_cells
    with progress_bar(total, f"sweep {spec.name}", "cell") as bar:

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
            return run_sweep(spec, out, options, progress)
        except KeyboardInterrupt:
            print(
                f"lct-opt: interrupted; finished cells are cached under {out / 'cache'}; run the "
                "same command again to continue",
                file=sys.stderr,
            )
            return None


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep spec, then write its report; 130 when interrupted (cells stay cached)."""
    from lct_opt.io.outlock import locked_output
    from lct_opt.io.progress import note
    from lct_opt.report.sweep.page import write_report
    from lct_opt.studies.sweep.run import SweepOptions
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
        executor_options(args, kind, args.workers, tune_allocator=not args.keep_allocator),
        **({"batch_runs": args.batch_runs} if args.batch_runs else {}),
    )
    as_json = getattr(args, "json", False)
    with locked_output(out, wait=args.wait):
        res = _run(spec, out, options)
        if res is None:
            return 130
        note(f"writing the report under {out}")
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
    if as_json:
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
    """Re-render a sweep's report from its saved results.json, or with ``--all`` write the
    results folder's index page."""
    from lct_opt.report.sweep.page import write_report

    if args.all:
        return _cmd_index(args)
    if args.dir is None:
        print(
            "lct-opt: error: report needs a sweep folder, or --all for the index page",
            file=sys.stderr,
        )
        return 2
    files = write_report(args.dir, args.pareto)
    if getattr(args, "json", False):
        print(json.dumps({"report": str(files.html), "headline": list(files.headline)}))
    else:
        print("\n".join([*files.headline, "", f"report: {files.html}"]))
    return 0


def _cmd_index(args: argparse.Namespace) -> int:
    """``lct-opt report --all``: the index page of a results folder."""
    from lct_opt.report.index import write_index

    root = Path(args.dir) if args.dir else Path(args.out or "results")
    if not root.is_dir():
        print(f"lct-opt: error: no results folder {root}", file=sys.stderr)
        return 2
    files = write_index(root, args.out or root)
    if getattr(args, "json", False):
        print(json.dumps({"index": str(files.html), "headline": list(files.headline)}))
    else:
        print("\n".join([*files.headline, "", f"index: {files.html}"]))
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
    add_cluster_options(p)
    p.add_argument(
        "--wait",
        action="store_true",
        help="wait for another run writing into the same --out instead of refusing",
    )
    p.add_argument(
        "--workers", type=nonneg_int, default=0, help="worker processes (0: one per core)"
    )
    p.add_argument(
        "--batch-runs",
        type=nonneg_int,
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

    p = subparsers.add_parser(
        "report",
        help="re-render a sweep's report from its results.json; with --all, write the "
        "results folder's index page",
    )
    p.add_argument(
        "dir",
        nargs="?",
        default=None,
        help="the sweep's output folder (with --all: the results folder, default --out)",
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="write index.html: every saved result (compare, gains, sweeps, analysis, "
        "robust, embedded) summarised and linked, with no simulation",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="with --all: folder of index.html (default: the results folder, else ./results)",
    )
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
