"""``lct-opt export-c``: dependency-free C99 of one step of the DOB-CPC controller."""

from __future__ import annotations

import argparse
import sys

from lct_opt.cli.common import (
    EXIT_OK,
    EXIT_REFUSED,
    add_model_options,
    delay_periods,
    emit,
    load_model_arg,
    nonneg_int,
    positive_float,
)
from lct_opt.controllers.catalog import CONTROLLER_NAMES


def _check(res, d: dict, lines: list[str]) -> None:
    import numpy as np

    from lct_opt.studies.export_c import ExportError, build_and_replay, relative_error

    try:
        u_c = build_and_replay(res.out)
        u_py = np.loadtxt(res.out / "expected_u.csv")
        err = relative_error(u_c, u_py)
        d["replay_max_relative_error"] = err
        lines.append(
            f"  compiled with gcc -std=c99 -Wall -Werror; replay of {len(u_py)} "
            f"steps: max relative error {err:.3g} against the Python controller"
        )
    except ExportError as exc:
        d["replay_not_checked"] = str(exc)
        lines.append(f"  not checked: {exc}")


def cmd_export_c(args: argparse.Namespace) -> int:
    from lct_opt.cli.common import sampling_from
    from lct_opt.model.scenario import load_scenario
    from lct_opt.studies.export_c import ExportError, export_c
    from lct_opt.tuning.sources import load_gain_ref

    model = load_model_arg(args)
    lg = load_gain_ref(args.gains, model, force=args.force)
    controller = args.controller or lg.controller or "hinf+lqrdob"
    sc = load_scenario(args.scenario or (lg.scenarios[0] if lg.scenarios else "v15-a6"))
    setup = lg.setup(controller, args.hinf, sampling_from(args, sc.dt, lg.sampling), model)
    try:
        res = export_c(setup, model, sc, args.rate, args.out, gains_label=lg.label)
    except ExportError as exc:
        print(f"lct-opt: export refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    lines = [
        f"wrote {len(res.files)} files to {res.out} ({controller} at {res.rate_hz:g} Hz)",
        f"  state struct {res.state_bytes} bytes ({res.n_state} doubles); "
        f"work arrays {res.work_bytes} bytes of stack per step",
        f"  spectral radius: controller {res.controller_spectral_radius:.9f}, "
        f"closed loop {res.loop_spectral_radius:.9f}",
    ]
    d = {
        "out": str(res.out),
        "files": [str(f) for f in res.files],
        "n_state": res.n_state,
        "state_bytes": res.state_bytes,
        "work_bytes": res.work_bytes,
        "rate_hz": res.rate_hz,
        "controller_spectral_radius": res.controller_spectral_radius,
        "loop_spectral_radius": res.loop_spectral_radius,
    }
    if not args.no_check:
        _check(res, d, lines)
    emit(d, args.json, "\n".join(lines))
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export-c", help="generate C99 for one step of the DOB-CPC controller")
    add_model_options(p)
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="gain set: a tuned JSON set or TOML (default: the shipped default_gains)",
    )
    p.add_argument(
        "--controller",
        default=None,
        choices=CONTROLLER_NAMES,
        help="default: the tuned set's, else hinf+lqrdob",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the set's, or the model's)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="S",
        help="plant step and reference come from it (default: the set's, or v15-a6)",
    )
    p.add_argument(
        "--rate",
        type=positive_float,
        required=True,
        metavar="HZ",
        help="controller rate, Hz (must divide the plant rate)",
    )
    p.add_argument("--delay", type=delay_periods, default=0, help=argparse.SUPPRESS)
    p.add_argument(
        "--bits-A",
        type=nonneg_int,
        default=0,
        metavar="B",
        help="antenna encoder bits (replay only)",
    )
    p.add_argument(
        "--bits-m", type=nonneg_int, default=0, metavar="B", help="motor encoder bits (replay only)"
    )
    p.add_argument(
        "--diff-velocity",
        action="store_true",
        help="difference the encoder angle for the antenna rate inside the step",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="load a gain set tuned on another model")
    p.add_argument("--no-check", action="store_true", help="skip the gcc build and replay")
    p.set_defaults(func=cmd_export_c)
