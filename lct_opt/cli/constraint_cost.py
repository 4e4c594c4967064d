"""``lct-opt constraint-cost``: the RMS cost and the robustness of constrained gain sets against
unconstrained ones, per scenario (one table)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_OK,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
    positive_int,
    seed_list,
)
from lct_opt.parallel.executors import EXECUTORS


def cmd_constraint_cost(args: argparse.Namespace) -> int:
    from lct_opt.io.progress import note
    from lct_opt.parallel.executors import ExecutorOptions
    from lct_opt.report.constraint_cost import table_markdown, to_dict, write_constraint_cost
    from lct_opt.studies.constraint_cost import run_constraint_cost

    model = load_model_arg(args)
    out = Path(args.out) if args.out else default_out("constraint_cost")
    study = run_constraint_cost(
        args.constrained,
        args.unconstrained,
        model,
        robust_spec=args.spec,
        n_samples=args.samples,
        seeds=args.seeds,
        executor=ExecutorOptions(kind=args.executor, workers=args.workers),
        progress=lambda n: note(f"constraint-cost: {n}"),
    )
    files = write_constraint_cost(study, out)
    text = table_markdown(study) + "\n\nwrote:\n" + "\n".join(f"  {f}" for f in files)
    emit({**to_dict(study), "files": [str(f) for f in files]}, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "constraint-cost",
        help="RMS cost and Monte Carlo robustness of constrained against unconstrained gain sets",
    )
    add_model_options(p)
    p.add_argument(
        "--constrained", required=True, metavar="DIR", help="gain sets of the constrained tuning"
    )
    p.add_argument(
        "--unconstrained", required=True, metavar="DIR", help="gain sets to compare against"
    )
    p.add_argument("--spec", default=None, help="robustness spec (default tuning/robust.toml)")
    p.add_argument(
        "--samples", type=positive_int, default=None, help="plants (default: the spec's)"
    )
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=seed_list("100-107"),
        metavar="SEEDS",
        help="held-out wind seeds of the nominal RMS (default 100-107)",
    )
    p.add_argument(
        "--executor", default="serial", choices=EXECUTORS, help="where Monte Carlo batches run"
    )
    p.add_argument("--workers", type=int, default=0, help="worker processes (0: one per core)")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default out/constraint_cost)"
    )
    p.set_defaults(func=cmd_constraint_cost)
