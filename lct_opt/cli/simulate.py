"""``lct-opt simulate``: closed-loop runs of one controller on one or all wind scenarios."""

from __future__ import annotations

import argparse

from lct_opt.cli.common import (
    EXIT_DIVERGED,
    EXIT_OK,
    add_model_options,
    add_sampling,
    emit,
    load_model_arg,
    nonneg_int,
    positive_int,
    sampling_from,
)
from lct_opt.controllers.catalog import CONTROLLER_NAMES


def _seeds(args: argparse.Namespace, lg) -> tuple[list[int], str]:
    """The run seeds and what they are: a tuned set's held-out seeds unless --seed is given."""
    if args.seed is None and lg.file is not None:
        return list(lg.file.heldout_seeds), "held-out seeds of the gain set"
    first = 0 if args.seed is None else args.seed
    seeds = list(range(first, first + args.runs))
    if lg.file is not None and set(seeds) & set(lg.file.train_seeds):
        return seeds, "includes training seeds of the gain set: not a held-out figure"
    return seeds, "chosen seeds"


def _line(name: str, controller: str, summ: dict, n_runs: int) -> str:
    from lct_opt.model.paper import REQUIREMENT_ARCSEC

    if summ["diverged"]:
        return (
            f"{name:8s} {controller:12s} DIVERGED at t = {summ['t_diverged']:.3f} s: "
            f"{summ['diverge_reason']}"
        )
    verdict = "meets" if summ["rms_arcsec"] < REQUIREMENT_ARCSEC else "misses"
    return (
        f'{name:8s} {controller:12s} RMS {summ["rms_arcsec"]:8.4f}"  '
        f'mean {summ["mean_arcsec"]:+8.4f}"  max|e| {summ["max_abs_arcsec"]:8.4f}"  '
        f'({verdict} {REQUIREMENT_ARCSEC:g}")  [{summ["wall_s"] * 1e3:.1f} ms for {n_runs} run(s)]'
    )


def cmd_simulate(args: argparse.Namespace) -> int:
    from lct_opt.loop.runs import simulate, simulate_reference
    from lct_opt.loop.simulator import SimOptions
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.report.figures import plot_error_trace
    from lct_opt.tuning.sources import load_gain_ref

    model = load_model_arg(args)
    lg = load_gain_ref(args.gains, model, force=args.force)
    controller = args.controller or lg.controller or "p"
    scen = args.scenario or (lg.scenarios[0] if len(lg.scenarios) == 1 else "v15-a6")
    names = list_scenarios() if scen == "all" else [scen]
    seeds, seed_kind = _seeds(args, lg)
    sampling = sampling_from(args, load_scenario(names[0]).dt, default=lg.sampling)
    setup = lg.setup(controller, args.hinf, sampling, model)
    out, lines, code = [], [f"seeds {seeds} ({seed_kind})"], EXIT_OK
    for name in names:
        sc = load_scenario(name)
        run = simulate_reference if args.reference else simulate
        opts = SimOptions(keep_traces=bool(args.plot))  # the traces only for the figure
        res = run(setup, sc, model, seeds, args.wind_file, opts)
        summ = res.summary()
        summ["seed_kind"] = seed_kind
        if lg.file is not None and args.seed is None and sc.name in lg.file.heldout.per_scenario:
            got = tuple(s.rms_arcsec for s in res.scores)
            summ["recorded_rms_arcsec"] = list(lg.file.recorded(sc.name, "heldout"))
            summ["reproduces_recorded"] = got == lg.file.recorded(sc.name, "heldout")
        out.append(summ)
        code = EXIT_DIVERGED if summ["diverged"] else code
        lines.append(_line(sc.name, controller, summ, len(seeds)))
        if "reproduces_recorded" in summ:
            lines.append(
                f"  recorded held-out RMS reproduced bit for bit: {summ['reproduces_recorded']}"
            )
        if args.plot:
            path = args.plot if len(names) == 1 else args.plot.replace(".png", f"-{sc.name}.png")
            plot_error_trace(
                {controller: res}, path, title=f"{controller} on {sc.name} (seed {seeds[0]})"
            )
            lines.append(f"  plot: {path}")
    emit(out[0] if len(out) == 1 else out, args.json, "\n".join(lines))
    return code


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a controller on a wind scenario")
    add_model_options(p)
    p.add_argument(
        "--scenario",
        default=None,
        metavar="S",
        help="scenario name, file, or 'all' (default v15-a6, or the tuned set's scenario)",
    )
    p.add_argument(
        "--controller",
        default=None,
        choices=CONTROLLER_NAMES,
        help="default p, or the tuned set's controller",
    )
    p.add_argument("--force", action="store_true", help="load a gain set tuned on another model")
    p.add_argument(
        "--seed",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="first run seed (default 0; with a tuned JSON gain set, its held-out seeds)",
    )
    p.add_argument(
        "--runs",
        type=positive_int,
        default=1,
        metavar="K",
        help="number of seeds from --seed (default 1)",
    )
    p.add_argument(
        "--gains",
        default=None,
        metavar="F",
        help="gain set: a tuned JSON set, a TOML set or a shipped name (default: the shipped "
        "default_gains)",
    )
    p.add_argument(
        "--hinf",
        default=None,
        metavar="F",
        help="H-inf controller file (default: the one designed for the model)",
    )
    p.add_argument(
        "--wind-file",
        default=None,
        metavar="F",
        help="CSV record replayed instead of a realisation: t_s with torque (N m, applied as "
        "written, as `lct-opt wind` writes it) and/or v_mps (m/s; a speed-only record goes "
        "through the model's admittance and torque law)",
    )
    p.add_argument("--plot", default=None, metavar="F.png", help="write the error trace here")
    p.add_argument(
        "--reference",
        action="store_true",
        help="run the reference implementation (wind by NumPy and SciPy, one compiled call "
        "per run, scores in NumPy): the same numbers, slower; its wall time covers the "
        "compiled calls only",
    )
    add_sampling(p)
    p.set_defaults(func=cmd_simulate)
