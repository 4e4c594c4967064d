"""``lct-opt export-fmu``: the generated controller step as an FMI 2.0 co-simulation FMU."""

from __future__ import annotations

import argparse
import sys

from lct_opt.cli.common import (
    EXIT_OK,
    EXIT_REFUSED,
    add_model_options,
    default_out,
    emit,
    positive_float,
)
from lct_opt.cli.export_mat import add_controller_options, controller_from


def cmd_export_fmu(args: argparse.Namespace) -> int:
    from lct_opt.studies.export_c import ExportError
    from lct_opt.studies.export_fmu import export_fmu
    from lct_opt.studies.interop_files import check_identifier, check_suffix

    out = check_suffix(args.out, ".fmu")
    identifier = check_identifier(args.id)
    model, lg, sc, setup = controller_from(args)
    try:
        res = export_fmu(
            setup, model, sc, args.rate, out, gains_label=lg.label, model_identifier=identifier
        )
    except ExportError as exc:
        print(f"lct-opt: export refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    text = "\n".join(
        [
            f"wrote {out.as_posix()}: FMI 2.0 co-simulation FMU {res.model_identifier} "
            f"({res.controller} at {res.rate_hz:g} Hz, period {res.period!r} s)",
            "  inputs theta_A (rad), omega_A (rad/s), theta_m (rad), ref (rad); output u_c (V), "
            f"depending directly on {' and '.join(res.direct_dependencies)}",
            f"  communication steps: whole numbers of {res.period!r} s; replay of "
            f"{res.replay_steps} periods under documentation/replay/",
        ]
    )
    d = {
        "out": out.as_posix(),
        "model_identifier": res.model_identifier,
        "guid": res.guid,
        "controller": res.controller,
        "rate_hz": res.rate_hz,
        "period": res.period,
        "members": list(res.members),
        "direct_dependencies": list(res.direct_dependencies),
        "replay_steps": res.replay_steps,
        "controller_spectral_radius": res.controller_spectral_radius,
        "loop_spectral_radius": res.loop_spectral_radius,
    }
    emit(d, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export-fmu",
        help="pack the generated controller step into an FMI 2.0 co-simulation FMU (linux64)",
    )
    add_model_options(p)
    add_controller_options(p)
    p.add_argument(
        "--rate",
        type=positive_float,
        required=True,
        metavar="HZ",
        help="controller rate, Hz (must divide the plant rate); communication steps must be "
        "whole numbers of its period",
    )
    p.add_argument(
        "--id",
        default="lct_dobcpc",
        metavar="NAME",
        help="model identifier and binary name: a letter, then up to 62 letters, digits or "
        "underscores (default: lct_dobcpc)",
    )
    p.add_argument(
        "--out",
        default=str(default_out("export-fmu", "lct_dobcpc.fmu")),
        metavar="F.fmu",
        help="the .fmu file to write (default: out/export-fmu/lct_dobcpc.fmu)",
    )
    p.set_defaults(func=cmd_export_fmu)
