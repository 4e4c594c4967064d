"""``lct-opt compare``: the paper's four controllers on its nine winds, table and verdicts."""

from __future__ import annotations

import argparse
from pathlib import Path

from lct_opt.cli.common import (
    EXIT_OK,
    add_model_options,
    add_sampling,
    default_out,
    emit,
    load_model_arg,
    positive_int,
    sampling_from,
)


def cmd_compare(args: argparse.Namespace) -> int:
    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.progress import note, progress_bar
    from lct_opt.io.runfile import write_run_file
    from lct_opt.report.compare import (
        claims_text,
        error_trace_figures,
        step_response_figure,
        table_markdown,
        write_comparison,
    )
    from lct_opt.studies.claims import hinf_context, judge_claims
    from lct_opt.studies.compare import run_comparison, tuned_gains

    model = load_model_arg(args)
    base = load_gains(args.gains)
    gains, used = tuned_gains(args.tuned, model, base) if args.tuned else (base, [])
    seeds = list(range(args.seeds))
    with progress_bar(total=36, desc="compare", unit="cell") as bar:
        cmp = run_comparison(
            model,
            gains,
            seeds,
            hinf=args.hinf,
            progress=lambda done, total: bar.update(1),
            sampling=sampling_from(args, 1e-3),
        )
    if used:
        cmp.provenance["tuned_gain_sets"] = used
    claims = judge_claims(cmp, hinf_context(model, args.hinf))
    out = Path(args.out) if args.out else default_out("compare")
    files = write_comparison(cmp, claims, out)
    if not args.no_figures:
        note(f"drawing the error traces and step responses under {out}")
        files += error_trace_figures(model, gains, out, hinf=args.hinf)
        files.append(step_response_figure(model, base, out, hinf=args.hinf))
    files.append(write_run_file(out, "compare", {"grid": cmp.wall_s}))
    text = "\n".join(
        [
            table_markdown(cmp),
            claims_text(claims),
            "",
            f"{len(seeds)} seed(s), 9 x 4 grid in {cmp.wall_s:.1f} s; wrote:",
        ]
        + [f"  {f}" for f in files]
    )
    emit({**cmp.to_dict(), "files": [str(f) for f in files]}, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="the paper's 4-controller x 9-wind comparison")
    add_model_options(p)
    p.add_argument(
        "--seeds",
        type=positive_int,
        default=8,
        metavar="K",
        help="seeds per cell, 0..K-1 (default 8)",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/compare)")
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="gain set for every cell, TOML (default: the shipped default_gains)",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument("--no-figures", action="store_true", help="tables and verdicts only")
    p.add_argument(
        "--tuned",
        nargs="+",
        default=None,
        metavar="DIR",
        help="use the tuned JSON gain sets in these folders, case by case",
    )
    add_sampling(p)
    p.set_defaults(func=cmd_compare)
