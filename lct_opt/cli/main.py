"""The ``lct-opt`` command line: one small function per subcommand, no numerics inside."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

from lct_opt.controllers.catalog import CONTROLLER_NAMES
from lct_opt.io.errors import LctOptError
from lct_opt.model.paper import REQUIREMENT_ARCSEC

Handler = Callable[[argparse.Namespace], int]


def _emit(obj: dict | list, as_json: bool, text: str) -> None:
    print(json.dumps(obj, indent=2, default=float) if as_json else text)


def cmd_model(args: argparse.Namespace) -> int:
    from lct_opt.model.params import load_model
    from lct_opt.model.summary import model_report
    from lct_opt.report.model import format_model_report

    rep = model_report(load_model(args.model))
    _emit(rep, args.json, format_model_report(rep))
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from lct_opt.controllers.gains import load_gains
    from lct_opt.loop.runs import simulate
    from lct_opt.loop.setup import setup_controller
    from lct_opt.model.params import load_model
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.report.figures import plot_error_trace
    from lct_opt.tuning.gainfile import load_gainset

    model = load_model(args.model)
    controller, hinf, seeds = args.controller, args.hinf, None
    recorded, gs_sampling = None, None
    if args.gains and args.gains.endswith(".json"):
        gs = load_gainset(args.gains, model, force=args.force)
        gains, controller, hinf = gs.gains, args.controller or gs.controller, gs.hinf
        gs_sampling = gs.sampling
        if args.scenario is None and len(gs.doc["scenarios"]) == 1:
            args.scenario = gs.doc["scenarios"][0]
        if args.seed is None:
            seeds = gs.train_seeds()
            recorded = gs.doc["objective"]["train"]["per_scenario"]
    else:
        gains = load_gains(args.gains)
    controller = controller or "p"
    scen = args.scenario or "v15-a6"
    dt0 = load_scenario("v15-a6" if scen == "all" else scen).dt
    sampling = _sampling(args, dt0, default=gs_sampling)
    setup = setup_controller(controller, gains, hinf, sampling)
    names = list_scenarios() if scen == "all" else [scen]
    if seeds is None:
        first = 0 if args.seed is None else args.seed
        seeds = list(range(first, first + args.runs))
    out, lines, code = [], [], 0
    for name in names:
        sc = load_scenario(name)
        res = simulate(setup, sc, model, seeds, args.wind_file)
        summ = res.summary()
        if recorded is not None and sc.name in recorded:
            got = [s.rms_arcsec for s in res.scores]
            summ["recorded_rms_arcsec"] = recorded[sc.name]
            summ["reproduces_recorded"] = got == recorded[sc.name]
        out.append(summ)
        if summ["diverged"]:
            code = 3
            lines.append(
                f"{sc.name:8s} {controller:12s} DIVERGED at t = "
                f"{summ['t_diverged']:.3f} s: {summ['diverge_reason']}"
            )
        else:
            verdict = "meets" if summ["rms_arcsec"] < REQUIREMENT_ARCSEC else "misses"
            lines.append(
                f'{sc.name:8s} {controller:12s} RMS {summ["rms_arcsec"]:8.4f}"  '
                f'mean {summ["mean_arcsec"]:+8.4f}"  max|e| {summ["max_abs_arcsec"]:8.4f}"  '
                f'({verdict} 3")  [{res.wall_s * 1e3:.1f} ms for {len(seeds)} run(s)]'
            )
        if "reproduces_recorded" in summ:
            lines.append(
                f"  recorded objective reproduced bit for bit: {summ['reproduces_recorded']}"
            )
        if args.plot:
            path = args.plot if len(names) == 1 else args.plot.replace(".png", f"-{sc.name}.png")
            plot_error_trace(
                {controller: res}, path, title=f"{controller} on {sc.name} (seed {seeds[0]})"
            )
            lines.append(f"  plot: {path}")
    _emit(out[0] if len(out) == 1 else out, args.json, "\n".join(lines))
    return code


def cmd_tune(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lct_opt.controllers.gains import load_gains
    from lct_opt.model.params import load_model
    from lct_opt.model.scenario import list_scenarios, load_scenario
    from lct_opt.tuning.run import TuneJob, run_tune_jobs
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model(args.model)
    spec = load_tuning_spec(args.spec)
    base = load_gains(args.gains)
    if args.robust:
        jobs = [TuneJob("robust", [load_scenario(n) for n in list_scenarios()], robust=True)]
    elif args.all:
        jobs = [TuneJob(n, [load_scenario(n)]) for n in list_scenarios()]
    else:
        sc = load_scenario(args.scenario)
        jobs = [TuneJob(sc.name, [sc])]
    try:
        summary = run_tune_jobs(
            jobs,
            spec,
            model,
            base,
            Path(args.out),
            hinf=args.hinf,
            resume=args.resume,
            show_progress=not args.json,
        )
    except KeyboardInterrupt:
        print(
            "lct-opt: interrupted; the optimiser state is checkpointed under "
            f"{args.out}/.checkpoints; continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    _emit(summary["json"], args.json, summary["text"])
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lct_opt.controllers.gains import load_gains
    from lct_opt.io.progress import progress_bar
    from lct_opt.model.params import load_model
    from lct_opt.report.compare import (
        claims_text,
        error_trace_figures,
        step_response_figure,
        table_markdown,
        write_comparison,
    )
    from lct_opt.studies.claims import hinf_context, judge_claims
    from lct_opt.studies.compare import run_comparison, tuned_gains

    model = load_model(args.model)
    base = load_gains(args.gains)
    gains, used = tuned_gains(args.tuned, model, base) if args.tuned else (base, [])
    seeds = list(range(args.seeds))
    with progress_bar(total=36, desc="compare", unit="cell", disable=args.json) as bar:
        cmp = run_comparison(
            model,
            gains,
            seeds,
            hinf=args.hinf,
            progress=lambda done, total: bar.update(1),
            sampling=_sampling(args, 1e-3),
        )
    if used:
        cmp.provenance["tuned_gain_sets"] = used
    claims = judge_claims(cmp, hinf_context(model, args.hinf))
    out = Path(args.out)
    files = write_comparison(cmp, claims, out)
    if not args.no_figures:
        files += error_trace_figures(model, gains, out, hinf=args.hinf)
        files.append(step_response_figure(model, base, out, hinf=args.hinf))
    text = "\n".join(
        [
            table_markdown(cmp),
            claims_text(claims),
            "",
            f"{len(seeds)} seed(s), 9 x 4 grid in {cmp.wall_s:.1f} s; wrote:",
        ]
        + [f"  {f}" for f in files]
    )
    _emit({**cmp.to_dict(), "files": [str(f) for f in files]}, args.json, text)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from lct_opt.controllers.gains import load_gains
    from lct_opt.model.params import load_model
    from lct_opt.tuning.calibrate import calibrate, write_calibration
    from lct_opt.tuning.spec import load_tuning_spec

    model = load_model(args.model, calibration=False)
    spec = load_tuning_spec(args.spec) if args.tune else None
    res = calibrate(
        model,
        args.controller,
        load_gains(args.gains),
        list(range(args.seeds)),
        hinf=args.hinf,
        tune_spec=spec,
        rounds=args.rounds,
    )
    path = None
    if not args.dry_run:
        path = (
            write_calibration(res, model, args.out) if args.out else write_calibration(res, model)
        )
    d = {k: getattr(res, k) for k in res.__dataclass_fields__}
    d["written"] = None if path is None else str(path)
    lines = [
        f"calibrated k_T = {res.k_T:.5g} N m s^2/m^2 (physical {res.k_T_physical:.5g})",
        f"calibrated L_u = {res.L_u:.5g} m (physical {res.L_u_physical:.5g})",
    ]
    for n, tgt in res.targets.items():
        lines.append(f"  {n}: {res.achieved[n]:.4f} arcsec (paper {tgt:.4f})")
    lines.append(
        f"max relative residual {res.residual:.2e}; converged: {res.converged}; {res.wall_s:.1f} s"
    )
    if spec is not None:
        lines.append(f"DOB-CPC gains tuned inside the fit ({args.rounds} rounds, spec {spec.path})")
    if not res.converged:
        lines.append(
            "the paper's two values are NOT both reproduced: the overlay holds the "
            "least-squares compromise (see max relative residual)"
        )
    lines.append(f"wrote {path}" if path else "dry run: nothing written")
    _emit(d, args.json, "\n".join(lines))
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    import dataclasses
    from pathlib import Path

    from lct_opt.synth import SynthesisOptions, plot_weights, reduce, synthesize
    from lct_opt.synth.weights import load_weights

    opts = SynthesisOptions()
    if args.time_limit is not None:
        opts = dataclasses.replace(
            opts,
            riccati=dataclasses.replace(opts.riccati, time_limit_s=args.time_limit),
            lmi=dataclasses.replace(opts.lmi, time_limit_s=args.time_limit),
        )
    if args.backoff is not None:
        opts = dataclasses.replace(
            opts, riccati=dataclasses.replace(opts.riccati, backoff=args.backoff)
        )
    weights = load_weights(args.weights)
    res = synthesize(args.method, weights, opts)
    lines = []
    red = None
    if args.reduce:
        red = reduce(res, args.reduce)
        lines.append(
            f"reduced to order {red.order}: closed-loop norm {red.hinf_norm:.6g} "
            f"(full {red.hinf_norm_full:.6g}, loss {red.norm_loss:.3g}), "
            f"stable {red.stable}"
        )
    out = Path(args.out or f"results/hinf_{args.method}.json")
    res.save(out)
    if args.plot_weights:
        plot_weights(weights, args.plot_weights)
        lines.append(f"weights plot: {args.plot_weights}")
    d = res.to_dict()
    summary = {
        "gamma": res.gamma,
        "gamma_opt": res.gamma_opt,
        "hinf_norm": res.hinf_norm,
        "stable": res.stable,
        "stable_true_plant": res.stable_true_plant,
        "gain_margin": d["gain_margin"],
        "phase_margin_deg": d["phase_margin_deg"],
        "crossover_rad_s": d["crossover_rad_s"],
        "order": res.order,
        "solve_s": res.solve_time_s,
        "method": res.method,
        "out": str(out),
        "conditioning": d["conditioning"],
        "notes": list(res.notes),
    }
    if red is not None:
        summary["reduced"] = {
            "order": red.order,
            "hinf_norm": red.hinf_norm,
            "norm_loss": red.norm_loss,
            "stable": red.stable,
        }
    text = "\n".join(
        [
            f"H-inf ({res.method}): gamma {res.gamma:.6g} (optimal {res.gamma_opt:.6g}), "
            f"closed-loop norm {res.hinf_norm:.6g} (independent check), order {res.order}",
            f"  stable: design loop {res.stable}, unshifted plant {res.stable_true_plant}",
            f"  gain margin {d['gain_margin']}, phase margin {d['phase_margin_deg']} deg, "
            f"crossover {d['crossover_rad_s']} rad/s",
            f"  solve time {res.solve_time_s:.3f} s; saved {out}",
            *[f"  note: {n}" for n in res.notes],
            *lines,
        ]
    )
    _emit(summary, args.json, text)
    return 0 if res.stable_true_plant else 4


def cmd_export_c(args: argparse.Namespace) -> int:
    import numpy as np

    from lct_opt.controllers.gains import load_gains
    from lct_opt.loop.setup import setup_controller
    from lct_opt.model.params import load_model
    from lct_opt.model.scenario import load_scenario
    from lct_opt.studies.export_c import ExportError, build_and_replay, export_c, relative_error
    from lct_opt.tuning.gainfile import load_gainset

    model = load_model(args.model)
    if args.gains and args.gains.endswith(".json"):
        gs = load_gainset(args.gains, model, force=args.force)
        gains, controller, hinf, smp = (
            gs.gains,
            args.controller or gs.controller,
            gs.hinf,
            (gs.sampling),
        )
        scen = args.scenario or (gs.doc["scenarios"][0] if gs.doc["scenarios"] else "v15-a6")
    else:
        gains, controller, hinf, smp = (
            load_gains(args.gains),
            args.controller or ("hinf+lqrdob"),
            args.hinf,
            None,
        )
        scen = args.scenario or "v15-a6"
    sc = load_scenario(scen)
    smp = _sampling(args, sc.dt, default=smp)
    setup = setup_controller(controller, gains, hinf, smp)
    try:
        res = export_c(setup, model, sc, args.rate, args.out, gains_label=args.gains or "default")
    except ExportError as exc:
        print(f"lct-opt: export refused: {exc}", file=sys.stderr)
        return 6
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
    _emit(d, args.json, "\n".join(lines))
    return 0


def cmd_embedded(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lct_opt.model.params import load_model
    from lct_opt.report.embedded import write_embedded
    from lct_opt.studies.embedded import embedded_grid

    model = load_model(args.model)
    seeds = list(range(args.seeds))
    cells = embedded_grid([Path(g) for g in args.gains], model, seeds)
    files = write_embedded(cells, args.out, seeds, model)
    text = Path(files[0]).read_text() + "\nwrote:\n" + "\n".join(f"  {f}" for f in files)
    _emit({"cells": [c.__dict__ for c in cells], "files": [str(f) for f in files]}, args.json, text)
    return 0


def _add_sampling(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("sampled-data controller (default: ideal, at the plant step)")
    g.add_argument("--rate", type=float, default=None, help="controller rate, Hz")
    g.add_argument("--delay", type=int, default=0, help="measurement delay, controller periods")
    g.add_argument("--bits-A", type=int, default=0, help="antenna encoder bits per revolution")
    g.add_argument("--bits-m", type=int, default=0, help="motor encoder bits per revolution")
    g.add_argument(
        "--diff-velocity", action="store_true", help="antenna rate from differenced encoder angles"
    )


def _sampling(args: argparse.Namespace, dt: float, default=None):
    from lct_opt.loop.structure import Sampling

    if (
        args.rate is None
        and not args.delay
        and not args.bits_A
        and not args.bits_m
        and not args.diff_velocity
    ):
        return default
    try:
        return Sampling.at_rate(
            args.rate, dt, args.delay, args.bits_A, args.bits_m, args.diff_velocity
        )
    except ValueError as exc:
        raise LctOptError(f"--rate/--delay/--bits: {exc}") from exc


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", default=None, help="model data file (default: shipped model)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="lct-opt",
        description="Pointing control of the Leighton Chajnantor Telescope: model, "
        "synthesise, simulate, tune.",
    )
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("model", help="modes, slew limit and DC relations of the plant")
    _add_common(p)
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("simulate", help="simulate a controller on a wind scenario")
    _add_common(p)
    p.add_argument(
        "--scenario",
        default=None,
        help="scenario name, file, or 'all' (default v15-a6, or the gain set's)",
    )
    p.add_argument(
        "--controller",
        default=None,
        choices=CONTROLLER_NAMES,
        help="default p, or the gain set's controller",
    )
    p.add_argument("--force", action="store_true", help="load a gain set tuned on another model")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="first run seed (default 0; with a JSON gain set, its training seeds)",
    )
    p.add_argument("--runs", type=int, default=1, help="number of seeds from --seed")
    p.add_argument(
        "--gains", default=None, help="gain-set file (default tuning/default_gains.toml)"
    )
    p.add_argument("--hinf", default=None, help="saved H-inf controller (JSON)")
    p.add_argument(
        "--wind-file",
        default=None,
        help="CSV record: t,v (m/s) or t,T_d (N m), replayed instead of a realisation",
    )
    p.add_argument("--plot", default=None, help="write the error trace to this PNG")
    _add_sampling(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("synth", help="H-inf mixed-sensitivity synthesis (Riccati or LMI)")
    _add_common(p)
    p.add_argument("--method", choices=["riccati", "lmi"], default="riccati")
    p.add_argument(
        "--weights", default=None, help="weights file (default tuning/hinf_weights.toml)"
    )
    p.add_argument(
        "--out", default=None, help="controller file (default results/hinf_<method>.json)"
    )
    p.add_argument("--reduce", type=int, default=0, help="balanced truncation to this order")
    p.add_argument("--backoff", type=float, default=None, help="gamma back-off factor (riccati)")
    p.add_argument("--time-limit", type=float, default=None, help="solver time limit, s")
    p.add_argument("--plot-weights", default=None, help="Bode plot of W1 and W3 (PNG)")
    p.set_defaults(func=cmd_synth)

    p = sub.add_parser("tune", help="tune the DOB-CPC gains against RMS pointing error")
    _add_common(p)
    p.add_argument("--scenario", default="v15-a6")
    p.add_argument("--all", action="store_true", help="tune each of the nine scenarios")
    p.add_argument(
        "--robust",
        action="store_true",
        help="one gain set for all nine winds (min-max over scenarios)",
    )
    p.add_argument("--spec", default=None, help="tuning spec (default tuning/dob_cpc.toml)")
    p.add_argument("--gains", default=None, help="starting gain set (TOML)")
    p.add_argument("--hinf", default=None)
    p.add_argument("--out", default="results/gains")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("export-c", help="generate C99 for one step of the DOB-CPC controller")
    _add_common(p)
    p.add_argument("--gains", default=None, help="gain set (JSON from tune, or TOML)")
    p.add_argument("--controller", default=None, choices=CONTROLLER_NAMES)
    p.add_argument("--hinf", default=None)
    p.add_argument("--scenario", default=None, help="plant step and reference come from it")
    p.add_argument("--rate", type=float, required=True, help="controller rate, Hz")
    p.add_argument("--delay", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--bits-A", type=int, default=0, help="antenna encoder bits (replay only)")
    p.add_argument("--bits-m", type=int, default=0, help="motor encoder bits (replay only)")
    p.add_argument(
        "--diff-velocity",
        action="store_true",
        help="difference the encoder angle for the antenna rate inside the step",
    )
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true")
    p.add_argument("--no-check", action="store_true", help="skip the gcc build and replay")
    p.set_defaults(func=cmd_export_c)

    p = sub.add_parser("embedded", help="RMS against controller rate and encoder resolution")
    _add_common(p)
    p.add_argument("--gains", nargs="+", required=True, help="JSON gain sets")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--out", default="results/embedded")
    p.set_defaults(func=cmd_embedded)

    p = sub.add_parser("compare", help="the paper's 4-controller x 9-wind comparison")
    _add_common(p)
    p.add_argument("--seeds", type=int, default=8, help="seeds per cell (0..K-1)")
    p.add_argument("--out", default="results/compare")
    p.add_argument("--gains", default=None)
    p.add_argument("--hinf", default=None)
    p.add_argument("--no-figures", action="store_true")
    p.add_argument(
        "--tuned",
        nargs="+",
        default=None,
        metavar="DIR",
        help="use the tuned JSON gain sets in these folders, case by case",
    )
    _add_sampling(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("calibrate", help="fit k_T and L_u to the paper's published RMS")
    _add_common(p)
    p.add_argument("--controller", default="hinf+lqrdob")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--gains", default=None)
    p.add_argument("--hinf", default=None)
    p.add_argument(
        "--out", default=None, help="overlay file (default lct_opt/data/calibration.toml)"
    )
    p.add_argument("--dry-run", action="store_true")
    p.add_argument(
        "--tune",
        action="store_true",
        help="tune the DOB-CPC gains of both target cases inside the fit",
    )
    p.add_argument("--spec", default=None, help="tuning spec for --tune")
    p.add_argument("--rounds", type=int, default=2, help="tune/fit rounds with --tune")
    p.set_defaults(func=cmd_calibrate)

    from lct_opt.cli.analyze import add_analysis_commands
    from lct_opt.cli.sweep import add_sweep_commands

    add_analysis_commands(sub)
    add_sweep_commands(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except LctOptError as exc:
        print(f"lct-opt: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
