"""``lct-opt export-mat``: the controller's blocks, gains and units as a MATLAB file."""

from __future__ import annotations

import argparse
import sys

from lct_opt.cli.common import (
    EXIT_OK,
    EXIT_REFUSED,
    add_model_options,
    default_out,
    emit,
    load_model_arg,
    positive_float,
)
from lct_opt.controllers.catalog import CONTROLLER_NAMES


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """``--gains``, ``--controller``, ``--hinf``, ``--scenario`` and ``--force``, as in
    ``export-c``."""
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
        help="its plant step fixes the possible rates (default: the set's, or v15-a6)",
    )
    p.add_argument("--force", action="store_true", help="load a gain set tuned on another model")


def controller_from(args: argparse.Namespace):
    """The model, the loaded gains, the scenario and the controller set-up the options name.

    Raises
    ------
    LctOptError
        When ``--rate`` is not a rate the scenario's plant step allows.
    """
    from lct_opt.io.errors import LctOptError
    from lct_opt.loop.structure import Sampling
    from lct_opt.model.scenario import load_scenario
    from lct_opt.tuning.sources import load_gain_ref

    model = load_model_arg(args)
    lg = load_gain_ref(args.gains, model, force=args.force)
    controller = args.controller or lg.controller or "hinf+lqrdob"
    sc = load_scenario(args.scenario or (lg.scenarios[0] if lg.scenarios else "v15-a6"))
    try:
        Sampling.at_rate(args.rate, sc.dt)
    except ValueError as exc:
        raise LctOptError(f"--rate: {exc}") from exc
    setup = lg.setup(controller, args.hinf, None, model)
    return model, lg, sc, setup


def cmd_export_mat(args: argparse.Namespace) -> int:
    from lct_opt.studies.export_c import ExportError
    from lct_opt.studies.export_mat import export_mat
    from lct_opt.studies.interop_files import check_suffix

    out = check_suffix(args.out, ".mat")
    model, lg, sc, setup = controller_from(args)
    rate = args.rate if args.rate is not None else 1.0 / (sc.dt * setup.structure.sampling.every)
    try:
        res = export_mat(setup, model, sc, rate, out, gains_label=lg.label)
    except ExportError as exc:
        print(f"lct-opt: export refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    blocks = ", ".join(b.name for b in res.blocks)
    text = (
        f"wrote {out.as_posix()} ({res.controller} at {res.rate_hz:g} Hz, Ts {res.Ts:g} s): "
        f"blocks {blocks}; controller spectral radius {res.controller_spectral_radius:.9f}"
    )
    d = {
        "out": out.as_posix(),
        "controller": res.controller,
        "rate_hz": res.rate_hz,
        "Ts": res.Ts,
        "blocks": [b.name for b in res.blocks],
        "controller_spectral_radius": res.controller_spectral_radius,
    }
    emit(d, args.json, text)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export-mat",
        help="write the controller's discrete blocks, gains and units to a MATLAB .mat file",
    )
    add_model_options(p)
    add_controller_options(p)
    p.add_argument(
        "--rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="controller rate, Hz (must divide the plant rate; default: the set's, else the "
        "plant rate)",
    )
    p.add_argument(
        "--out",
        default=str(default_out("export-mat", "lct_dobcpc.mat")),
        metavar="F.mat",
        help="the .mat file to write (default: out/export-mat/lct_dobcpc.mat)",
    )
    p.set_defaults(func=cmd_export_mat)
