"""``lct-opt model``: the plant's modes, slew limit and DC relations beside the paper's figures."""

from __future__ import annotations

import argparse

from lct_opt.cli.common import EXIT_OK, add_model_options, emit, load_model_arg


def cmd_model(args: argparse.Namespace) -> int:
    from lct_opt.model.summary import model_report
    from lct_opt.report.model import format_model_report

    rep = model_report(load_model_arg(args))
    emit(rep, args.json, format_model_report(rep))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("model", help="modes, slew limit and DC relations of the plant")
    add_model_options(p)
    p.set_defaults(func=cmd_model)
