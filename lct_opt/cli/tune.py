"""``lct-opt tune``: tune the DOB-CPC gains per wind scenario, or one set for all winds."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
)


def _jobs(args: argparse.Namespace):
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.tuning.run import TuneJob

    if args.robust:
        return [TuneJob("robust", [load_scenario(n) for n in list_scenarios()], robust=True)]
    if args.all:
        return [TuneJob(n, [load_scenario(n)]) for n in list_scenarios()]
    sc = load_scenario(args.scenario)
    return [TuneJob(sc.name, [sc])]


def _text(summary, files: list[Path]) -> str:
    from lct_opt.report.tuning import summary_markdown

    return "\n".join(
        [summary_markdown(summary), "", f"wall time {summary.wall_s:.1f} s; wrote:"]
        + [f"  {f}" for f in files]
    )


def cmd_tune(args: argparse.Namespace) -> int:
    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.outlock import locked_output
    from lct_opt.report.tuning import write_summary
    from lct_opt.tuning.run import run_tune_jobs
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model_arg(args)
    spec = load_tuning_spec(args.spec)
    base = load_gains(args.gains)
    out = Path(args.out) if args.out else default_out("gains")
    jobs = _jobs(args)
    with locked_output(out, wait=args.wait):
        try:
            summary = run_tune_jobs(
                jobs,
                spec,
                model,
                base,
                out,
                hinf=args.hinf,
                resume=args.resume,
                show_progress=True,
            )
        except KeyboardInterrupt:
            print(
                "lct-opt: interrupted; the optimiser state is checkpointed under "
                f"{out / '.checkpoints'}; continue with the same command and --resume",
                file=sys.stderr,
            )
            return EXIT_INTERRUPTED
        files = list(summary.files)
        if len(summary.rows) > 1:
            files += write_summary(summary, out)
    doc = {
        "rows": [
            {**r.__dict__, "change_pct": r.change_pct, "meets_3": r.meets} for r in summary.rows
        ],
        "files": [str(f) for f in files],
        "wall_s": summary.wall_s,
    }
    emit(doc, args.json, _text(summary, files))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="tune the DOB-CPC gains against RMS pointing error")
    add_model_options(p)
    p.add_argument(
        "--scenario",
        default="v15-a6",
        metavar="S",
        help="the scenario to tune for (name or file; default v15-a6)",
    )
    p.add_argument("--all", action="store_true", help="tune each of the nine scenarios")
    p.add_argument(
        "--robust",
        action="store_true",
        help="one gain set for all nine winds (min-max over scenarios)",
    )
    p.add_argument(
        "--spec",
        default=None,
        metavar="F",
        help="tuning spec, a file or a shipped name (default dob_cpc; also "
        "dob_cpc_p for P+LQR-DOB)",
    )
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="starting gain set, TOML (default: the shipped default_gains)",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder for the gain sets (default out/gains)",
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument(
        "--wait",
        action="store_true",
        help="wait for another run writing into the same --out instead of refusing",
    )
    p.set_defaults(func=cmd_tune)
