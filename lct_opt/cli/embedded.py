"""``lct-opt embedded``: RMS against controller rate and encoder resolution for gain sets."""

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
)


def cmd_embedded(args: argparse.Namespace) -> int:
    from lct_opt.io import progress
    from lct_opt.io.progress import Stages
    from lct_opt.report.embedded import write_embedded
    from lct_opt.studies.embedded import embedded_grid

    model = load_model_arg(args)
    with Stages("embedded", {}, "cell") as bars:
        cells = embedded_grid(
            [Path(g) for g in args.gains],
            model,
            args.seeds,
            progress=lambda name, done, total: bars.report(name, done, total=total),
        )
    out = Path(args.out) if args.out else default_out("embedded")
    progress.note(f"writing the tables and the figure under {out}")
    files = write_embedded(cells, out, model)
    text = Path(files[0]).read_text() + "\nwrote:\n" + "\n".join(f"  {f}" for f in files)
    emit({"cells": [c.__dict__ for c in cells], "files": [str(f) for f in files]}, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("embedded", help="RMS against controller rate and encoder resolution")
    add_model_options(p)
    p.add_argument(
        "--gains",
        nargs="+",
        required=True,
        metavar="F",
        help="tuned JSON gain sets (each on its own scenario)",
    )
    p.add_argument(
        "--seeds",
        type=positive_int,
        default=4,
        metavar="K",
        help="the first K held-out seeds of each gain set per cell (default 4)",
    )
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default out/embedded)"
    )
    p.set_defaults(func=cmd_embedded)
